//! Playing one ladder match: both sides in this process (a built-in team or an uploaded
//! policy), or with a live side on the env server, where this process drives its own side and
//! the live agent its seat. Either way every frame is recorded for the replay (in process, or
//! by the env server and read with soccer.v1 `Recording`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use eval::remote::{Bounds, RemoteOutcome};
use eval::replay::Replay;
use eval::Spec;
use soccer_world::{BuiltIn, TeamId, WorldConfig};
use trainer::play_games_recorded;

use crate::live::{LiveHub, SeatOffer};
use crate::store::Outcome;

/// Who plays one side.
#[derive(Debug, Clone, PartialEq)]
pub enum Side {
    BuiltIn(BuiltIn),
    Policy(PathBuf),
    /// A live agent (its entrant id).
    Live(i64),
}

/// A match that could not be played to a result: void, rated for nobody; `blame` names the
/// entrants whose doing it was (they are backed off: docs/ladder.md, bounded matches).
#[derive(Debug, thiserror::Error)]
#[error("{why}")]
pub struct Void {
    pub why: String,
    pub blame: Vec<i64>,
}

impl Void {
    fn of(why: impl Into<String>) -> Void {
        Void {
            why: why.into(),
            blame: Vec::new(),
        }
    }
}

/// What bounds a match with a live side (docs/ladder.md, bounded matches).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchLimits {
    /// The wall-clock limit is this many times the game's length, plus the join timeout.
    pub wall_factor: f64,
    /// A live side late on more than this share of the decisions (after `min_decisions`)
    /// forfeits.
    pub late_share: f64,
    pub min_decisions: u64,
    /// How long the env server waits for a seated agent's first step.
    pub join_timeout: Duration,
}

impl Default for MatchLimits {
    fn default() -> Self {
        MatchLimits {
            wall_factor: 3.0,
            late_share: 0.25,
            min_decisions: 40,
            join_timeout: Duration::from_secs(20),
        }
    }
}

impl MatchLimits {
    /// The wall-clock limit of a game of `minutes`.
    pub fn wall(&self, minutes: f32) -> Duration {
        Duration::from_secs_f64(self.wall_factor * minutes as f64 * 60.0) + self.join_timeout
    }

    fn bounds(&self, minutes: f32) -> Bounds {
        Bounds {
            wall: Some(self.wall(minutes)),
            late_share: self.late_share,
            min_decisions: self.min_decisions,
            // nothing played for longer than a join and ten seconds: nobody is playing
            stall: self.join_timeout + Duration::from_secs(10),
        }
    }
}

/// Everything a match needs.
#[derive(Debug, Clone)]
pub struct Game {
    pub id: i64,
    pub seed: u64,
    pub minutes: f32,
    pub home: (String, Side),
    pub away: (String, Side),
}

fn spec(side: &Side, server: &str) -> Spec {
    match side {
        Side::BuiltIn(b) => Spec::BuiltIn(*b),
        Side::Policy(p) => Spec::Checkpoint(p.clone()),
        Side::Live(_) => Spec::Remote(server.to_string()),
    }
}

/// Plays `game` to its end (blocking: run it on a blocking thread). `server` is the env
/// server of live sides (`public_addr` the address their seats name), bounded by `limits`;
/// the replay goes to `replays/<id>.socrepl`.
pub fn play(
    game: &Game,
    world: &WorldConfig,
    server: Option<&str>,
    live: &LiveHub,
    replays: &Path,
    limits: &MatchLimits,
    public_addr: &str,
) -> Result<Outcome, Void> {
    let lives: Vec<(i64, &'static str)> = [(&game.home.1, "home"), (&game.away.1, "away")]
        .into_iter()
        .filter_map(|(s, t)| match s {
            Side::Live(e) => Some((*e, t)),
            _ => None,
        })
        .collect();
    if lives.is_empty() {
        return in_process(game, world, replays);
    }
    let server = server.ok_or_else(|| Void::of("no env server for a live side"))?;
    let (h, a) = (spec(&game.home.1, server), spec(&game.away.1, server));
    let bounds = limits.bounds(game.minutes);
    let r = eval::remote::play_remote_bounded(
        &h,
        &a,
        1,
        game.minutes,
        world,
        game.seed,
        true,
        bounds,
        |seat| {
            let entrant = lives.iter().find(|(_, t)| *t == seat.team).map(|(e, _)| *e);
            if let Some(e) = entrant {
                live.offer(
                    e,
                    SeatOffer {
                        ladder_match: game.id,
                        // the address the agent reaches, not the one this process dialled
                        server: public_addr.to_string(),
                        match_id: seat.match_id.clone(),
                        team: seat.team.to_string(),
                        token: seat.token.clone(),
                        minutes: game.minutes as f64,
                    },
                );
            }
            Ok(())
        },
    );
    for (e, _) in &lives {
        live.withdraw(*e, game.id);
    }
    let entrant_of = |t: &TeamId| {
        let name = if *t == TeamId::Home { "home" } else { "away" };
        lives.iter().find(|(_, s)| *s == name).copied()
    };
    match r {
        Ok(RemoteOutcome::Played(played)) => {
            let [hg, ag] = played.scores.first().copied().unwrap_or([0, 0]);
            Ok(Outcome {
                home_goals: hg,
                away_goals: ag,
                forfeit: None,
                replay: Some(save_replay(
                    game,
                    world,
                    played.scores,
                    played.frames,
                    replays,
                )?),
                note: Some("played on the env server, recorded there".into()),
            })
        }
        // one live side did not play within the bounds: it forfeits
        Ok(RemoteOutcome::Forfeit { teams, why }) if teams.len() == 1 => {
            match entrant_of(&teams[0]) {
                Some((_, side)) => Ok(Outcome {
                    home_goals: 0,
                    away_goals: 0,
                    forfeit: Some(side),
                    replay: None,
                    note: Some(format!("forfeit: {why}")),
                }),
                None => Err(Void::of(why)),
            }
        }
        // neither played (both live): void, and both are backed off
        Ok(RemoteOutcome::Forfeit { teams, why }) => Err(Void {
            why,
            blame: teams
                .iter()
                .filter_map(|t| entrant_of(t).map(|x| x.0))
                .collect(),
        }),
        Err(e) => Err(Void::of(e.to_string())),
    }
}

fn in_process(game: &Game, world: &WorldConfig, replays: &Path) -> Result<Outcome, Void> {
    let policy = |s: &Side| -> Result<_, Void> {
        spec(s, "")
            .policy()
            .map_err(|e| Void::of(format!("loading a side: {e}")))
    };
    let (h, a) = (policy(&game.home.1)?, policy(&game.away.1)?);
    let (scores, frames) = play_games_recorded(&h, &a, 1, game.minutes, world, game.seed, true)
        .map_err(|e| Void::of(e.to_string()))?;
    let [hg, ag] = scores.first().copied().unwrap_or([0, 0]);
    Ok(Outcome {
        home_goals: hg,
        away_goals: ag,
        forfeit: None,
        replay: Some(save_replay(game, world, scores, frames, replays)?),
        note: None,
    })
}

/// Writes `game`'s replay (its scores and every frame) to `replays/<id>.socrepl`
/// atomically; its file name.
fn save_replay(
    game: &Game,
    world: &WorldConfig,
    scores: Vec<[u32; 2]>,
    frames: Vec<Vec<soccer_world::RecordedFrame>>,
    replays: &Path,
) -> Result<String, Void> {
    let replay = Replay::of_match(
        game.home.0.clone(),
        game.away.0.clone(),
        game.seed,
        game.minutes,
        world,
        scores,
        frames,
    );
    let name = format!("{}.socrepl", game.id);
    let bytes = replay.to_bytes().map_err(|e| Void::of(e.to_string()))?;
    crate::files::write_atomic(&replays.join(&name), &bytes)
        .map_err(|e| Void::of(e.to_string()))?;
    Ok(name)
}
