//! Joint benchmark (a measurement for docs/world.md's speed target, not part of the world): the
//! jointed robot model's ten robots on the world's static field, stepped with the world's
//! integration parameters, once with their wheels and plates on rapier impulse joints (as the
//! world builds them today) and once with the same joints as reduced-coordinate multibody joints
//! (the chassis as each multibody's root link). Both are driven by the same deterministic
//! pseudo-random commands, a new one every decision (2 frames): wheel speeds within ± the role's
//! top speed, kicks and jumps now and then. Prints, per model, physics steps a second, the
//! real-time factor and a sanity check that the robots behave alike; the last line is JSON.
//!
//! `target/debug/joint_bench [--seconds S] [--rounds R] [--first impulse|multibody] [--seed N]
//! [--model impulse|multibody|both] [--kick-odds P] [--jump-odds P] [--mb-default-damping]`
//!
//! What it reuses from the world: `field::build_static` (the half-space floor and the walls),
//! `jointed::chassis_collider` and `jointed::build` (every body, collider and joint exactly as the
//! world makes them), `jointed::drive` (the impulse model's motors), `robot::trigger` and
//! `robot::tick` (the kick's and jump's timing), `RoleParams` and `TimingConfig`. The multibody
//! rig is built by `jointed::build` too; its four impulse joints a robot are then removed and
//! their `GenericJoint` data inserted unchanged into the `MultibodyJointSet` (same anchors,
//! axes, limits, motor models and force caps). Its motors are driven by `drive_multibody`, a copy
//! of `jointed::drive` with the same `jointed::WHEEL_GAIN`, `RETURN_STIFFNESS` and `RETURN_DAMPING`. Not in the rig: the ball, the referee, observations
//! and rewards (the world's non-joint overhead; docs/world.md's simple model runs 243x).
//!
//! Two differences rapier imposes on multibodies, handled here:
//! - every free angular degree of freedom of a multibody gets a default damping of 0.1 (the
//!   root's three and each wheel's spin: 0.1 N·m·s/rad against a wheel torque of 0.4–1.2 N·m at
//!   up to 64 rad/s), which impulse joints do not have: zeroed unless `--mb-default-damping`;
//! - a rigid body's own linear damping is ignored for multibody links (the world damps a toppled
//!   chassis at 3/s): given instead as the root's linear degrees of freedom's damping.

mod rig;

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use serde_json::json;
use soccer_world::robot;
use soccer_world::{Command, TimingConfig, N_ROBOTS};

use rig::{Joints, Rig};

/// Frames a decision lasts (the default `timing.frame_skip`).
const FRAMES_PER_DECISION: u32 = 2;

/// How often a decision kicks and jumps.
#[derive(Debug, Clone, Copy)]
struct Odds {
    kick: f64,
    jump: f64,
}

/// One decision's commands: 40% straight (both wheels alike), the rest independent wheels;
/// a kick and a full jump at `odds` (10% and 5% by default).
fn random_commands(rng: &mut ChaCha8Rng, odds: Odds) -> [Command; N_ROBOTS] {
    std::array::from_fn(|_| {
        let (left, right) = if rng.random_bool(0.4) {
            let v = rng.random_range(0.5..=1.0) * if rng.random_bool(0.7) { 1.0 } else { -1.0 };
            (v, v)
        } else {
            (rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0))
        };
        let kick = rng.random_bool(odds.kick);
        Command {
            left,
            right,
            kick_speed: if kick {
                rng.random_range(3.0..=10.0)
            } else {
                0.0
            },
            kick_angle: if kick {
                rng.random_range(0.0..=6.0)
            } else {
                0.0
            },
            jump: if rng.random_bool(odds.jump) {
                10.0
            } else {
                0.0
            },
            dribble: false,
        }
    })
}

/// What one run measured.
#[derive(Debug, Clone, Default)]
struct Figures {
    frames: u64,
    steps: u64,
    wall_s: f64,
    /// This thread's time on a CPU (Linux schedstat), which the machine's other load does not
    /// inflate as it does the wall time.
    cpu_s: f64,
    /// Mean horizontal chassis speed over every frame and robot (m/s).
    mean_speed: f64,
    /// Mean over robots of the highest horizontal speed each reached (m/s).
    mean_peak_speed: f64,
    /// Mean of (forward speed / commanded speed) at the end of straight decisions, upright
    /// robots only.
    straight_tracking: f64,
    upright_end: f64,
    upright_mean: f64,
    /// Kick plate's extension over the physics steps a kick drives it, and mean peak per kick (m).
    kick_ext_mean: f64,
    kick_ext_peak: f64,
    kicks: u64,
    /// Jump plate's extension over the steps a jump pushes, and the mean peak chassis rise (m).
    jump_ext_mean: f64,
    jump_rise_peak: f64,
    jumps: u64,
    /// Mean wheel-centre distance from its anchor (m): impulse joints drift, multibody ones not.
    wheel_drift: f64,
    finite: bool,
}

impl Figures {
    fn steps_per_s(&self) -> f64 {
        self.steps as f64 / self.wall_s
    }

    fn realtime(&self) -> f64 {
        self.game_s() / self.wall_s
    }

    fn cpu_steps_per_s(&self) -> f64 {
        self.steps as f64 / self.cpu_s
    }

    fn cpu_realtime(&self) -> f64 {
        self.game_s() / self.cpu_s
    }

    fn game_s(&self) -> f64 {
        self.frames as f64 * TimingConfig::FRAME_S as f64
    }

    fn to_json(&self) -> serde_json::Value {
        json!({
            "physics_steps_per_s": round(self.steps_per_s(), 0),
            "realtime_factor": round(self.realtime(), 1),
            "wall_s": round(self.wall_s, 3),
            "cpu_physics_steps_per_s": round(self.cpu_steps_per_s(), 0),
            "cpu_realtime_factor": round(self.cpu_realtime(), 1),
            "cpu_s": round(self.cpu_s, 3),
            "steps": self.steps,
            "mean_speed": round(self.mean_speed, 3),
            "mean_peak_speed": round(self.mean_peak_speed, 3),
            "straight_tracking": round(self.straight_tracking, 3),
            "upright_end": round(self.upright_end, 3),
            "upright_mean": round(self.upright_mean, 3),
            "kicks": self.kicks,
            "kick_extension_mean": round(self.kick_ext_mean, 4),
            "kick_extension_peak": round(self.kick_ext_peak, 4),
            "jumps": self.jumps,
            "jump_extension_mean": round(self.jump_ext_mean, 4),
            "jump_rise_peak": round(self.jump_rise_peak, 4),
            "wheel_drift": round(self.wheel_drift, 5),
            "finite": self.finite,
        })
    }
}

/// Seconds this thread has run on a CPU, from /proc/thread-self/schedstat (Linux).
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

fn round(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

/// Plays `seconds` of game time on a fresh rig of `joints`.
fn run(joints: Joints, seconds: f64, seed: u64, odds: Odds, mb_default_damping: bool) -> Figures {
    let mut rig = Rig::new(joints, seed, mb_default_damping);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let frames = (seconds / TimingConfig::FRAME_S as f64).round() as u64;
    let rest_z: [f32; N_ROBOTS] =
        std::array::from_fn(|i| rig.physics.bodies[rig.chassis[i]].translation().z);
    // per-step samples: (sum, count) of kick and jump plate extensions while driven
    let mut kick_ext = (0.0f64, 0u64);
    let mut jump_ext = (0.0f64, 0u64);
    // per-robot peaks of the kick or jump in progress
    let mut kick_peak = [0.0f32; N_ROBOTS];
    let mut jump_peak = [0.0f32; N_ROBOTS];
    let mut kick_peaks = (0.0f64, 0u64);
    let mut jump_peaks = (0.0f64, 0u64);
    // kick_extending and jump_steps after the last step's tick: a step drove the plate if
    // either the value before or after its tick is positive
    let mut prev_kick = [0u32; N_ROBOTS];
    let mut prev_jump = [0u32; N_ROBOTS];
    let mut in_kick = [false; N_ROBOTS];
    let mut jump_window = [0u32; N_ROBOTS];
    let (mut speed_sum, mut upright_n, mut samples) = (0.0f64, 0u64, 0u64);
    let mut peak_speed = [0.0f32; N_ROBOTS];
    let (mut track_sum, mut track_n) = (0.0f64, 0u64);
    let (mut drift_sum, mut drift_n) = (0.0f64, 0u64);
    let mut cmds = [Command::STOP; N_ROBOTS];
    // the clocks run over the whole loop: the samples taken in it are a few microseconds a
    // frame against milliseconds of physics
    let t0 = Instant::now();
    let cpu0 = thread_cpu_s();
    for frame in 0..frames {
        let decision_start = frame % FRAMES_PER_DECISION as u64 == 0;
        if decision_start {
            cmds = random_commands(&mut rng, odds);
        }
        rig.frame(&cmds, |rig| {
            for i in 0..N_ROBOTS {
                let (k, j) = rig.plate_extensions(i);
                let act = &rig.act[i];
                let kicking = act.kick_extending > 0 || prev_kick[i] > 0;
                let jumping = act.jump_steps > 0 || prev_jump[i] > 0;
                prev_kick[i] = act.kick_extending;
                prev_jump[i] = act.jump_steps;
                if kicking {
                    kick_ext.0 += k as f64;
                    kick_ext.1 += 1;
                    kick_peak[i] = if in_kick[i] { kick_peak[i].max(k) } else { k };
                    in_kick[i] = true;
                } else if in_kick[i] {
                    kick_peaks.0 += kick_peak[i] as f64;
                    kick_peaks.1 += 1;
                    in_kick[i] = false;
                }
                if jumping {
                    jump_ext.0 += j as f64;
                    jump_ext.1 += 1;
                    // watch the rise for half a second after the push
                    if jump_window[i] == 0 {
                        jump_peak[i] = 0.0;
                    }
                    jump_window[i] = 50;
                }
                if jump_window[i] > 0 {
                    let rise = rig.physics.bodies[rig.chassis[i]].translation().z - rest_z[i];
                    jump_peak[i] = jump_peak[i].max(rise);
                    jump_window[i] -= 1;
                    if jump_window[i] == 0 {
                        jump_peaks.0 += jump_peak[i] as f64;
                        jump_peaks.1 += 1;
                    }
                }
            }
        });
        for i in 0..N_ROBOTS {
            let b = &rig.physics.bodies[rig.chassis[i]];
            let v = b.linvel();
            let speed = Vector::new(v.x, v.y, 0.0).length();
            speed_sum += speed as f64;
            peak_speed[i] = peak_speed[i].max(speed);
            samples += 1;
            let up = robot::upright(b.rotation());
            upright_n += up as u64;
            let c = &cmds[i];
            if !decision_start && up && c.left == c.right {
                let fwd = *b.rotation() * Vector::X;
                let want = c.left * rig.params[i].max_speed;
                track_sum += (v.dot(fwd) / want) as f64;
                track_n += 1;
            }
            drift_sum += rig.wheel_drift(i) as f64;
            drift_n += 1;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu = thread_cpu_s().zip(cpu0).map(|(b, a)| b - a);
    let mut finite = true;
    let mut upright_end = 0u64;
    for i in 0..N_ROBOTS {
        let b = &rig.physics.bodies[rig.chassis[i]];
        finite &= b.translation().is_finite() && b.linvel().is_finite();
        upright_end += robot::upright(b.rotation()) as u64;
    }
    let mean = |(s, n): (f64, u64)| if n > 0 { s / n as f64 } else { f64::NAN };
    Figures {
        frames,
        steps: frames * rig.spf as u64,
        wall_s: wall,
        cpu_s: cpu.unwrap_or(f64::NAN),
        mean_speed: speed_sum / samples as f64,
        mean_peak_speed: peak_speed.iter().map(|&s| s as f64).sum::<f64>() / N_ROBOTS as f64,
        straight_tracking: mean((track_sum, track_n)),
        upright_end: upright_end as f64 / N_ROBOTS as f64,
        upright_mean: upright_n as f64 / samples as f64,
        kick_ext_mean: mean(kick_ext),
        kick_ext_peak: mean(kick_peaks),
        kicks: kick_peaks.1,
        jump_ext_mean: mean(jump_ext),
        jump_rise_peak: mean(jump_peaks),
        jumps: jump_peaks.1,
        wheel_drift: mean((drift_sum, drift_n)),
        finite,
    }
}

/// Untimed trials on fresh rigs: every robot full ahead for 1.5 s (its peak forward speed over
/// its role's top speed, mean over robots, and the time it took to reach 90% of it), then, from
/// rest, one full jump each (the chassis' peak rise and the fraction upright 2 s later).
#[derive(Debug, Clone, Copy)]
struct Trials {
    top_speed_fraction: f64,
    /// Mean time to 90% of top speed over the robots that reached it, and how many did.
    time_to_90: f64,
    reached_90: usize,
    jump_rise: f64,
    upright_after_jump: f64,
}

fn trials(joints: Joints, seed: u64, mb_default_damping: bool) -> Trials {
    let ahead = Command {
        left: 1.0,
        right: 1.0,
        ..Command::STOP
    };
    let mut rig = Rig::new(joints, seed, mb_default_damping);
    // the peak over the trial: robots heading for a wall stop there
    let mut peak_fraction = [0.0f32; N_ROBOTS];
    let mut reached_90 = [None; N_ROBOTS];
    for f in 0..TimingConfig::frames(1.5) {
        rig.frame(&[ahead; N_ROBOTS], |_| {});
        for i in 0..N_ROBOTS {
            let b = &rig.physics.bodies[rig.chassis[i]];
            let fraction = b.linvel().dot(*b.rotation() * Vector::X) / rig.params[i].max_speed;
            peak_fraction[i] = peak_fraction[i].max(fraction);
            if fraction >= 0.9 && reached_90[i].is_none() {
                reached_90[i] = Some((f + 1) as f64 * TimingConfig::FRAME_S as f64);
            }
        }
    }
    let top_speed_fraction = peak_fraction.iter().map(|&p| p as f64).sum::<f64>() / N_ROBOTS as f64;
    let reached: Vec<f64> = reached_90.iter().flatten().copied().collect();
    let time_to_90 = if reached.is_empty() {
        f64::NAN
    } else {
        reached.iter().sum::<f64>() / reached.len() as f64
    };
    let mut rig = Rig::new(joints, seed, mb_default_damping);
    // settle on the wheels first
    for _ in 0..10 {
        rig.frame(&[Command::STOP; N_ROBOTS], |_| {});
    }
    let rest_z: [f32; N_ROBOTS] =
        std::array::from_fn(|i| rig.physics.bodies[rig.chassis[i]].translation().z);
    let mut peak = [0.0f32; N_ROBOTS];
    let jump = Command {
        jump: 10.0,
        ..Command::STOP
    };
    for f in 0..TimingConfig::frames(2.0) {
        let cmds = if f == 0 { jump } else { Command::STOP };
        rig.frame(&[cmds; N_ROBOTS], |rig| {
            for i in 0..N_ROBOTS {
                let z = rig.physics.bodies[rig.chassis[i]].translation().z;
                peak[i] = peak[i].max(z - rest_z[i]);
            }
        });
    }
    let upright = (0..N_ROBOTS)
        .filter(|&i| robot::upright(rig.physics.bodies[rig.chassis[i]].rotation()))
        .count();
    Trials {
        top_speed_fraction,
        time_to_90,
        reached_90: reached.len(),
        jump_rise: peak.iter().map(|&p| p as f64).sum::<f64>() / N_ROBOTS as f64,
        upright_after_jump: upright as f64 / N_ROBOTS as f64,
    }
}

fn report(joints: Joints, round: usize, f: &Figures) {
    eprintln!(
        "round {round} {:>9}: {:>6.0} physics steps/s, {:>6.1}x real time ({} steps in {:.3} s; \
         on CPU time {:.0} steps/s, {:.1}x); \
         speed mean {:.3} peak {:.3} m/s, straight tracking {:.3}; upright end {:.2} mean {:.3}; \
         kick plate {:.4} m mean, {:.4} m peak ({} kicks); jump plate {:.4} m, rise {:.4} m \
         ({} jumps); wheel drift {:.5} m{}",
        joints.name(),
        f.steps_per_s(),
        f.realtime(),
        f.steps,
        f.wall_s,
        f.cpu_steps_per_s(),
        f.cpu_realtime(),
        f.mean_speed,
        f.mean_peak_speed,
        f.straight_tracking,
        f.upright_end,
        f.upright_mean,
        f.kick_ext_mean,
        f.kick_ext_peak,
        f.kicks,
        f.jump_ext_mean,
        f.jump_rise_peak,
        f.jumps,
        f.wheel_drift,
        if f.finite { "" } else { "; NON-FINITE STATE" },
    );
}

fn main() {
    let mut seconds = 20.0f64;
    let mut rounds = 1usize;
    let mut first = Joints::Impulse;
    let mut only: Option<Joints> = None;
    let mut seed = 1u64;
    let mut mb_default_damping = false;
    let mut odds = Odds {
        kick: 0.1,
        jump: 0.05,
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut k = 0;
    while k < args.len() {
        let value = |k: usize| {
            args.get(k + 1)
                .unwrap_or_else(|| panic!("{} takes a value", args[k]))
        };
        match args[k].as_str() {
            "--seconds" => seconds = value(k).parse().expect("--seconds takes a number"),
            "--rounds" => rounds = value(k).parse().expect("--rounds takes a count"),
            "--kick-odds" => odds.kick = value(k).parse().expect("--kick-odds takes 0..1"),
            "--jump-odds" => odds.jump = value(k).parse().expect("--jump-odds takes 0..1"),
            "--seed" => seed = value(k).parse().expect("--seed takes a number"),
            "--first" => first = Joints::from_name(value(k)).expect("impulse or multibody"),
            "--model" => {
                only = match value(k).as_str() {
                    "both" => None,
                    s => Some(Joints::from_name(s).expect("impulse, multibody or both")),
                }
            }
            "--mb-default-damping" => {
                mb_default_damping = true;
                k += 1;
                continue;
            }
            other => panic!("unknown argument {other}"),
        }
        k += 2;
    }
    let other = |j: Joints| match j {
        Joints::Impulse => Joints::Multibody,
        Joints::Multibody => Joints::Impulse,
    };
    let mut results: Vec<(Joints, Figures)> = Vec::new();
    for r in 0..rounds {
        // alternate which model goes first
        let lead = if r % 2 == 0 { first } else { other(first) };
        for j in [lead, other(lead)] {
            if only.is_some_and(|o| o != j) {
                continue;
            }
            let f = run(j, seconds, seed, odds, mb_default_damping);
            report(j, r, &f);
            results.push((j, f));
        }
    }
    let summary = |j: Joints| {
        let runs: Vec<&Figures> = results
            .iter()
            .filter(|(k, _)| *k == j)
            .map(|(_, f)| f)
            .collect();
        if runs.is_empty() {
            return None;
        }
        let n = runs.len() as f64;
        let rt: Vec<f64> = runs.iter().map(|f| round(f.realtime(), 1)).collect();
        let cpu_rt: Vec<f64> = runs.iter().map(|f| round(f.cpu_realtime(), 1)).collect();
        let mean_rt = runs.iter().map(|f| f.realtime()).sum::<f64>() / n;
        let mean_cpu_rt = runs.iter().map(|f| f.cpu_realtime()).sum::<f64>() / n;
        // the behaviour is deterministic: the last run's figures stand for all
        let mut figures = runs[runs.len() - 1].to_json();
        figures["runs"] = json!(runs.len());
        figures["physics_steps_per_s"] = json!(round(
            runs.iter().map(|f| f.steps_per_s()).sum::<f64>() / n,
            0
        ));
        figures["realtime_factor"] = json!(round(mean_rt, 1));
        figures["realtime_factor_runs"] = json!(rt);
        figures["cpu_physics_steps_per_s"] = json!(round(
            runs.iter().map(|f| f.cpu_steps_per_s()).sum::<f64>() / n,
            0
        ));
        figures["cpu_realtime_factor"] = json!(round(mean_cpu_rt, 1));
        figures["cpu_realtime_factor_runs"] = json!(cpu_rt);
        Some((mean_rt, mean_cpu_rt, figures))
    };
    let mut imp = summary(Joints::Impulse);
    let mut mb = summary(Joints::Multibody);
    for (j, s) in [(Joints::Impulse, &mut imp), (Joints::Multibody, &mut mb)] {
        if let Some((_, _, figures)) = s {
            let t = trials(j, seed, mb_default_damping);
            eprintln!(
                "trials {:>9}: full ahead: peak {:.3} of top speed, 90% after {:.2} s ({}/10); \
                 one jump from rest: rise {:.4} m, upright 2 s later {:.2}",
                j.name(),
                t.top_speed_fraction,
                t.time_to_90,
                t.reached_90,
                t.jump_rise,
                t.upright_after_jump
            );
            figures["trial_top_speed_fraction"] = json!(round(t.top_speed_fraction, 3));
            figures["trial_time_to_90_s"] = json!(round(t.time_to_90, 3));
            figures["trial_reached_90"] = json!(t.reached_90);
            figures["trial_jump_rise"] = json!(round(t.jump_rise, 4));
            figures["trial_upright_after_jump"] = json!(round(t.upright_after_jump, 2));
        }
    }
    let (ratio, cpu_ratio) = match (&imp, &mb) {
        (Some((i, ic, _)), Some((m, mc, _))) => (json!(round(m / i, 3)), json!(round(mc / ic, 3))),
        _ => (serde_json::Value::Null, serde_json::Value::Null),
    };
    if let (Some(r), Some(c)) = (ratio.as_f64(), cpu_ratio.as_f64()) {
        eprintln!("multibody / impulse real-time factor: {r:.3} (on CPU time {c:.3})");
    }
    let out = json!({
        "seconds": seconds,
        "rounds": rounds,
        "seed": seed,
        "mb_default_damping": mb_default_damping,
        "kick_odds": odds.kick,
        "jump_odds": odds.jump,
        "impulse": imp.map(|(_, _, f)| f),
        "multibody": mb.map(|(_, _, f)| f),
        "multibody_over_impulse": ratio,
        "multibody_over_impulse_cpu": cpu_ratio,
    });
    println!("{out}");
}
