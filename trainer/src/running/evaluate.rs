//! Games between two policies (trained agents or built-in teams), all in one batch over the
//! cores, and the paper's summary figures of a set of games.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use soccer_world::scripted::builtin_commands;
use soccer_world::{
    world_commands, BuiltIn, Command, EnvBatch, EnvStep, RecordedFrame, TeamId, WorldConfig,
    N_ROBOTS, ROBOTS_PER_TEAM, STOP_ACTION,
};

use crate::nets::agents::{argmax, Actor, AgentSet};

/// Who plays one side.
#[derive(Debug, Clone)]
pub enum Policy {
    BuiltIn(BuiltIn),
    /// Trained agents acting greedily.
    Agents(Box<AgentSet>),
}

/// The paper's figures over a set of games, from one side's point of view.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Summary {
    pub games: usize,
    pub score_mean: f64,
    pub score_std: f64,
    pub concede_mean: f64,
    pub concede_std: f64,
    pub score_diff: f64,
    /// scores / (scores + concedes); 0.5 when no goal fell.
    pub score_concede_rate: f64,
    pub win_rate: f64,
    pub draw_rate: f64,
}

/// How `n` consecutive games make one score-concede rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateForm {
    /// The paper's: the mean of the games' own rates (a game's rate is score / (score +
    /// concede), 0.5 for a goalless game).
    MeanOfGames,
    /// Goals summed over the `n` games, then score / (score + concede) (0.5 where none fell).
    Pooled,
}

/// The rate of one game, `[ours, theirs]` (0.5 when no goal fell).
pub fn game_rate(g: [u32; 2]) -> f64 {
    if g[0] + g[1] > 0 {
        g[0] as f64 / (g[0] + g[1]) as f64
    } else {
        0.5
    }
}

/// The paper's headline figure (docs/metrics.md): "the maximum value of the averages of
/// score-concede rates obtained over 10 sequential games". `rounds` are the games of one
/// policy each, in the order played (an evaluation round, a curve's snapshot); every run of `n`
/// consecutive games lies inside one round, so no window mixes two policies. `None` when no
/// round has `n` games.
pub fn max_consecutive_rate<'a>(
    rounds: impl IntoIterator<Item = &'a [[u32; 2]]>,
    n: usize,
    form: RateForm,
) -> Option<f64> {
    if n == 0 {
        return None;
    }
    rounds
        .into_iter()
        .flat_map(|games| games.windows(n))
        .map(|w| match form {
            RateForm::MeanOfGames => w.iter().map(|g| game_rate(*g)).sum::<f64>() / n as f64,
            RateForm::Pooled => {
                let s: u32 = w.iter().map(|g| g[0]).sum();
                let c: u32 = w.iter().map(|g| g[1]).sum();
                game_rate([s, c])
            }
        })
        .reduce(f64::max)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

impl Summary {
    /// Figures of `results` (`[ours, theirs]` per game).
    pub fn of(results: &[[u32; 2]]) -> Summary {
        let s: Vec<f64> = results.iter().map(|r| r[0] as f64).collect();
        let c: Vec<f64> = results.iter().map(|r| r[1] as f64).collect();
        let (sm, ss) = mean_std(&s);
        let (cm, cs) = mean_std(&c);
        let (ts, tc): (f64, f64) = (s.iter().sum(), c.iter().sum());
        let n = results.len().max(1) as f64;
        Summary {
            games: results.len(),
            score_mean: sm,
            score_std: ss,
            concede_mean: cm,
            concede_std: cs,
            score_diff: sm - cm,
            score_concede_rate: if ts + tc > 0.0 { ts / (ts + tc) } else { 0.5 },
            win_rate: results.iter().filter(|r| r[0] > r[1]).count() as f64 / n,
            draw_rate: results.iter().filter(|r| r[0] == r[1]).count() as f64 / n,
        }
    }
}

/// 95% intervals of a set of games' figures (docs/evaluation.md, intervals): the mean score and
/// concede (normal, ±1.96 standard errors), the pooled score-concede rate (percentile bootstrap
/// over the games, seeded) and the wins (Wilson score interval of the win rate).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intervals {
    pub games: usize,
    pub score: (f64, f64),
    pub concede: (f64, f64),
    pub rate: (f64, f64),
    pub wins: usize,
    pub win_rate: (f64, f64),
}

/// Bootstrap resamples of the rate's interval.
const RATE_RESAMPLES: usize = 2000;

fn mean_interval(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    let m = v.iter().sum::<f64>() / n.max(1) as f64;
    if n < 2 {
        return (m, m);
    }
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64;
    let h = 1.96 * (var / n as f64).sqrt();
    (m - h, m + h)
}

/// Wilson score interval (95%) of `k` successes in `n`.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, nf) = (1.96f64, n as f64);
    let p = k as f64 / nf;
    let d = 1.0 + z * z / nf;
    let c = (p + z * z / (2.0 * nf)) / d;
    let h = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

impl Intervals {
    /// The intervals of `results` (`[ours, theirs]` per game); the bootstrap draws from `seed`.
    pub fn of(results: &[[u32; 2]], seed: u64) -> Intervals {
        use rand::Rng;
        let s: Vec<f64> = results.iter().map(|r| r[0] as f64).collect();
        let c: Vec<f64> = results.iter().map(|r| r[1] as f64).collect();
        let n = results.len();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut rates: Vec<f64> = (0..if n > 0 { RATE_RESAMPLES } else { 0 })
            .map(|_| {
                let (mut a, mut b) = (0u32, 0u32);
                for _ in 0..n {
                    let g = results[rng.random_range(0..n)];
                    a += g[0];
                    b += g[1];
                }
                game_rate([a, b])
            })
            .collect();
        rates.sort_by(f64::total_cmp);
        let pick = |q: f64| rates[(q * (rates.len() - 1) as f64).round() as usize];
        let wins = results.iter().filter(|r| r[0] > r[1]).count();
        Intervals {
            games: n,
            score: mean_interval(&s),
            concede: mean_interval(&c),
            rate: if n > 0 {
                (pick(0.025), pick(0.975))
            } else {
                (0.5, 0.5)
            },
            wins,
            win_rate: wilson(wins, n),
        }
    }
}

struct Side<'a> {
    policy: &'a Policy,
    actor: Option<Actor>,
}

impl Side<'_> {
    fn commands(
        &mut self,
        batch: &EnvBatch,
        team: TeamId,
        rng: &mut ChaCha8Rng,
    ) -> Vec<[Command; ROBOTS_PER_TEAM]> {
        match (self.policy, self.actor.as_mut()) {
            (Policy::Agents(agents), Some(actor)) => {
                let views: Vec<_> = batch
                    .envs()
                    .iter()
                    .map(|e| e.observe()[team.index()].clone())
                    .collect();
                let refs: Vec<_> = views.iter().map(|v| &v.obs).collect();
                let q = actor.q_values(agents, &refs);
                q.iter()
                    .enumerate()
                    .map(|(i, qs)| {
                        // a robot the rules hold plays "stop", as in training
                        let acts: [u8; ROBOTS_PER_TEAM] = std::array::from_fn(|s| {
                            if views[i].active[s] {
                                argmax(&qs[s]) as u8
                            } else {
                                STOP_ACTION as u8
                            }
                        });
                        actor.record(i, &acts);
                        acts.map(|a| Command::from_action(a as u32).unwrap_or(Command::STOP))
                    })
                    .collect()
            }
            (Policy::BuiltIn(kind), _) => batch
                .envs()
                .iter()
                .map(|e| builtin_commands(*kind, e.world(), team, rng))
                .collect(),
            (Policy::Agents(_), None) => unreachable!("agents have an actor"),
        }
    }
}

/// Drives `home` against `away` in every game of `batch` until `finished` says a game is done;
/// `finished` sees each decision's result. Agents' hidden states reset at window ends.
fn drive(
    home: &Policy,
    away: &Policy,
    batch: &mut EnvBatch,
    seed: u64,
    mut finished: impl FnMut(usize, &EnvStep, &EnvBatch) -> bool,
) -> crate::Result<()> {
    let n = batch.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let side = |p: &Policy| match p {
        Policy::Agents(a) => (Some(Actor::new(n, a.net.shape.rnn)), a.net.shape.rnn),
        Policy::BuiltIn(_) => (None, 0),
    };
    let ((ha, hr), (aa, ar)) = (side(home), side(away));
    let mut sides = [
        (
            Side {
                policy: home,
                actor: ha,
            },
            hr,
        ),
        (
            Side {
                policy: away,
                actor: aa,
            },
            ar,
        ),
    ];
    let mut done = vec![false; n];
    while done.iter().any(|d| !d) {
        let h = sides[0].0.commands(batch, TeamId::Home, &mut rng);
        let a = sides[1].0.commands(batch, TeamId::Away, &mut rng);
        let cmds: Vec<[Command; N_ROBOTS]> = (0..n).map(|i| world_commands(&h[i], &a[i])).collect();
        for (i, s) in step_unfinished(batch, &cmds, &done)?
            .into_iter()
            .enumerate()
        {
            let Some(s) = s else { continue };
            if s.terminated || s.truncated {
                for (side, rnn) in sides.iter_mut() {
                    if let Some(actor) = side.actor.as_mut() {
                        actor.reset(i, *rnn);
                    }
                }
            }
            done[i] = finished(i, &s, batch);
        }
    }
    Ok(())
}

/// `world` with games of `minutes` (two halves of 20 frames a second).
pub fn game_config(world: &WorldConfig, minutes: f32) -> WorldConfig {
    let mut cfg = world.clone();
    cfg.timing.half_frames = ((minutes * 60.0 * 20.0 / 2.0).round() as u32).max(20);
    cfg
}

/// Plays `games` full games of `minutes` (two halves) between `home` and `away`; game `i` is
/// seeded from `seed` and `i`. Returns `[home goals, away goals]` per game.
pub fn play_games(
    home: &Policy,
    away: &Policy,
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
) -> crate::Result<Vec<[u32; 2]>> {
    Ok(play_games_recorded(home, away, games, minutes, world, seed, false)?.0)
}

/// Every frame of each game of a match, game by game.
pub type Recording = Vec<Vec<RecordedFrame>>;

/// [`play_games`], and with `record` every frame of every game (for replays).
pub fn play_games_recorded(
    home: &Policy,
    away: &Policy,
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
    record: bool,
) -> crate::Result<(Vec<[u32; 2]>, Recording)> {
    let g = play_full_games(home, away, games, minutes, world, seed, record)?;
    Ok((g.scores, g.frames))
}

/// What [`play_full_games`] returns, game by game.
struct Played {
    scores: Vec<[u32; 2]>,
    /// The home team's mean total reward per decision.
    reward_per_decision: Vec<f64>,
    /// Every frame, when recording.
    frames: Recording,
}

/// Full games of `home` against `away`: the one loop behind [`play_games_recorded`] and
/// [`play_games_rewards`], so that both play the same games from the same seed.
fn play_full_games(
    home: &Policy,
    away: &Policy,
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
    record: bool,
) -> crate::Result<Played> {
    let mut batch = EnvBatch::new(&game_config(world, minutes), games, seed)?;
    if record {
        for e in batch.envs_mut() {
            e.record();
        }
    }
    let mut sums = vec![(0.0f64, 0u64); games];
    drive(home, away, &mut batch, seed ^ 0xE7A1, |i, s, b| {
        sums[i].0 += s.teams[0].rewards.total as f64;
        sums[i].1 += 1;
        b.envs()[i].game_over()
    })?;
    let envs = batch.envs();
    Ok(Played {
        scores: envs.iter().map(|e| e.world().referee().score).collect(),
        reward_per_decision: sums.iter().map(|(t, n)| t / (*n).max(1) as f64).collect(),
        frames: if record {
            envs.iter().map(|e| e.recorded().to_vec()).collect()
        } else {
            Vec::new()
        },
    })
}

/// Full games as [`play_games`], with the home team's mean total reward per decision in
/// each game beside its score.
pub fn play_games_rewards(
    home: &Policy,
    away: &Policy,
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
) -> crate::Result<(Vec<[u32; 2]>, Vec<f64>)> {
    let g = play_full_games(home, away, games, minutes, world, seed, false)?;
    Ok((g.scores, g.reward_per_decision))
}

/// Mean total reward per window of `home` playing greedily against `away`: `windows` games,
/// one training window each (from kickoff). Measures learning on the quantity that is trained.
pub fn window_return(
    home: &Policy,
    away: &Policy,
    windows: usize,
    world: &WorldConfig,
    seed: u64,
) -> crate::Result<f64> {
    let mut batch = EnvBatch::new(world, windows, seed)?;
    let mut total = 0.0f64;
    drive(home, away, &mut batch, seed ^ 0x5EED, |_, s, _| {
        total += s.teams[0].rewards.total as f64;
        s.terminated || s.truncated
    })?;
    Ok(total / windows.max(1) as f64)
}

/// The gain of a set of short training runs, each measured by [`window_return`] before and
/// after: the geometric mean over the runs of after / before, less one (+0.25 is a quarter
/// higher). Every run counts alike whatever its untrained network scored, so one seed whose
/// untrained network is a lucky one does not outweigh the others (a plain sum does). `None`
/// when a return is not positive (the ratio means nothing) or there are no runs.
pub fn mean_gain(runs: &[(f64, f64)]) -> Option<f64> {
    if runs.is_empty() || runs.iter().any(|&(b, a)| b <= 0.0 || a <= 0.0) {
        return None;
    }
    let log_sum: f64 = runs.iter().map(|&(b, a)| (a / b).ln()).sum();
    Some((log_sum / runs.len() as f64).exp() - 1.0)
}

/// Steps the games that have not ended.
fn step_unfinished(
    batch: &mut EnvBatch,
    cmds: &[[Command; N_ROBOTS]],
    done: &[bool],
) -> crate::Result<Vec<Option<EnvStep>>> {
    use rayon::prelude::*;
    let out: Result<Vec<_>, _> = batch
        .envs_mut()
        .par_iter_mut()
        .zip(cmds.par_iter())
        .zip(done.par_iter())
        .map(|((env, c), d)| if *d { Ok(None) } else { env.step(c).map(Some) })
        .collect();
    Ok(out?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_by_hand() {
        // Wilson: 5 of 10 → 0.5 ± 0.263; 10 of 10 stays below 1 at its lower end
        let (lo, hi) = wilson(5, 10);
        assert!(
            (lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(10, 10);
        assert!((lo - 0.7225).abs() < 1e-3 && hi == 1.0, "{lo} {hi}");
        // the same game ten times: no spread
        let same = Intervals::of(&[[3, 1]; 10], 0);
        assert_eq!(
            (same.score, same.concede, same.rate),
            ((3.0, 3.0), (1.0, 1.0), (0.75, 0.75))
        );
        assert_eq!(same.wins, 10);
        // games 4-0 and 0-4 alternating: the mean 2 ± 1.96·2.108/√10, the rate's interval
        // around 0.5, both seeded
        let g: Vec<[u32; 2]> = (0..10)
            .map(|i| if i % 2 == 0 { [4, 0] } else { [0, 4] })
            .collect();
        let iv = Intervals::of(&g, 1);
        assert!((iv.score.0 - (2.0 - 1.96 * (40.0f64 / 9.0 / 10.0).sqrt())).abs() < 1e-9);
        assert!(iv.rate.0 < 0.5 && iv.rate.1 > 0.5 && iv.rate.0 >= 0.0 && iv.rate.1 <= 1.0);
        assert_eq!(iv, Intervals::of(&g, 1));
        assert_eq!(iv.wins, 5);
    }

    #[test]
    fn summary_by_hand() {
        // games 3-1, 0-0, 1-2: scores 4, concedes 3 → rate 4/7; one win, one draw
        let s = Summary::of(&[[3, 1], [0, 0], [1, 2]]);
        assert!((s.score_mean - 4.0 / 3.0).abs() < 1e-12);
        assert!((s.concede_mean - 1.0).abs() < 1e-12);
        assert!((s.score_concede_rate - 4.0 / 7.0).abs() < 1e-12);
        assert!((s.win_rate - 1.0 / 3.0).abs() < 1e-12 && (s.draw_rate - 1.0 / 3.0).abs() < 1e-12);
        // population std of [3, 0, 1]: mean 4/3, var = (25/9 + 16/9 + 1/9) / 3 = 14/9
        assert!((s.score_std - (14.0f64 / 9.0).sqrt()).abs() < 1e-12);
        assert_eq!(Summary::of(&[[0, 0]]).score_concede_rate, 0.5);
    }

    #[test]
    fn mean_gain_by_hand() {
        // ×2 and ×0.5 cancel; ×4 alone is +300%
        assert!(mean_gain(&[(100.0, 200.0), (400.0, 200.0)]).unwrap().abs() < 1e-12);
        assert!((mean_gain(&[(50.0, 200.0)]).unwrap() - 3.0).abs() < 1e-12);
        // a lucky seed that falls back does not outweigh two that gain: the sums say no gain
        // (900 → 900), the geometric mean +10.5%
        let runs = [(200.0, 300.0), (500.0, 300.0), (200.0, 300.0)];
        assert!((mean_gain(&runs).unwrap() - (1.5f64 * 1.5 * 0.6).cbrt() + 1.0).abs() < 1e-12);
        assert_eq!(mean_gain(&[]), None);
        assert_eq!(mean_gain(&[(100.0, -1.0)]), None);
        assert_eq!(mean_gain(&[(0.0, 1.0)]), None);
    }

    #[test]
    fn best_run_of_consecutive_games_by_hand() {
        use RateForm::*;
        let g = [[1, 1], [3, 0], [0, 2], [0, 0]];
        let one = |n, f| max_consecutive_rate([&g[..]], n, f);
        // runs of 2, pooled: (1-1, 3-0) = 4/5, (3-0, 0-2) = 3/5, (0-2, 0-0) = 0/2 → 0.5
        assert_eq!(one(2, Pooled), Some(0.8));
        // the paper's: game rates 0.5, 1, 0, 0.5; means of two 0.75, 0.5, 0.25
        assert_eq!(one(2, MeanOfGames), Some(0.75));
        // all four: pooled 4/7, mean of games 0.5; one at a time, the 3-0 game
        assert_eq!(one(4, Pooled), Some(4.0 / 7.0));
        assert_eq!(one(4, MeanOfGames), Some(0.5));
        assert_eq!(one(1, MeanOfGames), Some(1.0));
        assert_eq!(one(5, MeanOfGames), None);
        assert_eq!(max_consecutive_rate([&[[0, 0]][..]], 1, Pooled), Some(0.5));
        // a 10-goal win and nine 0-1 losses: pooled 10/19, the paper's 0.1
        let mut lopsided = vec![[0, 1]; 9];
        lopsided.push([10, 0]);
        assert!(
            (max_consecutive_rate([&lopsided[..]], 10, Pooled).unwrap() - 10.0 / 19.0).abs()
                < 1e-12
        );
        assert!(
            (max_consecutive_rate([&lopsided[..]], 10, MeanOfGames).unwrap() - 0.1).abs() < 1e-12
        );
        // two rounds of two games: no window spans them
        let a = [[0, 1], [2, 0]];
        let b = [[3, 0], [0, 1]];
        assert_eq!(
            max_consecutive_rate([&a[..], &b[..]], 2, MeanOfGames),
            Some(0.5)
        );
        let joined = [a, b].concat();
        assert_eq!(
            max_consecutive_rate([&joined[..]], 2, MeanOfGames),
            Some(1.0)
        );
    }
}
