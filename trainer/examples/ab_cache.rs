//! Paired, in one process, where the machine's drift cancels: the same updates (the same
//! numbers, asserted) with the target values cached (warm, as in a long run) and not, in
//! alternating order. `cargo run --release -p trainer --example ab_cache -- [tshct|qmix]`
use candle_core::Device;
use rand::SeedableRng;
use std::time::Instant;
use trainer::config::{Algo, LearnConfig};
use trainer::learners::batch::TrainBatch;
use trainer::learners::replay::{Replay, Window};
use trainer::learners::value_decomposition::VdLearner;
use trainer::nets::qnet::AgentKind;
use trainer::nets::NetConfig;

fn main() {
    let algo = match std::env::args().nth(1).as_deref() {
        Some("qmix") => Algo::Qmix,
        _ => Algo::Tshct,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mk = |cache: bool| {
        let cfg = LearnConfig {
            cache_targets: cache,
            ..LearnConfig::default()
        };
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        VdLearner::new(
            algo,
            AgentKind::Drqn,
            &NetConfig::default(),
            &cfg,
            &Device::Cpu,
            &mut r,
        )
        .unwrap()
    };
    let (mut plain, mut cached) = (mk(false), mk(true));
    let mut replay = Replay::new(5000);
    for _ in 0..5000 {
        replay.push(Window::random(&mut rng, 40));
    }
    cached.prefetch_targets(&replay.windows(), replay.oldest_id());
    let mut ratios = Vec::new();
    for i in 0..20 {
        replay.push(Window::random(&mut rng, 40));
        let ids = replay.sample_ids(64, &mut rng);
        let eps: Vec<&Window> = ids.iter().map(|(_, e)| *e).collect();
        let batch = TrainBatch::new(&eps, plain.chunks, 1.0);
        let run = |l: &mut VdLearner| {
            let t0 = Instant::now();
            l.update_windows(&batch, &ids, replay.oldest_id()).unwrap();
            t0.elapsed().as_secs_f64() * 1e3
        };
        let (a, b) = if i % 2 == 0 {
            let a = run(&mut plain);
            (a, run(&mut cached))
        } else {
            let b = run(&mut cached);
            (run(&mut plain), b)
        };
        if i >= 2 {
            ratios.push(b / a);
            println!("plain {a:.1} cached {b:.1} ratio {:.3}", b / a);
        }
    }
    assert_eq!(plain.online.params, cached.online.params);
    ratios.sort_by(f64::total_cmp);
    println!(
        "{algo:?}: median ratio {:.3} over {}",
        ratios[ratios.len() / 2],
        ratios.len()
    );
}
