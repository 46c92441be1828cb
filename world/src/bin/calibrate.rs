//! The robot models' calibration (docs/world.md, calibration): per role top speed and the time
//! to reach 90% of it, turning rate; kick speed against command and its direction spread with
//! the ball at several offsets across the plate; lob height; jump height; the fraction of
//! robot-frames upright in random play; how still a robot told to stop stands; falls per
//! robot-minute under random commands and under the scripted team. Every model (jointed,
//! simple, legged), one table each; the last line is JSON.
//!
//! `cargo run --release -p soccer-world --bin calibrate [-- --solver-iterations N --steps-per-frame N
//! --robot-version v1|v2 --model jointed|simple|legged]`

use rand::{Rng, SeedableRng};
use rapier3d::prelude::*;
use serde_json::json;
use soccer_world::robot::RoleParams;
use soccer_world::*;

fn world(model: RobotModel, seed: u64) -> World {
    world_with_rules(model, seed, RuleSwitches::none())
}

fn world_with_rules(model: RobotModel, seed: u64, rules: RuleSwitches) -> World {
    let mut cfg = WorldConfig::default();
    cfg.robot_model = model;
    let args: Vec<String> = std::env::args().collect();
    for w in args.windows(2) {
        match w[0].as_str() {
            "--solver-iterations" => {
                cfg.timing.solver_iterations = w[1].parse().expect("a whole number")
            }
            "--steps-per-frame" => {
                cfg.timing.physics_steps_per_frame = w[1].parse().expect("a whole number")
            }
            "--robot-version" => {
                cfg.robot_version = RobotVersion::from_name(&w[1])
                    .unwrap_or_else(|| panic!("--robot-version takes v1 or v2, not {:?}", w[1]))
            }
            _ => {}
        }
    }
    cfg.rules = rules;
    World::new(cfg, seed).expect("valid config")
}

fn state(x: f32, y: f32, z: f32, heading: f32) -> BodyState {
    BodyState {
        pos: Vector::new(x, y, z),
        rot: Rotation::from_rotation_z(heading),
        linvel: Vector::ZERO,
        angvel: Vector::ZERO,
    }
}

/// Robot `i` at (x, y, heading), the others parked along the walls, the ball at `ball`.
fn scene(w: &mut World, i: usize, at: (f32, f32, f32), ball: (f32, f32)) {
    let mut s = w.field_state();
    for k in 0..N_ROBOTS {
        let x = -3.4 + 0.75 * (k % 5) as f32 + if k >= 5 { 0.3 } else { 0.0 };
        let y = if k < 5 { 2.05 } else { -2.05 };
        s.robots[k] = state(x, y, 0.045, 0.0);
    }
    s.robots[i] = state(at.0, at.1, 0.045, at.2);
    s.ball = state(ball.0, ball.1, 0.05, 0.0);
    w.set_field_state(&s);
}

fn only(i: usize, c: Command) -> [Command; N_ROBOTS] {
    let mut cmds = [Command::STOP; N_ROBOTS];
    cmds[i] = c;
    cmds
}

fn role_figures(model: RobotModel, i: usize) -> (f32, f32, f32) {
    let mut w = world(model, 1);
    scene(&mut w, i, (-3.0, 0.0, 0.0), (3.0, -1.5));
    let fwd = only(i, Command::from_action(0).expect("action 0"));
    let max = spec_speed(model, i);
    let mut t90 = f32::NAN;
    // a legged robot's speed swings within each stride: its speed is the distance walked over
    // the last half second (a wheeled robot's, the chassis' speed now)
    let mut trail = std::collections::VecDeque::new();
    let mut top = 0.0;
    for f in 1..=60 {
        w.step_frame(&fwd).expect("running");
        let p = w.robot_body(i).translation();
        trail.push_back(p);
        if trail.len() > 11 {
            trail.pop_front();
        }
        top = if model == RobotModel::Legged {
            let d = p - trail[0];
            d.x.hypot(d.y) / ((trail.len() - 1).max(1) as f32 * TimingConfig::FRAME_S)
        } else {
            w.robot_body(i).linvel().length()
        };
        if t90.is_nan() && top >= 0.9 * max {
            t90 = f as f32 * TimingConfig::FRAME_S;
        }
    }
    // turning on the spot: wheels at ±0.5
    let mut w = world(model, 1);
    scene(&mut w, i, (0.0, 0.0, 0.0), (3.0, -1.5));
    let spin = only(
        i,
        Command {
            left: -0.5,
            right: 0.5,
            ..Command::STOP
        },
    );
    for _ in 0..20 {
        w.step_frame(&spin).expect("running");
    }
    let omega = w.robot_body(i).angvel().z.abs();
    (top, t90, omega)
}

/// The ball's launch after a kick of (speed, angle) units with the ball `offset` m across the
/// plate, touching the robot's front: (speed, direction off the heading in degrees, lift in
/// degrees, peak height in m).
fn kick(model: RobotModel, speed: f32, angle: f32, offset: f32) -> (f32, f32, f32, f32) {
    let i = 3;
    let mut w = world(model, 2);
    let front = match model {
        RobotModel::Legged => legged::LegParams::of(Role::Forward).half_length + 0.01,
        _ => 0.075,
    };
    scene(&mut w, i, (0.0, 0.0, 0.0), (front + 0.05 + 0.005, offset));
    if model == RobotModel::Legged {
        // standing still on its feet first
        for _ in 0..10 {
            w.step_frame(&[Command::STOP; N_ROBOTS]).expect("running");
        }
    }
    // a legged kick draws its leg back first: its launch comes later
    let launch = if model == RobotModel::Legged { 8 } else { 4 };
    let c = only(
        i,
        Command {
            kick_speed: speed,
            kick_angle: angle,
            ..Command::STOP
        },
    );
    let mut best = Vector::ZERO;
    let mut peak: f32 = 0.0;
    for f in 0..20 {
        let cmds = if f == 0 { c } else { [Command::STOP; N_ROBOTS] };
        w.step_frame(&cmds).expect("running");
        let v = w.ball_body().linvel();
        if f < launch && v.length() > best.length() {
            best = v;
        }
        peak = peak.max(w.ball_body().translation().z - 0.05);
    }
    let flat = (best.x * best.x + best.y * best.y).sqrt();
    (
        best.length(),
        best.y.atan2(best.x).to_degrees(),
        best.z.atan2(flat).to_degrees(),
        peak,
    )
}

/// A kick's launch: speed, direction, lift, peak height.
type Shot = (f32, f32, f32, f32);

fn jump(model: RobotModel, i: usize) -> f32 {
    let mut w = world(model, 3);
    scene(&mut w, i, (0.0, 0.0, 0.0), (3.0, -1.5));
    let c = only(
        i,
        Command {
            jump: 10.0,
            ..Command::STOP
        },
    );
    let z0 = w.robot_body(i).translation().z;
    let mut peak = z0;
    for _ in 0..30 {
        w.step_frame(&c).expect("running");
        peak = peak.max(w.robot_body(i).translation().z);
    }
    peak - z0
}

/// The top speed the model is built for: the role table's (wheeled), the gait's (legged).
fn spec_speed(model: RobotModel, i: usize) -> f32 {
    let role = RobotId::from_index(i).role();
    match model {
        RobotModel::Legged => legged::LegParams::of(role).top_speed(),
        _ => RoleParams::of(role).max_speed,
    }
}

/// Falls per robot-minute over two minutes of play with every rule on (a robot fallen for
/// 3 s is taken off and brought back on its feet, docs/world.md, rules): a fall is a robot
/// upright one frame and not the next. `scripted`: both teams the built-in scripted team;
/// otherwise random discrete actions (no jumps).
fn falls_per_robot_minute(model: RobotModel, scripted: bool) -> f64 {
    use soccer_world::scripted::builtin_commands;
    let mut falls = 0u32;
    let minutes = 2.0f32;
    let seeds = 2u64;
    for seed in 0..seeds {
        let mut w = world_with_rules(model, 20 + seed, RuleSwitches::default());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20 + seed);
        let mut was = [true; N_ROBOTS];
        let mut cmds = [Command::STOP; N_ROBOTS];
        let frames = TimingConfig::frames(minutes * 60.0);
        for f in 0..frames {
            if w.referee().ended() {
                break;
            }
            if f % 2 == 0 {
                cmds = if scripted {
                    let h = builtin_commands(BuiltIn::Scripted, &w, TeamId::Home, &mut rng);
                    let a = builtin_commands(BuiltIn::Scripted, &w, TeamId::Away, &mut rng);
                    world_commands(&h, &a)
                } else {
                    std::array::from_fn(|_| {
                        Command::from_action(rng.random_range(0..20)).expect("id < 20")
                    })
                };
            }
            w.step_frame(&cmds).expect("running");
            for (i, was) in was.iter_mut().enumerate() {
                let up = robot::upright(w.robot_body(i).rotation());
                falls += (*was && !up) as u32;
                *was = up;
            }
        }
    }
    falls as f64 / (N_ROBOTS as f64 * minutes as f64 * seeds as f64)
}

fn upright_fraction(model: RobotModel) -> f64 {
    let mut w = world(model, 5);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut up, mut total) = (0u32, 0u32);
    for _ in 0..1200 {
        let cmds: [Command; N_ROBOTS] = std::array::from_fn(|_| {
            let mut c = Command::from_action(rng.random_range(0..20)).expect("id < 20");
            if rng.random::<f32>() < 0.05 {
                c.jump = 10.0;
            }
            c
        });
        w.step_frame(&cmds).expect("running");
        for i in 0..N_ROBOTS {
            total += 1;
            if robot::upright(w.robot_body(i).rotation()) {
                up += 1;
            }
        }
    }
    up as f64 / total as f64
}

/// Ten robots told to stop, one second to settle and one more measured: the largest change of
/// a chassis' height (m), the largest angular speed (rad/s) and the largest drift on the floor
/// (m) over the measured second.
fn standing(model: RobotModel) -> (f32, f32, f32) {
    let mut w = world(model, 6);
    let mut s = w.field_state();
    for i in 0..N_ROBOTS {
        s.robots[i] = state(-3.0, i as f32 * 0.45 - 2.0, 0.045, 0.0);
    }
    w.set_field_state(&s);
    let stop = [Command::STOP; N_ROBOTS];
    for _ in 0..20 {
        w.step_frame(&stop).expect("running");
    }
    let start: Vec<_> = (0..N_ROBOTS)
        .map(|i| w.robot_body(i).translation())
        .collect();
    let (mut dz, mut spin, mut drift) = (0.0f32, 0.0f32, 0.0f32);
    for _ in 0..20 {
        w.step_frame(&stop).expect("running");
        for i in 0..N_ROBOTS {
            let b = w.robot_body(i);
            let d = b.translation() - start[i];
            dz = dz.max(d.z.abs());
            drift = drift.max(d.x.hypot(d.y));
            spin = spin.max(b.angvel().length());
        }
    }
    (dz, spin, drift)
}

fn main() {
    let mut out = serde_json::Map::new();
    // `--model NAME`: that model alone
    let args: Vec<String> = std::env::args().collect();
    let only = args
        .windows(2)
        .find(|w| w[0] == "--model")
        .map(|w| RobotModel::from_name(&w[1]).expect("--model: jointed, simple or legged"));
    for model in RobotModel::ALL {
        if only.is_some_and(|m| m != model) {
            continue;
        }
        let name = model.name();
        println!("## robot_model = \"{name}\"\n");
        println!("| role | top speed m/s (spec) | time to 90% s | turn rate rad/s (wheels ±0.5) | jump height m |");
        println!("|---|---|---|---|---|");
        let mut roles = Vec::new();
        for (i, role) in [(0, "GK"), (1, "D"), (3, "F")] {
            let (top, t90, omega) = role_figures(model, i);
            let spec = spec_speed(model, i);
            let h = jump(model, i);
            println!("| {role} | {top:.2} ({spec:.2}) | {t90:.2} | {omega:.1} | {h:.3} |");
            roles.push(json!({"role": role, "top_speed": top, "t90_s": t90, "turn_rad_s": omega, "jump_m": h}));
        }
        println!();
        println!("| kick (speed, angle) units | commanded m/s, ° | ball speed m/s (offsets 0, ±0.03, ±0.06 m) | direction ° | lift ° | peak height m |");
        println!("|---|---|---|---|---|---|");
        let mut kicks = Vec::new();
        for (s, a) in [
            (2.0f32, 0.0f32),
            (5.0, 0.0),
            (8.0, 0.0),
            (10.0, 0.0),
            (8.0, 8.0),
            (10.0, 8.0),
        ] {
            let shots: Vec<_> = [0.0f32, 0.03, -0.03, 0.06, -0.06]
                .iter()
                .map(|o| kick(model, s, a, *o))
                .collect();
            let fmt = |f: &dyn Fn(&Shot) -> f32| {
                shots
                    .iter()
                    .map(|k| format!("{:.2}", f(k)))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            println!(
                "| ({s}, {a}) | {:.2}, {:.0} | {} | {} | {} | {} |",
                s * 0.75,
                a * 5.0,
                fmt(&|k| k.0),
                fmt(&|k| k.1),
                fmt(&|k| k.2),
                fmt(&|k| k.3)
            );
            kicks.push(json!({"speed_units": s, "angle_units": a, "shots": shots.iter().map(|k| json!({"speed": k.0, "direction_deg": k.1, "lift_deg": k.2, "peak_m": k.3})).collect::<Vec<_>>()}));
        }
        let up = upright_fraction(model);
        println!("\nupright in random play (60 s, 5% jumps): {:.3}", up);
        let (dz, spin, drift) = standing(model);
        println!(
            "standing (told to stop, the second second): height within {:.4} m, turning at most {:.3} rad/s, drift {:.4} m\n",
            dz, spin, drift
        );
        let random_falls = falls_per_robot_minute(model, false);
        let scripted_falls = falls_per_robot_minute(model, true);
        println!(
            "falls per robot-minute (every rule on, 2 × 2 min): {random_falls:.2} under random actions, {scripted_falls:.2} under the scripted team\n"
        );
        out.insert(
            name.into(),
            json!({"roles": roles, "kicks": kicks, "upright_fraction": up,
                   "standing": {"height_m": dz, "angvel_rad_s": spin, "drift_m": drift},
                   "falls_per_robot_minute": {"random": random_falls, "scripted": scripted_falls}}),
        );
    }
    println!("{}", serde_json::Value::Object(out));
}
