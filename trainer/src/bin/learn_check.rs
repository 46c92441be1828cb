//! Greedy window return against the scripted team before and after a short training run of
//! each algorithm on the quick preset, per seed, averaged over the seeds and as the learning
//! tests' statistic (`trainer::mean_gain`, the geometric mean of after / before).
//! `cargo run --release -p trainer --bin learn_check -- [windows] [tshct|qmix|vdn|coma]`
//! (`SEEDS=0,1,2` picks the seeds, the default; `LR`, `BATCH` override the preset's,
//! `STAGE2=reuse` TSHCT's `learn.stage2`, and `ROBOT_MODEL=jointed` the robot model: simple by
//! default, as in the learning tests)
use candle_core::Device;
use soccer_world::BuiltIn;
use trainer::config::Stage2;
use trainer::{mean_gain, window_return, Algo, OpponentSpec, Policy, Run, TrainConfig};

/// Greedy window return before and after a short quick-preset run of each algorithm.
#[derive(clap::Parser, Debug)]
#[command(name = "learn_check")]
struct Args {
    /// Training windows a run.
    #[arg(default_value_t = 1000)]
    windows: u64,
    /// One algorithm (default: all four).
    #[arg(value_enum)]
    algo: Option<Algo>,
}

fn main() -> anyhow::Result<()> {
    let args = <Args as clap::Parser>::parse();
    let windows = args.windows;
    let algos: Vec<Algo> = match args.algo {
        Some(a) => vec![a],
        None => vec![Algo::Tshct, Algo::Qmix, Algo::Vdn, Algo::Coma],
    };
    let seeds: Vec<u64> = std::env::var("SEEDS")
        .unwrap_or_else(|_| "0,1,2".into())
        .split(',')
        .map(|s| s.trim().parse())
        .collect::<Result<_, _>>()?;
    let mut preset = TrainConfig::from_file(std::path::Path::new("configs/quick.toml"))?;
    let model = std::env::var("ROBOT_MODEL").unwrap_or_else(|_| "simple".into());
    preset.world.robot_model = soccer_world::RobotModel::from_name(&model)
        .ok_or_else(|| anyhow::anyhow!("ROBOT_MODEL is jointed or simple, not {model}"))?;
    let opp = Policy::BuiltIn(BuiltIn::Scripted);
    let random = Policy::BuiltIn(BuiltIn::Random);
    println!(
        "uniform random policy: {:.1}",
        window_return(&random, &opp, 32, &preset.world, 99)?
    );
    for algo in algos {
        let mut runs = Vec::new();
        for &seed in &seeds {
            let mut cfg = preset.clone();
            cfg.algo = algo;
            cfg.seed = seed;
            cfg.windows = windows;
            cfg.eval.every = 0;
            cfg.selfplay.opponent = OpponentSpec::Scripted;
            if let Some(lr) = std::env::var("LR").ok().and_then(|s| s.parse().ok()) {
                cfg.learn.lr = lr;
            }
            if let Some(b) = std::env::var("BATCH").ok().and_then(|s| s.parse().ok()) {
                cfg.learn.batch = b;
            }
            match std::env::var("STAGE2").as_deref() {
                Ok("reuse") => cfg.learn.stage2 = Stage2::Reuse,
                Ok("fresh") | Err(_) => {}
                Ok(other) => anyhow::bail!("STAGE2 is fresh or reuse, not {other}"),
            }
            let dir = std::env::temp_dir().join(format!("learn_check_{}_{seed}", algo.name()));
            let mut run = Run::new(cfg.clone(), &dir, &Device::Cpu)?.quiet();
            let score = |run: &Run| run.window_return(&opp, 32, 99);
            let before = score(&run)?;
            let t0 = std::time::Instant::now();
            run.run()?;
            let after = score(&run)?;
            println!(
                "{} seed {seed}: before {before:.1} after {after:.1} ({:+.1}%) in {:.0} s",
                algo.name(),
                100.0 * (after - before) / before.abs(),
                t0.elapsed().as_secs_f64()
            );
            runs.push((before, after));
        }
        let k = seeds.len().max(1) as f64;
        let before_sum: f64 = runs.iter().map(|r| r.0).sum();
        let after_sum: f64 = runs.iter().map(|r| r.1).sum();
        println!(
            "{} mean over seeds {seeds:?}: before {:.1} after {:.1} ({:+.1}%); mean gain {}",
            algo.name(),
            before_sum / k,
            after_sum / k,
            100.0 * (after_sum - before_sum) / before_sum.abs(),
            mean_gain(&runs).map_or("undefined (a return <= 0)".into(), |g| format!(
                "{:+.1}%",
                100.0 * g
            ))
        );
    }
    Ok(())
}
