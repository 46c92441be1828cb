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
    let addr = server_of(home, away)?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .io("starting", "the gRPC client's runtime")?;
    let cfg = game_config(world, minutes);
    rt.block_on(play(home, away, games, &cfg, seed, record, &addr, joined))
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
    mut joined: impl FnMut(&Seat) -> crate::Result<()>,
) -> crate::Result<RemotePlayed> {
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
            token: tokens[any.index()].clone(),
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
    };
    let played = match (h_agents, a_agents) {
        (Some(agents), _) => game.drive(TeamId::Home, &agents, games).await,
        (None, Some(agents)) => game.drive(TeamId::Away, &agents, games).await,
        (None, None) => game.watch(any).await,
    };
    let scores = match played {
        Ok(()) => match game.scores(any).await {
            Ok(scores) if record => game
                .recordings(any, games)
                .await
                .map(|frames| RemotePlayed { scores, frames }),
            Ok(scores) => Ok(RemotePlayed {
                scores,
                frames: Vec::new(),
            }),
            Err(e) => Err(e),
        },
        Err(e) => Err(e),
    };
    // the match is closed whatever happened, so that the server does not keep it
    let _ = client
        .close_match(pb::CloseMatchRequest {
            match_id: m.match_id,
            token: tokens[any.index()].clone(),
        })
        .await;
    scores
}

struct Game {
    client: SoccerClient<Channel>,
    match_id: String,
    tokens: [String; 2],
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

    /// Plays `team` with `agents` (greedy) until every game is over; gives up when the other
    /// team, a client, misses many decisions in a row.
    async fn drive(&mut self, team: TeamId, agents: &AgentSet, games: usize) -> crate::Result<()> {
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
                    return Err(Error::Remote(format!(
                        "the remote {} team missed {MAX_LATE_IN_A_ROW} decisions in a row: it is not playing",
                        if other == TeamId::Home { "home" } else { "away" }
                    )));
                }
                late_at = late;
            }
        }
        Ok(())
    }

    /// Waits, watching with `team`'s token, until every game is over (the server plays the
    /// built-in side, the remote client its own); gives up when nothing moves for a minute.
    async fn watch(&mut self, team: TeamId) -> crate::Result<()> {
        let mut last = (Instant::now(), Vec::new());
        loop {
            let view = self.observe(team).await?;
            if view.worlds.iter().all(|w| w.game_over) {
                return Ok(());
            }
            let frames: Vec<u32> = view.worlds.iter().map(|w| w.frame).collect();
            if frames != last.1 {
                last = (Instant::now(), frames);
            } else if last.0.elapsed() > Duration::from_secs(60) {
                return Err(Error::Remote(
                    "no decision was played for 60 s: the remote team is not playing".into(),
                ));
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
