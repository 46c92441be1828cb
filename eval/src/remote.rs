//! Matches with a remote side: a client in any language that joins a team of a match on a
//! soccer.v1 server. Every game of the match is one world of one server match; the evaluator
//! creates it, hands out the join tokens, drives a checkpoint side itself (built-in sides are
//! played by the server) and reads the final scores.

use std::time::{Duration, Instant};

use soccer_proto::convert::{create_request, team_obs, Driver};
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_client::SoccerClient;
use soccer_world::{RecordedFrame, TeamAction, TeamId, WorldConfig, ROBOTS_PER_TEAM, STOP_ACTION};
use tonic::transport::Channel;
pub use trainer::Seat;
use trainer::{argmax, connect_client, game_config, Actor, AgentSet, IoContext};

use crate::Error;
use crate::Spec;

/// Decisions in a row that a remote team may miss before the match is given up.
const MAX_LATE_IN_A_ROW: u64 = 20;

/// What bounds a remote match besides its game (the ladder's: docs/ladder.md, bounded
/// matches). The default bounds nothing more than `play_remote` always did (20 decisions
/// missed in a row, a minute without a decision).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Wall time after which the match is given up: the slower client team forfeits.
    pub wall: Option<Duration>,
    /// A client team late (its decision played as "stop") on more than this share of the
    /// decisions, once `min_decisions` are played, forfeits.
    pub late_share: f64,
    pub min_decisions: u64,
    /// No decision played for this long: the client teams that have not played forfeit.
    pub stall: Duration,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds {
            wall: None,
            late_share: 1.0,
            min_decisions: MAX_LATE_IN_A_ROW,
            stall: Duration::from_secs(60),
        }
    }
}

/// How a bounded remote match ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RemoteOutcome {
    Played(RemotePlayed),
    /// These client teams did not play the match within its bounds (both: nobody can tell
    /// which of them held it up).
    Forfeit {
        teams: Vec<TeamId>,
        why: String,
    },
}

/// The one server address of the remote sides.
fn server_of(home: &Spec, away: &Spec) -> crate::Result<String> {
    match (home, away) {
        (Spec::Remote(a), Spec::Remote(b)) if a != b => {
            Err(Error::Remote(format!("both sides are remote but on different servers ({a}, {b}): a match lives on one server")))
        }
        (Spec::Remote(a), _) | (_, Spec::Remote(a)) => Ok(a.clone()),
        _ => Err(Error::Remote("neither side is remote".into())),
    }
}

/// What a remote match gave.
#[derive(Debug, Clone, PartialEq)]
pub struct RemotePlayed {
    /// `[home goals, away goals]` per game.
    pub scores: Vec<[u32; 2]>,
    /// Every frame of each game, as the server recorded it (empty when not recording).
    pub frames: Vec<Vec<RecordedFrame>>,
}

/// Plays `games` full games of `minutes` on the server of the remote side(s); `joined` is
/// called once per remote seat after the games start (print the seat, start the client).
/// Returns each game's score and, with `record`, every frame of every game as the server
/// recorded it (soccer.v1 `Recording`, read before the match is closed).
#[allow(clippy::too_many_arguments)]
pub fn play_remote(
    home: &Spec,
    away: &Spec,
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
    record: bool,
    joined: impl FnMut(&Seat) -> crate::Result<()>,
) -> crate::Result<RemotePlayed> {
    let o = play_remote_bounded(
        home,
        away,
        games,
        minutes,
        world,
        seed,
        record,
        Bounds::default(),
        joined,
    )?;
    match o {
        RemoteOutcome::Played(p) => Ok(p),
        RemoteOutcome::Forfeit { why, .. } => Err(Error::Remote(why)),
    }
}

/// `play_remote` within `bounds`: a client team that plays too late, too slowly or not at
/// all forfeits (`RemoteOutcome::Forfeit`) instead of holding the match.
#[allow(clippy::too_many_arguments)]
pub fn play_remote_bounded(
    home: &Spec,
    away: &Spec,
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
    record: bool,
    bounds: Bounds,
    joined: impl FnMut(&Seat) -> crate::Result<()>,
) -> crate::Result<RemoteOutcome> {
    let addr = server_of(home, away)?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .io("starting", "the gRPC client's runtime")?;
    let cfg = game_config(world, minutes);
    rt.block_on(play(
        home, away, games, &cfg, seed, record, &addr, bounds, joined,
    ))
}

/// A side's server driver, and the agents when this process plays it.
fn side(spec: &Spec) -> crate::Result<(Driver, Option<AgentSet>)> {
    Ok(match spec {
        Spec::BuiltIn(b) => (Driver::BuiltIn(*b), None),
        Spec::Checkpoint(p) => (Driver::Client, Some(crate::load_agents(p)?)),
        Spec::Remote(_) => (Driver::Client, None),
    })
}

/// `play_remote` on its runtime, with the games' config `cfg`.
#[allow(clippy::too_many_arguments)]
async fn play(
    home: &Spec,
    away: &Spec,
    games: usize,
    cfg: &WorldConfig,
    seed: u64,
    record: bool,
    addr: &str,
    bounds: Bounds,
    mut joined: impl FnMut(&Seat) -> crate::Result<()>,
) -> crate::Result<RemoteOutcome> {
    let (hd, h_agents) = side(home)?;
    let (ad, a_agents) = side(away)?;
    let (url, mut client) = connect_client(addr).await?;
    let req = pb::CreateMatchRequest {
        record,
        ..create_request(cfg, seed, games, [hd, ad])
    };
    let m = client
        .create_match(req)
        .await
        .map_err(Error::refused(format!("CreateMatch on {url}")))?
        .into_inner();
    let tokens = [m.home_token.clone(), m.away_token.clone()];
    let any = TeamId::BOTH
        .into_iter()
        .find(|t| !tokens[t.index()].is_empty())
        .ok_or_else(|| Error::Remote("a remote match has a client-driven team".into()))?;
    client
        .reset(pb::ResetRequest {
            match_id: m.match_id.clone(),
            token: m.owner_token.clone(),
            worlds: Vec::new(),
        })
        .await
        .map_err(Error::refused(format!("Reset on {url}")))?;
    for (t, spec) in [(TeamId::Home, home), (TeamId::Away, away)] {
        if matches!(spec, Spec::Remote(_)) {
            joined(&Seat {
                addr: addr.to_string(),
                match_id: m.match_id.clone(),
                team: if t == TeamId::Home { "home" } else { "away" },
                token: tokens[t.index()].clone(),
            })?;
        }
    }
    let mut game = Game {
        client: client.clone(),
        match_id: m.match_id.clone(),
        tokens: tokens.clone(),
        bounds,
        started: Instant::now(),
        frame_skip: cfg.timing.frame_skip as u64,
    };
    let played = match (h_agents, a_agents) {
        (Some(agents), _) => game.drive(TeamId::Home, &agents, games).await,
        (None, Some(agents)) => game.drive(TeamId::Away, &agents, games).await,
        (None, None) => game.watch(any).await,
    };
    let scores = match played {
        Ok(None) => match game.scores(any).await {
            Ok(scores) if record => game
                .recordings(any, games)
                .await
                .map(|frames| RemoteOutcome::Played(RemotePlayed { scores, frames })),
            Ok(scores) => Ok(RemoteOutcome::Played(RemotePlayed {
                scores,
                frames: Vec::new(),
            })),
            Err(e) => Err(e),
        },
        Ok(Some((teams, why))) => Ok(RemoteOutcome::Forfeit { teams, why }),
        Err(e) => Err(e),
    };
    // the match is closed whatever happened, so that the server does not keep it
    let _ = client
        .close_match(pb::CloseMatchRequest {
            match_id: m.match_id,
            token: m.owner_token.clone(),
        })
        .await;
    scores
}

struct Game {
    client: SoccerClient<Channel>,
    match_id: String,
    tokens: [String; 2],
    bounds: Bounds,
    started: Instant,
    frame_skip: u64,
}

/// The client teams that forfeit, and why; `None` while the match goes on.
type Verdict = Option<(Vec<TeamId>, String)>;

fn side_name(t: TeamId) -> &'static str {
    if t == TeamId::Home {
        "home"
    } else {
        "away"
    }
}

impl Game {
    async fn observe(&mut self, team: TeamId) -> crate::Result<pb::StepResponse> {
        Ok(self
            .client
            .observe(pb::ObserveRequest {
                match_id: self.match_id.clone(),
                token: self.tokens[team.index()].clone(),
            })
            .await
            .map_err(Error::refused("Observe"))?
            .into_inner())
    }

    /// The verdict of the bounds on the client teams `teams` after `decisions` decisions (their
    /// late counts and slowness read with their tokens), `None` while the match may go on.
    async fn judge(&mut self, teams: &[TeamId], decisions: u64) -> crate::Result<Verdict> {
        let mut late = Vec::new();
        let mut slow = Vec::new();
        for t in teams {
            let v = self.observe(*t).await?;
            if decisions >= self.bounds.min_decisions
                && v.late_decisions as f64 > self.bounds.late_share * decisions as f64
            {
                late.push(*t);
            }
            slow.push((*t, v.slow_ms));
        }
        if !late.is_empty() {
            let names: Vec<&str> = late.iter().map(|t| side_name(*t)).collect();
            return Ok(Some((
                late,
                format!(
                    "the {} team missed the deadline on more than {:.0}% of {decisions} \
                     decisions: it is not playing",
                    names.join(" and "),
                    100.0 * self.bounds.late_share
                ),
            )));
        }
        if let Some(wall) = self.bounds.wall {
            if self.started.elapsed() > wall {
                // the slower team forfeits; a tie (both equally slow) forfeits both
                let worst = slow.iter().map(|(_, s)| *s).max().unwrap_or(0);
                let teams: Vec<TeamId> = slow
                    .iter()
                    .filter(|(_, s)| *s == worst)
                    .map(|(t, _)| *t)
                    .collect();
                let names: Vec<&str> = teams.iter().map(|t| side_name(*t)).collect();
                return Ok(Some((
                    teams,
                    format!(
                        "the match ran past its wall-clock limit of {} s: the {} team played \
                         slowest ({worst} ms waited on it): it is not playing",
                        wall.as_secs(),
                        names.join(" and ")
                    ),
                )));
            }
        }
        Ok(None)
    }

    /// The client teams other than `me` (remote ones).
    fn remote_teams(&self, me: Option<TeamId>) -> Vec<TeamId> {
        TeamId::BOTH
            .into_iter()
            .filter(|t| Some(*t) != me && !self.tokens[t.index()].is_empty())
            .collect()
    }

    /// Plays `team` with `agents` (greedy) until every game is over; gives up when the other
    /// team, a client, misses many decisions in a row, or breaks the bounds.
    async fn drive(
        &mut self,
        team: TeamId,
        agents: &AgentSet,
        games: usize,
    ) -> crate::Result<Verdict> {
        let rnn = agents.net.shape.rnn;
        let mut actor = Actor::new(games, rnn);
        let mut view = self.observe(team).await?;
        let other = team.other();
        // the other team's late count, looked at every MAX_LATE_IN_A_ROW decisions
        let (mut decisions, mut late_at) = (0u64, 0u64);
        while !view.worlds.iter().all(|w| w.game_over) {
            let obs = view
                .worlds
                .iter()
                .map(team_obs)
                .collect::<Result<Vec<_>, _>>()?;
            let refs: Vec<_> = obs.iter().map(|o| &o.0).collect();
            let q = actor.q_values(agents, &refs);
            let worlds = q
                .iter()
                .enumerate()
                .map(|(i, qs)| {
                    // a robot the rules hold plays "stop", as in training and in process
                    let acts: [u8; ROBOTS_PER_TEAM] = std::array::from_fn(|s| {
                        if obs[i].2[s] {
                            argmax(&qs[s]) as u8
                        } else {
                            STOP_ACTION as u8
                        }
                    });
                    actor.record(i, &acts);
                    pb::TeamActions::from(&TeamAction::Discrete(
                        acts.iter().map(|a| *a as u32).collect(),
                    ))
                })
                .collect();
            view = self
                .client
                .step(pb::StepRequest {
                    match_id: self.match_id.clone(),
                    token: self.tokens[team.index()].clone(),
                    worlds,
                    ..Default::default()
                })
                .await
                .map_err(Error::refused("Step"))?
                .into_inner();
            for (i, w) in view.worlds.iter().enumerate() {
                if w.terminated || w.truncated {
                    actor.reset(i, rnn);
                }
            }
            decisions += 1;
            if decisions % MAX_LATE_IN_A_ROW == 0 && !self.tokens[other.index()].is_empty() {
                let late = self.observe(other).await?.late_decisions;
                if late - late_at >= MAX_LATE_IN_A_ROW {
                    return Ok(Some((vec![other], format!(
                        "the remote {} team missed {MAX_LATE_IN_A_ROW} decisions in a row: it is not playing",
                        side_name(other)
                    ))));
                }
                late_at = late;
                let others = self.remote_teams(Some(team));
                if let Some(v) = self.judge(&others, decisions).await? {
                    return Ok(Some(v));
                }
            }
        }
        Ok(None)
    }

    /// Waits, watching with `team`'s token, until every game is over (the server plays the
    /// built-in side, the remote clients their own); gives up when nothing moves for
    /// `Bounds::stall` (the client teams that never played forfeit, or all of them) or the
    /// bounds are broken.
    async fn watch(&mut self, team: TeamId) -> crate::Result<Verdict> {
        let mut last = (Instant::now(), Vec::new());
        let (mut polls, mut first) = (0u64, None::<u32>);
        let remote = self.remote_teams(None);
        loop {
            let view = self.observe(team).await?;
            if view.worlds.iter().all(|w| w.game_over) {
                return Ok(None);
            }
            let frames: Vec<u32> = view.worlds.iter().map(|w| w.frame).collect();
            let start = *first.get_or_insert(frames.first().copied().unwrap_or(0));
            if frames != last.1 {
                last = (Instant::now(), frames);
            } else if last.0.elapsed() > self.bounds.stall {
                let stalled = self.bounds.stall.as_secs();
                return Ok(Some((
                    remote.clone(),
                    format!(
                        "no decision was played for {stalled} s: the remote team is not playing"
                    ),
                )));
            }
            polls += 1;
            if polls % 20 == 0 {
                // decisions so far: frames advanced over the frame skip (world 0)
                let now = last.1.first().copied().unwrap_or(start);
                let decisions = now.saturating_sub(start) as u64 / self.frame_skip.max(1);
                if let Some(v) = self.judge(&remote, decisions).await? {
                    return Ok(Some(v));
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Every frame of each of the `games` worlds, read with `team`'s token.
    async fn recordings(
        &mut self,
        team: TeamId,
        games: usize,
    ) -> crate::Result<Vec<Vec<RecordedFrame>>> {
        let mut out = Vec::with_capacity(games);
        for world in 0..games as u32 {
            let mut stream = self
                .client
                .recording(pb::RecordingRequest {
                    match_id: self.match_id.clone(),
                    token: self.tokens[team.index()].clone(),
                    world,
                })
                .await
                .map_err(Error::refused("Recording"))?
                .into_inner();
            let mut frames = Vec::new();
            while let Some(chunk) = stream
                .message()
                .await
                .map_err(Error::refused("Recording"))?
            {
                for f in &chunk.frames {
                    frames.push(
                        RecordedFrame::try_from(f)
                            .map_err(|e| Error::Remote(format!("Recording: {e}")))?,
                    );
                }
            }
            out.push(frames);
        }
        Ok(out)
    }

    /// `[home goals, away goals]` per game, read with `team`'s token.
    async fn scores(&mut self, team: TeamId) -> crate::Result<Vec<[u32; 2]>> {
        let view = self.observe(team).await?;
        Ok(view
            .worlds
            .iter()
            .map(|w| match team {
                TeamId::Home => [w.score_mine, w.score_theirs],
                TeamId::Away => [w.score_theirs, w.score_mine],
            })
            .collect())
    }
}
