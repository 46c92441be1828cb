//! World throughput benchmark: one full 5 vs 5 world (rules, observations and rewards
//! included; random commands from the learners' 20 discrete actions, kicks among them) on one
//! thread for a fixed time for each robot model (jointed, simple and legged), then a batch of worlds on all cores. Prints a
//! final JSON line.
//!
//! `cargo run --release -p soccer-world --bin world_bench [-- --seconds S --worlds N --jumps F
//! --steps-per-frame N --solver-iterations N --robot-version v1|v2]` (`--jumps`: the fraction of robot-decisions with
//! a full jump on top, 0 by default as in the learners' actions; the last two change the default
//! world's timing, to compare variants side by side)
//!
//! Before timing, each model plays a fixed 1,000 decisions of seeded random commands and the
//! JSON gives the SHA-256 of every body's pose and velocity bits at the end (`jointed_digest`,
//! `simple_digest`): two builds (other compiler flags, another profile) whose digests agree play
//! the same game bit for bit on this machine.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use soccer_world::{
    Call, Command, EnvBatch, RobotModel, RobotVersion, SoccerEnv, WorldConfig, N_ACTIONS, N_ROBOTS,
};

struct Tally {
    decisions: u64,
    frames: u64,
    goals: u64,
    restarts: u64,
    upright_samples: u64,
    active_samples: u64,
    samples: u64,
}

/// A full jump on this fraction of robot-decisions (`--jumps`). None by default, as in the
/// learners' 20 actions: jumps topple robots, and the foul-zone rule takes a robot fallen for
/// 3 s off the field for 5 s, so a world with jumps has fewer robots to simulate (0.05 runs the
/// jointed world 15–20% faster, with ~17% of robot-frames in the foul zone).
const DEFAULT_JUMPS: f64 = 0.0;

fn random_commands(rng: &mut ChaCha8Rng, jumps: f64) -> [Command; N_ROBOTS] {
    std::array::from_fn(|_| {
        let a = rng.random_range(0..N_ACTIONS as u32);
        let mut c = Command::from_action(a).unwrap_or(Command::STOP);
        if rng.random_bool(jumps) {
            c.jump = 10.0;
        }
        c
    })
}

/// The SHA-256 of every robot's and the ball's pose and velocity bits after `decisions` fixed
/// decisions of seeded random commands.
fn state_digest(cfg: &WorldConfig, decisions: u32) -> String {
    use sha2::Digest;
    let mut env = SoccerEnv::new(cfg.clone(), 5).expect("default config is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for _ in 0..decisions {
        if env.game_over() {
            env.reset().expect("reset");
        }
        env.step(&random_commands(&mut rng, DEFAULT_JUMPS))
            .expect("step");
    }
    let mut h = sha2::Sha256::new();
    let w = env.world();
    for b in (0..N_ROBOTS)
        .map(|i| w.robot_body(i))
        .chain([w.ball_body()])
    {
        let r = b.rotation();
        let parts = [b.translation(), b.linvel(), b.angvel()];
        for x in parts
            .iter()
            .flat_map(|v| [v.x, v.y, v.z])
            .chain([r.x, r.y, r.z, r.w])
        {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn run_single(cfg: &WorldConfig, seconds: f64, jumps: f64) -> (Tally, f64) {
    let mut env = SoccerEnv::new(cfg.clone(), 1).expect("default config is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut t = Tally {
        decisions: 0,
        frames: 0,
        goals: 0,
        restarts: 0,
        upright_samples: 0,
        active_samples: 0,
        samples: 0,
    };
    let start = Instant::now();
    let limit = Duration::from_secs_f64(seconds);
    while start.elapsed() < limit {
        for _ in 0..50 {
            if env.game_over() {
                env.reset().expect("reset");
            }
            let cmds = random_commands(&mut rng, jumps);
            let s = env.step(&cmds).expect("step");
            t.decisions += 1;
            t.frames += s.frames as u64;
            match s.call {
                Call::Goal { .. } => t.goals += 1,
                Call::None => {}
                _ => t.restarts += 1,
            }
            for i in 0..N_ROBOTS {
                let b = env.world().robot_body(i);
                t.samples += 1;
                t.active_samples += b.is_enabled() as u64;
                if (*b.rotation() * rapier3d::prelude::Vector::Z).z > 0.9 {
                    t.upright_samples += 1;
                }
            }
        }
    }
    (t, start.elapsed().as_secs_f64())
}

fn run_batch(cfg: &WorldConfig, worlds: usize, seconds: f64, jumps: f64) -> (u64, f64) {
    let mut batch = EnvBatch::new(cfg, worlds, 3).expect("batch");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut frames = 0u64;
    let start = Instant::now();
    while worlds > 0 && start.elapsed().as_secs_f64() < seconds {
        let cmds: Vec<_> = (0..worlds)
            .map(|_| random_commands(&mut rng, jumps))
            .collect();
        for s in batch.step(&cmds).expect("batch step") {
            frames += s.frames as u64;
        }
    }
    (frames, start.elapsed().as_secs_f64())
}

fn main() {
    let mut seconds = 10.0;
    let mut jumps = DEFAULT_JUMPS;
    let mut worlds = 2 * std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    // the default world's model first (the JSON's top-level keys), then the other model on one
    // thread beside it, with the ratio of their real-time factors
    let mut cfg = WorldConfig::default();
    let args: Vec<String> = std::env::args().collect();
    for w in args.windows(2) {
        let whole = || {
            w[1].parse()
                .unwrap_or_else(|_| panic!("{} takes a whole number, not {:?}", w[0], w[1]))
        };
        match w[0].as_str() {
            "--seconds" => seconds = w[1].parse().expect("--seconds takes a number"),
            "--worlds" => worlds = w[1].parse().expect("--worlds takes a number"),
            "--jumps" => {
                jumps = w[1]
                    .parse()
                    .ok()
                    .filter(|j| (0.0..=1.0).contains(j))
                    .unwrap_or_else(|| panic!("--jumps takes a fraction 0..1, not {:?}", w[1]))
            }
            "--steps-per-frame" => cfg.timing.physics_steps_per_frame = whole(),
            "--solver-iterations" => cfg.timing.solver_iterations = whole(),
            "--robot-version" => {
                cfg.robot_version = RobotVersion::from_name(&w[1])
                    .unwrap_or_else(|| panic!("--robot-version takes v1 or v2, not {:?}", w[1]))
            }
            _ => {}
        }
    }
    cfg.validate().expect("a valid timing");
    let other_model = RobotModel::ALL
        .into_iter()
        .find(|m| *m != cfg.robot_model)
        .unwrap_or(cfg.robot_model);
    let spf = cfg.timing.physics_steps_per_frame as f64;
    let digest = state_digest(&cfg, 1000);
    let (t, el) = run_single(&cfg, seconds, jumps);
    let frames_per_s = t.frames as f64 / el;
    let physics_steps_per_s = frames_per_s * spf;
    let realtime = frames_per_s * 0.05;
    eprintln!(
        "{}: one thread: {:.0} frames/s, {:.0} physics steps/s, {:.1}x real time; {} goals, {} other restarts in {} frames; upright {:.1}%, on the field {:.1}%",
        cfg.robot_model.name(), frames_per_s, physics_steps_per_s, realtime, t.goals, t.restarts, t.frames,
        100.0 * t.upright_samples as f64 / t.samples as f64,
        100.0 * t.active_samples as f64 / t.samples as f64
    );
    let mut other = cfg.clone();
    other.robot_model = other_model;
    let other_digest = state_digest(&other, 1000);
    let (ot, oel) = run_single(&other, seconds, jumps);
    let other_rt = ot.frames as f64 / oel * 0.05;
    eprintln!(
        "{}: one thread: {:.1}x real time; {} goals in {} frames; upright {:.1}%, on the field {:.1}%",
        other_model.name(),
        other_rt,
        ot.goals,
        ot.frames,
        100.0 * ot.upright_samples as f64 / ot.samples as f64,
        100.0 * ot.active_samples as f64 / ot.samples as f64
    );
    // the legged model (docs/world.md, legged robots) beside them, on one thread alike
    let mut legged = cfg.clone();
    legged.robot_model = RobotModel::Legged;
    let legged_digest = state_digest(&legged, 1000);
    let (lt, lel) = run_single(&legged, seconds, jumps);
    let legged_rt = lt.frames as f64 / lel * 0.05;
    eprintln!(
        "legged: one thread: {:.1}x real time; {} goals in {} frames; upright {:.1}%, on the field {:.1}%",
        legged_rt,
        lt.goals,
        lt.frames,
        100.0 * lt.upright_samples as f64 / lt.samples as f64,
        100.0 * lt.active_samples as f64 / lt.samples as f64
    );
    let (bf, bel) = run_batch(&cfg, worlds, seconds, jumps);
    let cores = rayon::current_num_threads();
    let batch_rt = bf as f64 / bel * 0.05;
    eprintln!(
        "batch of {worlds} worlds on {cores} threads: {:.0} frames/s, {:.1}x real time",
        bf as f64 / bel,
        batch_rt
    );
    let (jointed_rt, simple_rt, jointed_digest, simple_digest) =
        if cfg.robot_model == RobotModel::Jointed {
            (realtime, other_rt, &digest, &other_digest)
        } else {
            (other_rt, realtime, &other_digest, &digest)
        };
    println!(
        "{{\"robot_model\": \"{}\", \"robot_version\": \"{}\", \"physics_steps_per_s\": {:.0}, \"frames_per_s\": {:.0}, \"decisions_per_s\": {:.0}, \"realtime_factor\": {:.1}, \"batch_realtime_factor\": {:.1}, \"batch_worlds\": {}, \"threads\": {}, \"upright_fraction\": {:.3}, \"active_fraction\": {:.3}, \"goals\": {}, \"jointed_realtime_factor\": {:.1}, \"simple_realtime_factor\": {:.1}, \"jointed_over_simple\": {:.3}, \"jointed_upright_fraction\": {:.3}, \"jointed_digest\": \"{}\", \"simple_digest\": \"{}\", \"legged_realtime_factor\": {:.1}, \"legged_over_simple\": {:.3}, \"legged_upright_fraction\": {:.3}, \"legged_active_fraction\": {:.3}, \"legged_digest\": \"{}\", \"jumps\": {}, \"seconds\": {}}}",
        cfg.robot_model.name(),
        cfg.robot_version.name(),
        physics_steps_per_s,
        frames_per_s,
        t.decisions as f64 / el,
        realtime,
        batch_rt,
        worlds,
        cores,
        t.upright_samples as f64 / t.samples as f64,
        t.active_samples as f64 / t.samples as f64,
        t.goals,
        jointed_rt,
        simple_rt,
        jointed_rt / simple_rt,
        if other_model == RobotModel::Jointed {
            ot.upright_samples as f64 / ot.samples as f64
        } else {
            t.upright_samples as f64 / t.samples as f64
        },
        jointed_digest,
        simple_digest,
        legged_rt,
        legged_rt / simple_rt,
        lt.upright_samples as f64 / lt.samples as f64,
        lt.active_samples as f64 / lt.samples as f64,
        legged_digest,
        jumps,
        seconds
    );
}
