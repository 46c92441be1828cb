//! Greedy window return before and after a short training run of each algorithm.
//! `cargo run --release -p trainer --bin learn_check -- [windows]`
use candle_core::Device;
use trainer::config::{Algo, OpponentSpec, TrainConfig};
use trainer::evaluate::{window_return, Policy};
use trainer::runner::Run;

fn main() -> anyhow::Result<()> {
    let windows: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let algos: Vec<Algo> = match std::env::args().nth(2).as_deref() {
        Some("coma") => vec![Algo::Coma],
        _ => vec![Algo::Tshct, Algo::Qmix, Algo::Vdn, Algo::Coma],
    };
    for algo in algos {
        let mut cfg = TrainConfig::from_file(std::path::Path::new("configs/quick.toml"))?;
        cfg.algo = algo;
        cfg.episodes = windows;
        cfg.eval.every = 0;
        cfg.selfplay.opponent = OpponentSpec::Scripted;
        if let Some(lr) = std::env::var("LR").ok().and_then(|s| s.parse().ok()) {
            cfg.learn.lr = lr;
        }
        if let Some(b) = std::env::var("BATCH").ok().and_then(|s| s.parse().ok()) {
            cfg.learn.batch = b;
        }
        let dir = std::env::temp_dir().join(format!("learn_check_{}", algo.name()));
        let mut run = Run::new(cfg.clone(), &dir, &Device::Cpu)?.quiet();
        let opp = Policy::BuiltIn(env_server::world::BuiltIn::Scripted);
        let before = window_return(
            &Policy::Agents(Box::new(run.learner().agents().clone())),
            &opp,
            32,
            &cfg.world,
            99,
        )?;
        let t0 = std::time::Instant::now();
        run.run()?;
        let after = window_return(
            &Policy::Agents(Box::new(run.learner().agents().clone())),
            &opp,
            32,
            &cfg.world,
            99,
        )?;
        println!(
            "{}: before {before:.1} after {after:.1} ({:+.1}%) in {:.0} s",
            algo.name(),
            100.0 * (after - before) / before.abs(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
