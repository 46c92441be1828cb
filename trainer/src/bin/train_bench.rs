//! Training-update benchmark with the paper's shapes (64 windows × 40 decisions, 5 agents,
//! DRQN nets 256/256/GRU 128, target nets, double-Q) for QMIX and TSHCT, plus the env
//! frames/s of a short training run. Prints a final JSON line.
//!
//! `cargo run --release -p trainer --bin train_bench [-- --updates N] [--only qmix|tshct|vdn [--steady] [--stage2 fresh|reuse]]`

use std::time::Instant;

use candle_core::Device;
use rand::SeedableRng;
use trainer::config::{Algo, LearnConfig, Stage2, TargetUpdate, TrainConfig};
use trainer::learners::batch::TrainBatch;
use trainer::learners::replay::{Replay, Window};
use trainer::learners::value_decomposition::VdLearner;
use trainer::learners::Learner;
use trainer::nets::qnet::AgentKind;
use trainer::nets::NetConfig;

/// A learner with the paper's DRQN nets and hyper-parameters, and those hyper-parameters.
fn paper_learner(algo: Algo, stage2: Stage2, rng: &mut impl rand::Rng) -> (VdLearner, LearnConfig) {
    let cfg = LearnConfig {
        stage2,
        ..LearnConfig::default()
    };
    let learner = VdLearner::new(
        algo,
        AgentKind::Drqn,
        &NetConfig::default(),
        &cfg,
        &Device::Cpu,
        rng,
    )
    .expect("learner");
    (learner, cfg)
}

/// (median, minimum) milliseconds of an update.
fn time_updates(algo: Algo, stage2: Stage2, updates: usize) -> (f64, f64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (mut learner, _) = paper_learner(algo, stage2, &mut rng);
    let eps: Vec<Window> = (0..64).map(|_| Window::random(&mut rng, 40)).collect();
    let refs: Vec<&Window> = eps.iter().collect();
    learner.chunks = std::env::var("CHUNKS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(learner.chunks);
    let batch = TrainBatch::new(&refs, learner.chunks, 1.0);
    for _ in 0..2 {
        learner.update(&batch).expect("update");
    }
    learner.phases = Default::default();
    let mut times = Vec::new();
    for _ in 0..updates {
        let t0 = Instant::now();
        learner.update(&batch).expect("update");
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let (fwd, bwd, mix, rest) = learner.phases.per_update();
    eprintln!(
        "{}: median {:.1} ms, min {:.1} ms over {} updates; mean per update: agents' forward {:.1} ms, backward {:.1} ms, mixer {:.1} ms, rest {:.1} ms",
        algo.name(),
        median,
        times[0],
        updates,
        fwd,
        bwd,
        mix,
        rest
    );
    (median, times[0])
}

/// The steady state of a long run with the paper's replay (5000 windows) and target copies
/// (every 16000 updates), where the target networks' values of a window are kept between
/// copies: a full replay with its values computed (timed: the cost of a window computed
/// alone), then `updates` updates each after one new window joins, as in a run with an update
/// per window. Returns (median ms of those updates, ms a window costs when computed, the
/// update's amortised ms: the median plus the windows computed per update on average — each new
/// window once, and the whole replay again after every copy, 1 + 5000 / 16000).
fn time_steady(algo: Algo, stage2: Stage2, updates: usize) -> (f64, f64, f64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (vd, cfg) = paper_learner(algo, stage2, &mut rng);
    let every = match cfg.target {
        TargetUpdate::Hard { every } => every,
        TargetUpdate::Soft { .. } => unreachable!("the paper's targets are copied"),
    };
    let mut replay = Replay::new(cfg.replay);
    for _ in 0..cfg.replay {
        replay.push(Window::random(&mut rng, 40));
    }
    let mut learner = Learner::Vd(Box::new(vd));
    let Learner::Vd(vd) = &mut learner else {
        unreachable!("a value-decomposition learner")
    };
    let t0 = Instant::now();
    let computed = vd.prefetch_targets(&replay.windows(), replay.oldest_id());
    let window_ms = t0.elapsed().as_secs_f64() * 1e3 / computed.max(1) as f64;
    vd.phases = Default::default();
    let mut times = Vec::new();
    for i in 0..updates + 2 {
        replay.push(Window::random(&mut rng, 40));
        let t0 = Instant::now();
        learner
            .update(&replay, cfg.batch, 1.0, &mut rng)
            .expect("update");
        if i >= 2 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let (fwd, bwd, mix, rest) = vd_phases(&learner);
    eprintln!(
        "{} steady state: mean per update: agents' forward (and windows computed) {fwd:.1} ms, backward {bwd:.1} ms, mixer {mix:.1} ms, rest {rest:.1} ms",
        algo.name()
    );
    let per_update = 1.0 + cfg.replay as f64 / every as f64;
    let amortised = median + window_ms * per_update;
    eprintln!(
        "{} steady state (target values kept between copies): median {median:.1} ms over {updates} updates; a window's target values {window_ms:.2} ms; amortised {amortised:.1} ms",
        algo.name(),
    );
    (median, window_ms, amortised)
}

/// Mean ms per update by phase of a value-decomposition learner.
fn vd_phases(learner: &Learner) -> (f64, f64, f64, f64) {
    match learner {
        Learner::Vd(vd) => vd.phases.per_update(),
        Learner::Coma(_) => unreachable!("a value-decomposition learner"),
    }
}

/// The machine check: GFLOP/s of a 1024³ matrix product (in the `gemm` crate, so that it means
/// the same whatever `matmul` uses) — the best of five on one thread, and the median of five
/// per thread while every thread runs its own at once. Shared machines drift between runs; the
/// second figure also sees a neighbour slowing the cores down together.
fn gemm_gflops(threads: usize) -> (f64, f64) {
    let n = 1024;
    let a: Vec<f32> = (0..n * n).map(|i| (i as f32 * 0.37).sin()).collect();
    let b: Vec<f32> = (0..n * n).map(|i| (i as f32 * 0.71).cos()).collect();
    let flop = 2.0 * (n * n * n) as f64 / 1e9;
    let rates = |rounds: usize| -> Vec<f64> {
        let mut c = vec![0.0f32; n * n];
        let mut r: Vec<f64> = (0..rounds)
            .map(|_| {
                let t0 = Instant::now();
                trainer::nets::linalg::matmul(&mut c, n, n, n, &a, false, &b, false, false);
                flop / t0.elapsed().as_secs_f64()
            })
            .collect();
        r.sort_by(f64::total_cmp);
        r
    };
    trainer::nets::linalg::set_own_kernel(false);
    let one = rates(5)[4];
    let all: Vec<f64> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads).map(|_| s.spawn(|| rates(5)[2])).collect();
        hs.into_iter()
            .map(|h| h.join().expect("check thread"))
            .collect()
    });
    trainer::nets::linalg::set_own_kernel(true);
    (one, all.iter().sum::<f64>() / all.len().max(1) as f64)
}

/// The learner's update against the PyTorch reference's shapes; the last line is JSON.
#[derive(clap::Parser, Debug)]
#[command(name = "train_bench")]
struct Args {
    /// Updates timed per figure.
    #[arg(long, default_value_t = 10)]
    updates: usize,
    /// What TSHCT's stage 2 mixes (with --only).
    #[arg(long, value_enum, default_value = "fresh")]
    stage2: Stage2,
    /// Time this algorithm's update alone (for a profiler).
    #[arg(long, value_enum)]
    only: Option<BenchAlgo>,
    /// With --only: the steady state (windows collected between updates), not cold updates.
    #[arg(long, requires = "only")]
    steady: bool,
}

/// The algorithms whose update the bench times.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum BenchAlgo {
    Qmix,
    Tshct,
    Vdn,
}

fn main() {
    let args = <Args as clap::Parser>::parse();
    let updates = args.updates;
    let threads = rayon::current_num_threads();
    let (gflops, gflops_all) = gemm_gflops(threads);
    eprintln!(
        "machine check: a 1024³ GEMM runs at {gflops:.0} GFLOP/s on one thread, {gflops_all:.0} a thread on all {threads}"
    );
    let stage2 = args.stage2;
    if let Some(only) = args.only {
        let algo = match only {
            BenchAlgo::Qmix => Algo::Qmix,
            BenchAlgo::Tshct => Algo::Tshct,
            BenchAlgo::Vdn => Algo::Vdn,
        };
        if args.steady {
            let (_, window, ms) = time_steady(algo, stage2, updates);
            let name = algo.name();
            println!(
                "{{\"{name}_update_steady_ms\": {ms:.1}, \"target_window_ms\": {window:.2}, \"threads\": {threads}, \"gemm_gflops\": {gflops:.0}, \"gemm_gflops_all_threads\": {gflops_all:.0}}}"
            );
            return;
        }
        let (ms, min) = time_updates(algo, stage2, updates);
        let name = algo.name();
        println!(
            "{{\"{name}_update_ms\": {ms:.1}, \"{name}_update_min_ms\": {min:.1}, \"threads\": {threads}, \"gemm_gflops\": {gflops:.0}, \"gemm_gflops_all_threads\": {gflops_all:.0}}}"
        );
        return;
    }
    let (qmix, qmix_min) = time_updates(Algo::Qmix, Stage2::Fresh, updates);
    let (tshct, tshct_min) = time_updates(Algo::Tshct, Stage2::Fresh, updates);
    let (_, qmix_window, qmix_steady) = time_steady(Algo::Qmix, Stage2::Fresh, updates);
    let (_, tshct_window, tshct_steady) = time_steady(Algo::Tshct, Stage2::Fresh, updates);
    eprintln!("TSHCT with learn.stage2 = \"reuse\":");
    let (reuse, _) = time_updates(Algo::Tshct, Stage2::Reuse, updates);
    let (_, _, reuse_steady) = time_steady(Algo::Tshct, Stage2::Reuse, updates);
    let quick = TrainConfig::quick();
    let frames = trainer::running::runner::bench_frames_per_s(&quick, 10.0).expect("training run");
    let mut serial = quick.clone();
    serial.learn.overlap = false;
    let frames_serial =
        trainer::running::runner::bench_frames_per_s(&serial, 10.0).expect("training run");
    eprintln!(
        "training frames/s: {frames:.0} with acting and learning overlapped, {frames_serial:.0} in turn"
    );
    println!(
        "{{\"qmix_update_ms\": {qmix:.1}, \"tshct_update_ms\": {tshct:.1}, \"qmix_update_min_ms\": {qmix_min:.1}, \"tshct_update_min_ms\": {tshct_min:.1}, \"qmix_update_steady_ms\": {qmix_steady:.1}, \"tshct_update_steady_ms\": {tshct_steady:.1}, \"target_window_ms\": {:.2}, \"tshct_reuse_update_ms\": {reuse:.1}, \"tshct_reuse_update_steady_ms\": {reuse_steady:.1}, \"train_frames_per_s\": {frames:.0}, \"train_frames_per_s_serial\": {frames_serial:.0}, \"threads\": {threads}, \"gemm_gflops\": {gflops:.0}, \"gemm_gflops_all_threads\": {gflops_all:.0}, \"batch\": 64, \"decisions\": 40}}",
        (qmix_window + tshct_window) / 2.0
    );
}
