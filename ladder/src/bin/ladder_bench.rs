//! The ladder's figures (docs/ladder.md), the last line JSON:
//! - `throughput`: full games of `--minutes` played in this process as the ladder plays them
//!   (the scripted team, a committed policy), `--workers` at a time: matches per hour;
//! - `synthetic`: how well the scheduler and Glicko-2 recover a known order. A field of
//!   `--field` entrants of known strength (Elo 100 points apart) plays games whose outcomes
//!   are drawn from those strengths (logistic, with draws), paired by the ladder's scheduler;
//!   after N games: Kendall's tau against the true order, the RMS error of the centred ratings
//!   and how often the truth lies within rating ± 2 RD. Each figure averaged over `--trials`.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use ladder::glicko::{self, Rating};
use ladder::schedule::{self, Candidate, Pairing};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use soccer_world::{derive_seed, BuiltIn, WorldConfig};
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

/// One synthetic ladder: the figures after each count in `checkpoints`.
fn synthetic(field: usize, checkpoints: &[usize], seed: u64) -> Vec<[f64; 3]> {
    let truth: Vec<f64> = (0..field).map(|i| 100.0 * i as f64).collect();
    let mean_t = truth.iter().sum::<f64>() / field as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut r = vec![glicko::START; field];
    let mut games = vec![0i64; field];
    let mut home = vec![0i64; field];
    let mut met: HashMap<(i64, i64), u32> = HashMap::new();
    let mut out = Vec::new();
    let last = checkpoints.iter().copied().max().unwrap_or(0);
    for g in 1..=last {
        let cands: Vec<Candidate> = (0..field)
            .map(|i| Candidate {
                id: i as i64,
                rating: r[i].rating,
                rd: r[i].rd,
                games: games[i],
                home_games: home[i],
            })
            .collect();
        let Some((h, a)) = schedule::next(&cands, &met, Pairing::default(), &mut rng) else {
            break;
        };
        let (h, a) = (h as usize, a as usize);
        let p = 1.0 / (1.0 + 10f64.powf((truth[a] - truth[h]) / 400.0));
        // a draw a fifth of the time between equals, fewer between unequal teams
        let draw = 0.2 * (1.0 - (2.0 * p - 1.0).abs());
        let x: f64 = rng.random();
        let s = if x < draw {
            0.5
        } else if x < draw + (1.0 - draw) * p {
            1.0
        } else {
            0.0
        };
        let (rh, ra) = glicko::after_game(&r[h], &r[a], s);
        r[h] = rh;
        r[a] = ra;
        games[h] += 1;
        games[a] += 1;
        home[h] += 1;
        *met.entry((h as i64, a as i64)).or_insert(0) += 1;
        if checkpoints.contains(&g) {
            let est: Vec<f64> = r.iter().map(|x: &Rating| x.rating).collect();
            let mean_e = est.iter().sum::<f64>() / field as f64;
            let rmse = (est
                .iter()
                .zip(&truth)
                .map(|(e, t)| ((e - mean_e) - (t - mean_t)).powi(2))
                .sum::<f64>()
                / field as f64)
                .sqrt();
            let covered = r
                .iter()
                .zip(&truth)
                .filter(|(x, t)| ((x.rating - mean_e) - (*t - mean_t)).abs() <= 2.0 * x.rd)
                .count() as f64
                / field as f64;
            out.push([kendall(&est, &truth), rmse, covered]);
        }
    }
    out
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
    for (k, n) in checkpoints.iter().enumerate() {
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
    println!(
        "{}",
        serde_json::json!({
            "minutes": a.minutes, "workers": a.workers, "games": a.games, "wall_s": wall,
            "matches_per_hour": per_hour, "field": a.field, "trials": a.trials, "synthetic": rows
        })
    );
    Ok(())
}
