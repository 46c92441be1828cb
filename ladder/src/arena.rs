//! Playing one ladder match: both sides in this process (a built-in team or an uploaded
//! policy), or with a live side on the env server, where this process drives its own side and
//! the live agent its seat. Either way every frame is recorded for the replay (in process, or
//! by the env server and read with soccer.v1 `Recording`).

use std::path::{Path, PathBuf};

use eval::replay::Replay;
use eval::Spec;
use soccer_world::{BuiltIn, WorldConfig};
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

/// A match that could not be played to a result: void, rated for nobody.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Void(pub String);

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
/// server of live sides; the replay goes to `replays/<id>.socrepl` for in-process games.
pub fn play(
    game: &Game,
    world: &WorldConfig,
    server: Option<&str>,
    live: &LiveHub,
    replays: &Path,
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
    let server = server.ok_or_else(|| Void("no env server for a live side".into()))?;
    let (h, a) = (spec(&game.home.1, server), spec(&game.away.1, server));
    let r = eval::remote::play_remote(&h, &a, 1, game.minutes, world, game.seed, true, |seat| {
        let entrant = lives.iter().find(|(_, t)| *t == seat.team).map(|(e, _)| *e);
        if let Some(e) = entrant {
            live.offer(
                e,
                SeatOffer {
                    ladder_match: game.id,
                    server: seat.addr.clone(),
                    match_id: seat.match_id.clone(),
                    team: seat.team.to_string(),
                    token: seat.token.clone(),
                    minutes: game.minutes as f64,
                },
            );
        }
        Ok(())
    });
    for (e, _) in &lives {
        live.withdraw(*e, game.id);
    }
    match r {
        Ok(played) => {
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
        // the live side did not play: it forfeits (with two live sides nobody can tell which)
        Err(eval::Error::Remote(msg)) if msg.contains("not playing") && lives.len() == 1 => {
            Ok(Outcome {
                home_goals: 0,
                away_goals: 0,
                forfeit: Some(lives[0].1),
                replay: None,
                note: Some(format!("forfeit: {msg}")),
            })
        }
        Err(e) => Err(Void(e.to_string())),
    }
}

fn in_process(game: &Game, world: &WorldConfig, replays: &Path) -> Result<Outcome, Void> {
    let policy = |s: &Side| -> Result<_, Void> {
        spec(s, "")
            .policy()
            .map_err(|e| Void(format!("loading a side: {e}")))
    };
    let (h, a) = (policy(&game.home.1)?, policy(&game.away.1)?);
    let (scores, frames) = play_games_recorded(&h, &a, 1, game.minutes, world, game.seed, true)
        .map_err(|e| Void(e.to_string()))?;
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
    let bytes = replay.to_bytes().map_err(|e| Void(e.to_string()))?;
    crate::files::write_atomic(&replays.join(&name), &bytes).map_err(|e| Void(e.to_string()))?;
    Ok(name)
}
