//! Crate tests of the trainer: stages change what they must, checkpoints round-trip and
//! resume bit-identically, seeds reproduce runs, corrupt checkpoints are refused, and short
//! seeded runs of every algorithm improve on the untrained policy.

use std::path::{Path, PathBuf};

use candle_core::Device;
use rand::SeedableRng;
use soccer_world::{BuiltIn, RobotModel, ROBOTS_PER_TEAM};
use trainer::config::{Algo, OpponentSpec, Stage2, TargetUpdate, TrainConfig};
use trainer::learners::batch::TrainBatch;
use trainer::learners::replay::{Replay, Window};
use trainer::learners::value_decomposition::{Mixing, VdLearner};
use trainer::learners::Learner;
use trainer::nets::agents::Actor;
use trainer::nets::mixer::sorted_vars;
use trainer::nets::qnet::AgentKind;
use trainer::running::evaluate::Policy;
use trainer::running::metrics::read_metrics;
use trainer::running::runner::Run;

fn quick() -> TrainConfig {
    TrainConfig::from_file(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/quick.toml"
    )))
    .expect("quick preset")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("trainer-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn small_tshct() -> (VdLearner, TrainBatch) {
    small_tshct_with(Stage2::Fresh)
}

fn small_tshct_with(stage2: Stage2) -> (VdLearner, TrainBatch) {
    let mut cfg = quick();
    cfg.learn.stage2 = stage2;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let l = VdLearner::new(
        Algo::Tshct,
        AgentKind::Drqn,
        &cfg.net,
        &cfg.learn,
        &Device::Cpu,
        &mut rng,
    )
    .expect("learner");
    let eps: Vec<Window> = (0..4).map(|i| Window::random(&mut rng, 10 + i)).collect();
    let refs: Vec<&Window> = eps.iter().collect();
    (l, TrainBatch::new(&refs, 2, 1.0))
}

fn mixer_values(l: &VdLearner) -> Vec<f32> {
    let Mixing::Hyper { online: m, .. } = &l.mixing else {
        panic!("TSHCT has a mixer")
    };
    sorted_vars(&m.map)
        .iter()
        .flat_map(|(_, v)| {
            v.flatten_all()
                .expect("flat")
                .to_vec1::<f32>()
                .expect("vec")
        })
        .collect()
}

#[test]
fn stage_one_changes_only_its_role_and_stage_two_changes_mixer_and_agents() {
    let (mut l, batch) = small_tshct();
    let before = l.online.params.clone();
    let mixer_before = mixer_values(&l);
    l.stage_one(&batch, &[1]);
    assert_eq!(
        l.online.params[0], before[0],
        "GK untouched by the defenders' stage"
    );
    assert_ne!(l.online.params[1], before[1], "defenders updated");
    assert_eq!(l.online.params[2], before[2], "forwards untouched");
    assert_eq!(
        mixer_values(&l),
        mixer_before,
        "stage 1 leaves the mixer alone"
    );

    let before = l.online.params.clone();
    l.team_stage(&batch).expect("team stage");
    for r in 0..3 {
        assert_ne!(
            l.online.params[r], before[r],
            "role {r} updated by the team stage"
        );
    }
    assert_ne!(
        mixer_values(&l),
        mixer_before,
        "team stage updates the mixer"
    );
}

#[test]
fn reused_stage_two_takes_its_gradient_before_stage_one() {
    let (mut one, batch) = small_tshct();
    let theta = one.online.params.clone();
    one.stage_one(&batch, &[0, 1, 2]);
    let (mut team, _) = small_tshct();
    team.team_stage(&batch).expect("team stage");
    let (mut reuse, _) = small_tshct_with(Stage2::Reuse);
    reuse.update(&batch).expect("update");
    let (mut fresh, _) = small_tshct();
    fresh.update(&batch).expect("update");
    // Adam's step does not depend on the weights it moves: the reused update is stage 1's step
    // plus the team step taken alone at the same weights; the mixer sees the same inputs
    assert_eq!(mixer_values(&reuse), mixer_values(&team));
    for r in 0..3 {
        for (i, v) in reuse.online.params[r].iter().enumerate() {
            let want = one.online.params[r][i] + (team.online.params[r][i] - theta[r][i]);
            assert!(
                (v - want).abs() <= 1e-6 * (1.0 + want.abs()),
                "role {r} weight {i}"
            );
        }
    }
    assert_ne!(
        fresh.online.params, reuse.online.params,
        "fresh stage 2 runs on stage 1's result"
    );
    assert_ne!(mixer_values(&fresh), mixer_values(&reuse));
}

fn learner_bits(l: &VdLearner) -> Vec<u32> {
    let agents = l.online.params.iter().flatten().copied();
    agents.chain(mixer_values(l)).map(f32::to_bits).collect()
}

#[test]
fn cached_target_values_are_the_numbers_computed_afresh() {
    let mut cfg = quick();
    // copies after updates 3, 6 and 9: the cache must be dropped three times
    cfg.learn.target = TargetUpdate::Hard { every: 3 };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut replay = Replay::new(12);
    for i in 0..20 {
        replay.push(Window::random(&mut rng, 5 + i % 7));
    }
    let new = |cache: bool| {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut learn = cfg.learn.clone();
        learn.cache_targets = cache;
        VdLearner::new(
            Algo::Tshct,
            AgentKind::Drqn,
            &cfg.net,
            &learn,
            &Device::Cpu,
            &mut r,
        )
        .expect("learner")
    };
    // cached; the cache emptied before every update; the target networks over the batch, and
    // the same with the cache turned off in the config
    let (mut cached, mut afresh, mut whole, mut off) =
        (new(true), new(true), new(true), new(false));
    assert!(cached.caches_targets() && !off.caches_targets());
    let mut draw = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for u in 0..10 {
        let ids = replay.sample_ids(8, &mut draw);
        let eps: Vec<&Window> = ids.iter().map(|(_, e)| *e).collect();
        let batch = TrainBatch::new(&eps, cached.chunks, 1.0);
        cached
            .update_windows(&batch, &ids, replay.oldest_id())
            .expect("update");
        afresh.target_cache.clear();
        afresh
            .update_windows(&batch, &ids, replay.oldest_id())
            .expect("update");
        whole.update(&batch).expect("update");
        off.update_windows(&batch, &ids, replay.oldest_id())
            .expect("update");
        if u % 2 == 1 {
            // evicts the oldest window while its values may be cached
            replay.push(Window::random(&mut rng, 9));
        }
    }
    assert_eq!(learner_bits(&cached), learner_bits(&afresh));
    assert_eq!(learner_bits(&off), learner_bits(&whole));
    assert_eq!(off.target_cache.misses, 0, "nothing cached when off");
    let c = &cached.target_cache;
    assert!(
        c.hits > 0 && c.misses > 0,
        "{} hits, {} misses",
        c.hits,
        c.misses
    );
    assert!(c.len() <= replay.len(), "evicted windows are dropped");
    // computed alone or among the batch, a window's values agree; exactly where every product
    // sums each row on its own (the AVX-512 build)
    let close = cached
        .online
        .params
        .iter()
        .flatten()
        .zip(whole.online.params.iter().flatten())
        .all(|(a, b)| (a - b).abs() <= 1e-5 * (1.0 + a.abs()));
    assert!(close, "cached and in-batch target values train the same");
    if trainer::nets::linalg::own_kernel() {
        assert_eq!(learner_bits(&cached), learner_bits(&whole));
    }
}

fn core_metrics(dir: &Path) -> Vec<String> {
    read_metrics(&dir.join("metrics.jsonl"))
        .expect("metrics")
        .into_iter()
        .map(|mut m| {
            m.retain(|k, _| !k.starts_with("perf/"));
            serde_json::to_string(&m).expect("json")
        })
        .collect()
}

fn tiny(algo: Algo, windows: u64) -> TrainConfig {
    let mut cfg = quick();
    cfg.algo = algo;
    cfg.windows = windows;
    cfg.envs = 4;
    cfg.log_every = 16;
    cfg.checkpoint_every = 48;
    cfg.eval.every = 48;
    cfg.eval.games = 2;
    cfg.eval.minutes = 0.2;
    cfg.eval.final_games = 0;
    cfg.selfplay.opponent = OpponentSpec::SelfPlay;
    cfg.selfplay.snapshot_every = 16;
    cfg.selfplay.schedule = vec![32, 64];
    cfg.selfplay.lag = 16;
    cfg
}

fn weights(run: &Run) -> Vec<u32> {
    run.learner()
        .agents()
        .params
        .iter()
        .flat_map(|p| p.iter().map(|v| v.to_bits()))
        .collect()
}

fn preset(name: &str) -> TrainConfig {
    TrainConfig::from_file(&PathBuf::from(format!(
        "{}/../configs/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    )))
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Every file of `configs/paper/`.
const PAPER_PRESETS: [&str; 6] = [
    "tshct",
    "tshct_dueling",
    "tshct_authors",
    "qmix",
    "vdn",
    "coma",
];

/// The paper compares the four algorithms with DRQN agents and stage 1 without a team term;
/// TSHCT with Dueling DRQN is its ablation; the authors' code's 0.33 is a named variant. The
/// scaled presets follow the same split.
#[test]
fn paper_presets_are_the_papers() {
    for a in ["tshct", "qmix", "vdn", "coma"] {
        for dir in ["paper", "replication"] {
            let c = preset(&format!("{dir}/{a}"));
            assert_eq!(c.algo.name(), a);
            assert_eq!(c.agent, AgentKind::Drqn, "{dir}/{a}");
            assert_eq!(c.learn.team_coef, 0.0, "{dir}/{a}");
            assert_eq!(c.selfplay.opponent, OpponentSpec::SelfPlay, "{dir}/{a}");
        }
    }
    let p = preset("paper/tshct");
    assert_eq!(
        (p.learn.lr, p.learn.batch, p.learn.replay),
        (4e-5, 64, 5000)
    );
    assert_eq!(p.windows, 200_000);
    // "episodes of 40 sequential frames": a decision each frame in the paper presets
    for a in PAPER_PRESETS {
        let t = &preset(&format!("paper/{a}")).world.timing;
        assert_eq!((t.frame_skip, t.window_decisions), (1, 40), "paper/{a}");
    }
    for dir in ["paper", "replication"] {
        let d = preset(&format!("{dir}/tshct_dueling"));
        assert_eq!((d.algo, d.agent), (Algo::Tshct, AgentKind::Dueling));
        assert_eq!(d.learn.team_coef, 0.0);
    }
    assert_eq!(preset("paper/tshct_authors").learn.team_coef, 0.33);
}

/// The paper's figures need snapshots through the run (Figures 5-10: curves against the final
/// teams) and the policy at half the budget (Table 1, 100k of 200k windows): every paper preset
/// keeps them, and a paper preset shortened by a factor (windows and snapshot period alike)
/// leaves its half-budget and final policies on disk.
#[test]
fn paper_presets_keep_the_snapshots_the_papers_figures_need() {
    for a in PAPER_PRESETS {
        let p = preset(&format!("paper/{a}"));
        assert!(p.policy_every > 0, "{a}: snapshots kept");
        assert_eq!(
            (p.windows / 2) % p.policy_every,
            0,
            "{a}: the half-budget snapshot"
        );
        assert!(
            p.windows / p.policy_every >= 10,
            "{a}: ten snapshots for a curve"
        );
    }
    let mut p = preset("paper/tshct");
    let factor = 5000;
    p.windows /= factor;
    p.policy_every /= factor;
    p.checkpoint_every = p.windows;
    p.log_every = p.windows;
    p.envs = 2;
    p.eval.every = 0;
    // the schedule is under test, not the learning or the final games: the quick preset's
    // small nets, one short final game
    p.net = quick().net;
    p.learn.batch = 8;
    (p.eval.games, p.eval.minutes) = (1, 0.1);
    let dir = tmp("paper-short");
    Run::new(p.clone(), &dir, &Device::Cpu)
        .expect("run")
        .quiet()
        .run()
        .expect("trains");
    for w in [p.windows / 2, p.windows] {
        let snap = dir.join("policies").join(format!("{w:08}"));
        assert!(snap.is_dir(), "{} kept", snap.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The target period counts windows for every learner: COMA updates once a batch of 64
/// windows, so the paper's 16000 is a copy every 250 of its updates (counted in updates, it
/// was never reached in 200k windows), and a value learner updating every window copies every
/// 16000 updates.
#[test]
fn coma_copies_its_target_critic_on_the_papers_schedule() {
    let paper = preset("paper/coma");
    assert_eq!(paper.target_in_updates(), TargetUpdate::Hard { every: 250 });
    assert_eq!(
        preset("paper/qmix").target_in_updates(),
        TargetUpdate::Hard { every: 16000 }
    );
    // the same rule at a size that runs: batch 8, a copy every 24 windows = 3 updates
    let mut cfg = tiny(Algo::Coma, 100);
    cfg.learn.batch = 8;
    cfg.learn.target = TargetUpdate::Hard { every: 24 };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut l = Learner::new(&cfg, &Device::Cpu, &mut rng).expect("learner");
    let mut replay = Replay::new(64);
    for _ in 0..16 {
        replay.push(Window::random(&mut rng, 12));
    }
    let critic = |l: &Learner| -> (Vec<f32>, Vec<f32>) {
        let Learner::Coma(c) = l else { panic!("COMA") };
        let (on, tg) = c.critic_maps();
        let flat = |m: &candle_nn::VarMap| -> Vec<f32> {
            sorted_vars(m)
                .iter()
                .flat_map(|(_, v)| {
                    v.as_tensor()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap()
                })
                .collect()
        };
        (flat(on), flat(tg))
    };
    for u in 1..=6 {
        l.update(&replay, cfg.learn.batch, 1.0, &mut rng)
            .expect("update");
        let (on, tg) = critic(&l);
        assert_eq!(on == tg, u % 3 == 0, "after update {u}");
    }
}

#[test]
fn same_seed_gives_the_same_run() {
    let (a, b) = (tmp("seed-a"), tmp("seed-b"));
    let mut ra = Run::new(tiny(Algo::Qmix, 96), &a, &Device::Cpu)
        .expect("run")
        .quiet();
    ra.run().expect("trains");
    let mut rb = Run::new(tiny(Algo::Qmix, 96), &b, &Device::Cpu)
        .expect("run")
        .quiet();
    rb.run().expect("trains");
    assert_eq!(core_metrics(&a), core_metrics(&b));
    assert_eq!(weights(&ra), weights(&rb));
    assert!(a.join("metrics.png").exists() && a.join("checkpoint/weights.safetensors").exists());
}

#[test]
fn resumed_run_continues_bit_identically() {
    for algo in [Algo::Tshct, Algo::Coma] {
        let (a, b) = (
            tmp(&format!("resume-a-{}", algo.name())),
            tmp(&format!("resume-b-{}", algo.name())),
        );
        // target copies every 32 windows (16 TSHCT updates, 2 of COMA): the straight run's
        // cached target values span the kill, the resumed run starts without them
        let mut cfg = tiny(algo, 112);
        cfg.learn.target = TargetUpdate::Hard { every: 32 };
        let mut straight = Run::new(cfg.clone(), &a, &Device::Cpu)
            .expect("run")
            .quiet();
        straight.run().expect("trains");
        // "killed" after 80 windows: the last checkpoint is at 48, metrics went on to 80
        // (windows finish a batch of envs at a time: the checkpoint is at the first count ≥ 48)
        let envs = cfg.envs as u64;
        let mut killed = Run::new(cfg, &b, &Device::Cpu).expect("run").quiet();
        killed.run_until(80).expect("trains");
        drop(killed);
        let mut resumed = Run::resume(&b, None, &Device::Cpu)
            .expect("resumes")
            .quiet();
        assert!(
            (48..48 + envs).contains(&resumed.windows()),
            "resumed at {}",
            resumed.windows()
        );
        resumed.run().expect("trains");
        assert_eq!(
            core_metrics(&a),
            core_metrics(&b),
            "{}: metrics neither lost nor duplicated",
            algo.name()
        );
        assert_eq!(weights(&straight), weights(&resumed), "{}", algo.name());
    }
}

#[test]
fn checkpoint_round_trip_gives_identical_q_values() {
    let dir = tmp("roundtrip");
    let mut run = Run::new(tiny(Algo::Vdn, 48), &dir, &Device::Cpu)
        .expect("run")
        .quiet();
    run.run().expect("trains");
    let loaded = Run::resume(&dir, None, &Device::Cpu).expect("resumes");
    let obs = [[0.3f32; soccer_world::OBS_DIM]; ROBOTS_PER_TEAM];
    let q = |l: &Learner| {
        let mut actor = Actor::new(1, l.agents().net.shape.rnn);
        let q = actor.q_values(l.agents(), &[&obs]);
        q[0].iter()
            .flat_map(|r| r.iter().map(|v| v.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(q(run.learner()), q(loaded.learner()));
}

#[test]
fn corrupt_checkpoint_is_refused_with_its_path() {
    let dir = tmp("corrupt");
    let mut run = Run::new(tiny(Algo::Vdn, 16), &dir, &Device::Cpu)
        .expect("run")
        .quiet();
    run.run().expect("trains");
    let w = dir.join("checkpoint/weights.safetensors");
    let mut bytes = std::fs::read(&w).expect("weights");
    let k = bytes.len() / 2;
    bytes[k] ^= 0xff;
    std::fs::write(&w, bytes).expect("write");
    let err = format!(
        "{:#}",
        Run::resume(&dir, None, &Device::Cpu).expect_err("refused")
    );
    assert!(
        err.contains("checkpoint") && err.contains(&dir.join("checkpoint").display().to_string()),
        "{err}"
    );
    assert!(err.contains("weights.safetensors"), "{err}");
    std::fs::write(dir.join("checkpoint/manifest.json"), "{not json").expect("write");
    let err = format!(
        "{:#}",
        Run::resume(&dir, None, &Device::Cpu).expect_err("refused")
    );
    assert!(err.contains("manifest.json is corrupt"), "{err}");
}

/// Greedy return per window against the scripted team, before and after training `windows` on
/// the quick preset against it (acting and learning overlapped, the default), for seeds 0, 1
/// and 2: the geometric mean of after / before over the seeds (`trainer::mean_gain`) must rise
/// by more than `margin`. Not the sums: seed 1's untrained network is a lucky one (476 where
/// seeds 0 and 2 score ~205), short training can take it below that, and how far differs
/// between CPU kinds (QMIX at 1000 windows: -7% with AVX2, -48% with AVX-512), so the sum
/// swung with seed 1 alone (+36% and +10%) while seeds 0 and 2 gained 74-94% on both.
/// One test an algorithm, so that they run side by side with the others. They test the
/// learners, so they play on the simple robot model, four times faster than the default
/// jointed one (`learn_check`'s default too); the replication's runs show learning on the
/// default world (docs/replication.md).
fn short_training_improves(algo: Algo, windows: u64, margin: f64) {
    let mut runs = Vec::new();
    for seed in 0..3 {
        let mut cfg = quick();
        cfg.world.robot_model = RobotModel::Simple;
        cfg.algo = algo;
        cfg.seed = seed;
        cfg.windows = windows;
        cfg.eval.every = 0;
        cfg.selfplay.opponent = OpponentSpec::Scripted;
        let dir = tmp(&format!("learn-{}-{seed}", algo.name()));
        let mut run = Run::new(cfg.clone(), &dir, &Device::Cpu)
            .expect("run")
            .quiet();
        let opp = Policy::BuiltIn(BuiltIn::Scripted);
        let score = |run: &Run| run.window_return(&opp, 32, 99).expect("plays");
        let before = score(&run);
        run.run_until(windows).expect("trains");
        runs.push((before, score(&run)));
        let _ = std::fs::remove_dir_all(&dir);
    }
    let gain = trainer::mean_gain(&runs);
    assert!(
        gain.is_some_and(|g| g > margin),
        "{}: before → after a seed {runs:.1?}, mean gain {gain:?}, wanted above +{:.0}%",
        algo.name(),
        margin * 100.0
    );
}

// The sizes and margins, measured with `learn_check` (docs/trainer.md) on the simple robot
// model with the world's default rules (the standard kickoff form), every window kept and
// COMA's bootstrap drawn from its policy. The mean gain below is the geometric mean the tests
// assert, measured on a 2-core AMD EPYC with AVX-512 (whose runs match the Intel Xeon's
// AVX-512 ones value for value) unless said; the 2-core AMD EPYC with AVX2 only (the gemm
// crate's kernels there) trains to other values. Each size is the smallest of those tried
// whose gain stays well above its margin, which is below the gain on every CPU measured and
// above what a network that did not learn would show.

/// TSHCT, 750 windows: +49.3% (sum +38.1%; on AVX2 the sum +30.7%); margin +10%. At 500
/// windows the sum gained +13.5% on an earlier world, too close to the margin.
#[test]
fn short_training_improves_on_the_untrained_policy_tshct() {
    short_training_improves(Algo::Tshct, 750, 0.10);
}

/// QMIX, 1000 windows: +17.9% (sum +10.2%: seed 1 476 → 249), on AVX2 +47.2% (sum +35.7%:
/// seed 1 476 → 441); margin +5%. At 1500 windows on AVX2 the sum gained +34.6%, no more.
#[test]
fn short_training_improves_on_the_untrained_policy_qmix() {
    short_training_improves(Algo::Qmix, 1000, 0.05);
}

/// VDN, 1500 windows: +49.0% (sum +38.8%; on AVX2 the sum +41.8%); margin +2%. At 1000
/// windows the sum fell -1.0% on an earlier world (seed 1 falls).
#[test]
fn short_training_improves_on_the_untrained_policy_vdn() {
    short_training_improves(Algo::Vdn, 1500, 0.02);
}

/// COMA, 600 windows: +21.0% (sum +17.8%: seeds 0 and 1 hold, seed 2 +83%; on AVX2 the sum
/// +17.8%); margin +5%. At 300 windows the sum fell -1.8% on an earlier world.
#[test]
fn short_training_improves_on_the_untrained_policy_coma() {
    short_training_improves(Algo::Coma, 600, 0.05);
}

/// `trainer train` of the config in `cfg_file` into `out`, aborted at save step `fault`
/// (`TRAINER_FAULT_SAVE`) when one is given; whether it finished, and its stderr.
fn trainer_process(
    cfg_file: &Path,
    out: &Path,
    resume: bool,
    fault: Option<u64>,
) -> (bool, String) {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_trainer"));
    cmd.arg("train").arg("--out").arg(out);
    if resume {
        cmd.arg("--resume");
    } else {
        cmd.arg("--config").arg(cfg_file);
    }
    cmd.env_remove("TRAINER_FAULT_SAVE");
    if let Some(k) = fault {
        cmd.env("TRAINER_FAULT_SAVE", k.to_string());
    }
    let out = cmd.output().expect("starts the trainer");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_kill_at_any_step_of_a_checkpoint_save_costs_at_most_the_windows_since_the_last() {
    use trainer::store::checkpoint::SAVE_STEPS;
    // checkpoints at 24 and 48 windows and at the end (64)
    let mut cfg = tiny(Algo::Qmix, 64);
    cfg.envs = 2;
    cfg.log_every = 8;
    cfg.checkpoint_every = 24;
    cfg.eval.every = 0;
    let root = tmp("fault");
    std::fs::create_dir_all(&root).expect("dir");
    let cfg_file = root.join("tiny.toml");
    std::fs::write(&cfg_file, toml::to_string(&cfg).expect("toml")).expect("config");
    let straight = root.join("straight");
    assert!(trainer_process(&cfg_file, &straight, false, None).0);
    let want = core_metrics(&straight);
    assert!(want.len() >= 8, "a line every 8 windows");
    // every step of the first save (no checkpoint yet: killed before its rename, `--resume`
    // starts over) and of the second (the first checkpoint is there to fall back on)
    for k in 1..=2 * SAVE_STEPS {
        let run = root.join(format!("killed-{k}"));
        assert!(
            !trainer_process(&cfg_file, &run, false, Some(k)).0,
            "step {k}: the fault hook stops the run"
        );
        let (ok, log) = trainer_process(&cfg_file, &run, true, None);
        assert!(ok, "step {k}: --resume continues the run: {log}");
        // steps: 1-4 write the new checkpoint, 5 and 6 rename it into place, 7 and 8 tidy up
        let from = match k {
            1..=5 => "starting the run from the beginning".to_string(),
            6..=13 => "from its checkpoint at 24 windows".to_string(),
            _ => "from its checkpoint at 48 windows".to_string(),
        };
        assert!(log.contains(&from), "step {k}: wanted `{from}`: {log}");
        assert_eq!(core_metrics(&run), want, "step {k}: metric for metric");
        assert!(
            !run.join("checkpoint.new").exists() && !run.join("checkpoint.old").exists(),
            "step {k}: nothing left over"
        );
    }
}

/// The library's errors say what failed: a torn checkpoint, a server nobody answers on and an
/// impossible setting are different variants, each naming what it is about.
#[test]
fn a_torn_checkpoint_a_lost_server_and_a_bad_setting_are_different_errors() {
    let dir = tmp("typed-errors");
    std::fs::create_dir_all(dir.join("checkpoint")).expect("mkdir");
    std::fs::write(dir.join("checkpoint/manifest.json"), "{\"format\": 1,").expect("write");
    match Run::resume(&dir, None, &Device::Cpu) {
        Err(trainer::Error::Checkpoint { path, reason }) => {
            assert_eq!(path, dir.join("checkpoint"));
            assert!(reason.contains("manifest.json is corrupt"), "{reason}");
        }
        other => panic!("a torn checkpoint gave {other:?}"),
    }
    // nothing listens on port 1
    let games = trainer::running::runner::Games::Servers(vec!["127.0.0.1:1".into()]);
    let mut cfg = quick();
    cfg.selfplay.opponent = OpponentSpec::Scripted;
    match Run::new_on(
        cfg.clone(),
        &tmp("typed-errors-server"),
        &Device::Cpu,
        &games,
    ) {
        Err(trainer::Error::Connect { url, .. }) => assert!(url.contains("127.0.0.1:1"), "{url}"),
        other => panic!("a lost server gave {other:?}"),
    }
    cfg.selfplay.opponent = OpponentSpec::Remote;
    let in_process = trainer::running::runner::Games::InProcess;
    match Run::new_on(cfg, &tmp("typed-errors-remote"), &Device::Cpu, &in_process) {
        Err(trainer::Error::Unsupported(why)) => assert!(why.contains("--server"), "{why}"),
        other => panic!("a remote opponent without a server gave {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The README's quick-run figures come from the default run as it is now: the record beside
/// them (docs/quick_run.json) holds the run's configuration (its `config.json`, the world's
/// settings with it: robot model and version, timing, rules, rewards) and the games the figures
/// are read from, and the README shows those figures. A changed preset or default world fails
/// here until the run is measured again.
#[test]
fn the_readmes_quick_run_figures_come_from_the_default_run() {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let rec: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("docs/quick_run.json")).expect("docs/quick_run.json"),
    )
    .expect("json");
    let ran: TrainConfig = serde_json::from_value(rec["config"].clone()).expect("config");
    assert_eq!(
        ran,
        quick(),
        "configs/quick.toml changed since the quick run was measured: run it again (README)"
    );
    assert_eq!(
        ran.world,
        soccer_world::WorldConfig::default(),
        "the quick run's world is not the default world"
    );
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README");
    let games = |key: &str| -> Vec<[u32; 2]> {
        serde_json::from_value(rec[key]["results"].clone()).expect("results")
    };
    for key in ["final_match", "check"] {
        let g = games(key);
        assert!(g.len() >= 10, "{key}: {} games", g.len());
        let s = trainer::Summary::of(&g);
        let wins = g.iter().filter(|r| r[0] > r[1]).count();
        for figure in [
            format!("{:.2}–{:.2}", s.score_mean, s.concede_mean),
            format!("rate {:.3}", s.score_concede_rate),
            format!("{wins} of {}", g.len()),
        ] {
            assert!(
                readme.contains(&figure),
                "README lacks the {key} figure {figure:?} of docs/quick_run.json"
            );
        }
    }
}
