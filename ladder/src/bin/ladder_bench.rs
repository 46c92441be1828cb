//! The ladder's figures (docs/ladder.md), the last line JSON:
//! - `throughput`: full games of `--minutes` played in this process as the ladder plays them
//!   (the scripted team, a committed policy), `--workers` at a time: matches per hour;
//! - `synthetic`: how well the scheduler and Glicko-2 recover a known order. A field of
//!   `--field` entrants of known strength (Elo 100 points apart) plays games whose outcomes
//!   are drawn from those strengths (logistic, with draws), paired by the ladder's scheduler;
//!   after N games: Kendall's tau against the true order, the RMS error of the centred ratings
//!   and how often the truth lies within rating ± 2 RD. Each figure averaged over `--trials`;
//! - `played` (with `--played N`): the same with games played, not drawn. The field is the
//!   scripted team with its shots slowed by known amounts (`--kicks`: the kick speed of each
//!   entrant as a share of the scripted team's own), so its order is known: full games of
//!   `--played-minutes`, `--workers` at a time, paired by the scheduler and rated by Glicko-2;
//!   Kendall's tau against that order after each tenth of the games.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use ladder::glicko::{self, Rating};
use ladder::schedule::{self, Candidate, Pairing};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use soccer_world::scripted::scripted_commands;
use soccer_world::{derive_seed, world_commands, BuiltIn, SoccerEnv, TeamId, WorldConfig};
use trainer::{play_games_recorded, Policy};

#[derive(Debug, Parser)]
struct Args {
    #[arg(long, default_value_t = 10.0)]
    minutes: f32,
    /// Games played for the throughput figure.
    #[arg(long, default_value_t = 4)]
    games: usize,
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// A policy folder for one side of the throughput games (the other is the scripted team).
    #[arg(long, default_value = "results/replication/seed0/tshct/policy")]
    policy: PathBuf,
    #[arg(long, default_value_t = 12)]
    field: usize,
    #[arg(long, default_value_t = 20)]
    trials: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Games of the played field (0: none).
    #[arg(long, default_value_t = 0)]
    played: usize,
    #[arg(long, default_value_t = 2.0)]
    played_minutes: f32,
    /// The played field: each entrant's kick speed as a share of the scripted team's.
    #[arg(long, value_delimiter = ',', default_value = "1,0.75,0.5,0.25,0")]
    kicks: Vec<f32>,
}

fn kendall(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    let mut s = 0.0;
    let mut pairs = 0.0;
    for i in 0..n {
        for j in i + 1..n {
            s += ((a[i] - a[j]) * (b[i] - b[j])).signum();
            pairs += 1.0;
        }
    }
    s / pairs
}

/// A field on the ladder's scheduler and rating, without the store.
struct Field {
    r: Vec<Rating>,
    games: Vec<i64>,
    home: Vec<i64>,
    met: HashMap<(i64, i64), u32>,
    rng: ChaCha8Rng,
}

impl Field {
    fn new(n: usize, seed: u64) -> Field {
        Field {
            r: vec![glicko::START; n],
            games: vec![0; n],
            home: vec![0; n],
            met: HashMap::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The scheduler's next pairing among the entrants not in `busy`.
    fn next(&mut self, busy: &[usize]) -> Option<(usize, usize)> {
        let cands: Vec<Candidate> = (0..self.r.len())
            .filter(|i| !busy.contains(i))
            .map(|i| Candidate {
                id: i as i64,
                rating: self.r[i].rating,
                rd: self.r[i].rd,
                games: self.games[i],
                home_games: self.home[i],
            })
            .collect();
        schedule::next(&cands, &self.met, Pairing::default(), &mut self.rng)
            .map(|(h, a)| (h as usize, a as usize))
    }

    /// Rates a finished game: `s` is home's score (1 win, 0.5 draw, 0 loss).
    fn record(&mut self, h: usize, a: usize, s: f64) {
        let (rh, ra) = glicko::after_game(&self.r[h], &self.r[a], s);
        self.r[h] = rh;
        self.r[a] = ra;
        self.games[h] += 1;
        self.games[a] += 1;
        self.home[h] += 1;
        *self.met.entry((h as i64, a as i64)).or_insert(0) += 1;
    }

    fn ratings(&self) -> Vec<f64> {
        self.r.iter().map(|x| x.rating).collect()
    }
}

/// One synthetic ladder: the figures after each count in `checkpoints`.
fn synthetic(field: usize, checkpoints: &[usize], seed: u64) -> Vec<[f64; 3]> {
    let truth: Vec<f64> = (0..field).map(|i| 100.0 * i as f64).collect();
    let mean_t = truth.iter().sum::<f64>() / field as f64;
    let mut f = Field::new(field, seed);
    let mut out = Vec::new();
    let last = checkpoints.iter().copied().max().unwrap_or(0);
    for g in 1..=last {
        let Some((h, a)) = f.next(&[]) else {
            break;
        };
        let p = 1.0 / (1.0 + 10f64.powf((truth[a] - truth[h]) / 400.0));
        // a draw a fifth of the time between equals, fewer between unequal teams
        let draw = 0.2 * (1.0 - (2.0 * p - 1.0).abs());
        let x: f64 = f.rng.random();
        let s = if x < draw {
            0.5
        } else if x < draw + (1.0 - draw) * p {
            1.0
        } else {
            0.0
        };
        f.record(h, a, s);
        if checkpoints.contains(&g) {
            let est = f.ratings();
            let mean_e = est.iter().sum::<f64>() / field as f64;
            let rmse = (est
                .iter()
                .zip(&truth)
                .map(|(e, t)| ((e - mean_e) - (t - mean_t)).powi(2))
                .sum::<f64>()
                / field as f64)
                .sqrt();
            let covered =
                f.r.iter()
                    .zip(&truth)
                    .filter(|(x, t)| ((x.rating - mean_e) - (*t - mean_t)).abs() <= 2.0 * x.rd)
                    .count() as f64
                    / field as f64;
            out.push([kendall(&est, &truth), rmse, covered]);
        }
    }
    out
}

/// One full game of two slowed scripted teams (kick speeds `kicks` of the scripted team's):
/// `[home goals, away goals]`.
fn slowed_game(world: &WorldConfig, kicks: [f32; 2], seed: u64) -> anyhow::Result<[u32; 2]> {
    let mut env = SoccerEnv::new(world.clone(), seed)?;
    while !env.game_over() {
        let [h, a] = [TeamId::Home, TeamId::Away].map(|t| {
            let mut c = scripted_commands(env.world(), t);
            for x in c.iter_mut() {
                x.kick_speed *= kicks[t.index()];
            }
            c
        });
        env.step(&world_commands(&h, &a))?;
    }
    Ok(env.world().referee().score)
}

/// The played field: Kendall's tau against the known order (entrant 0 strongest) after each
/// tenth of `games`, and the ratings at the end.
fn played(a: &Args, pool: &rayon::ThreadPool) -> anyhow::Result<serde_json::Value> {
    let world = trainer::game_config(&WorldConfig::default(), a.played_minutes);
    // the truth: a faster shot is a stronger team
    let truth: Vec<f64> = a.kicks.iter().map(|k| *k as f64).collect();
    let mut f = Field::new(a.kicks.len(), derive_seed(a.seed, 7));
    let (mut n, mut rows, mut results) = (0usize, Vec::new(), [0u32; 3]);
    let t0 = Instant::now();
    while n < a.played {
        let mut seats = Vec::new();
        while seats.len() < a.workers.min(a.played - n) {
            let busy: Vec<usize> = seats.iter().flat_map(|&(h, w)| [h, w]).collect();
            let Some(p) = f.next(&busy) else { break };
            seats.push(p);
        }
        let scores: Vec<[u32; 2]> = pool.install(|| {
            seats
                .par_iter()
                .enumerate()
                .map(|(k, &(h, w))| {
                    slowed_game(
                        &world,
                        [a.kicks[h], a.kicks[w]],
                        derive_seed(a.seed, (n + k) as u64),
                    )
                })
                .collect::<anyhow::Result<_>>()
        })?;
        for (&(h, w), s) in seats.iter().zip(&scores) {
            let x = match s[0].cmp(&s[1]) {
                std::cmp::Ordering::Greater => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Less => 0.0,
            };
            results[(2.0 * x) as usize] += 1;
            f.record(h, w, x);
            n += 1;
            if n % (a.played / 10).max(1) == 0 || n == a.played {
                let tau = kendall(&f.ratings(), &truth);
                println!(
                    "played: {} slowed scripted teams (kicks {:?}), {n} games of {} min ({:.1} a entrant): Kendall tau {tau:.3}",
                    a.kicks.len(),
                    a.kicks,
                    a.played_minutes,
                    2.0 * n as f64 / a.kicks.len() as f64
                );
                rows.push(serde_json::json!({"games": n, "kendall_tau": tau}));
            }
        }
    }
    let ratings: Vec<String> =
        f.r.iter()
            .zip(&a.kicks)
            .map(|(r, k)| format!("kick x{k}: {:.0} ± {:.0}", r.rating, r.rd))
            .collect();
    println!(
        "played: final ratings {}; home wins {}, draws {}, away wins {} ({:.0} s)",
        ratings.join(", "),
        results[2],
        results[1],
        results[0],
        t0.elapsed().as_secs_f64()
    );
    Ok(serde_json::json!({
        "kicks": a.kicks, "minutes": a.played_minutes, "games": a.played, "tau": rows,
        "ratings": f.r.iter().map(|r| [r.rating, r.rd]).collect::<Vec<_>>(),
        "home_draw_away": [results[2], results[1], results[0]],
    }))
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    // throughput: the ladder's in-process games, `workers` at a time
    let world = WorldConfig::default();
    let agents = eval::load_agents(&a.policy)?;
    let policy = Policy::Agents(Box::new(agents));
    let scripted = Policy::BuiltIn(BuiltIn::Scripted);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.workers)
        .build()?;
    let t0 = Instant::now();
    let goals: Vec<[u32; 2]> = pool.install(|| {
        (0..a.games)
            .into_par_iter()
            .map(|g| {
                let (h, w) = if g % 2 == 0 {
                    (&policy, &scripted)
                } else {
                    (&scripted, &policy)
                };
                play_games_recorded(
                    h,
                    w,
                    1,
                    a.minutes,
                    &world,
                    derive_seed(a.seed, g as u64),
                    true,
                )
                .map(|(s, _)| s[0])
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let per_hour = a.games as f64 * 3600.0 / wall;
    println!(
        "throughput: {} games of {} min, {} at a time: {wall:.1} s, {per_hour:.0} matches/hour ({:.0}x real time a worker); goals {goals:?}",
        a.games,
        a.minutes,
        a.workers,
        a.games as f64 * a.minutes as f64 * 60.0 / wall / a.workers as f64
    );
    // the synthetic field
    let checkpoints = [
        a.field * 5,
        a.field * 10,
        a.field * 20,
        a.field * 40,
        a.field * 80,
    ];
    let trials: Vec<Vec<[f64; 3]>> = (0..a.trials)
        .into_par_iter()
        .map(|t| synthetic(a.field, &checkpoints, derive_seed(a.seed, 1000 + t as u64)))
        .collect();
    let mut rows = Vec::new();
    for (k, n) in checkpoints.iter().enumerate().filter(|_| a.trials > 0) {
        let m = |j: usize| trials.iter().map(|t| t[k][j]).sum::<f64>() / trials.len() as f64;
        println!(
            "synthetic: {} entrants 100 Elo apart, {n} games ({} a entrant): Kendall tau {:.3}, rating RMSE {:.0}, truth within ±2 RD {:.2}",
            a.field,
            2 * n / a.field,
            m(0),
            m(1),
            m(2)
        );
        rows.push(serde_json::json!({"games": n, "kendall_tau": m(0), "rmse": m(1), "coverage_2rd": m(2)}));
    }
    let played = if a.played > 0 {
        played(&a, &pool)?
    } else {
        serde_json::Value::Null
    };
    println!(
        "{}",
        serde_json::json!({
            "minutes": a.minutes, "workers": a.workers, "games": a.games, "wall_s": wall,
            "matches_per_hour": per_hour, "field": a.field, "trials": a.trials, "synthetic": rows,
            "played": played
        })
    );
    Ok(())
}
