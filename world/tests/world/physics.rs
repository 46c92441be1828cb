//! Physics sanity per role, for both robot models: top speed, acceleration by mass, kick speed
//! and angle, jump.
//! The wheeled models only: the legged one has its own physics tests (legged.rs).

use soccer_world::jointed::CLEARANCE;
use soccer_world::robot::{RoleParams, HALF_HEIGHT, JUMP_STROKE};
use soccer_world::*;

use crate::support::*;

fn forward() -> Command {
    Command::from_action(0).expect("action 0")
}

#[test]
fn forward_reaches_role_top_speed_within_10_percent() {
    for model in RobotModel::WHEELED {
        forward_top_speed(model);
    }
}

fn forward_top_speed(model: RobotModel) {
    for (i, role) in [
        (0, Role::Goalkeeper),
        (1, Role::Defender),
        (3, Role::Forward),
    ] {
        let mut w = model_world(model, no_rules());
        scene(&mut w, &[(i, -3.0, 0.0, 0.0)], (3.0, -1.5));
        let mut cmds = stop();
        cmds[i] = forward();
        run(&mut w, &cmds, 40); // 2 s
        let v = w.robot_body(i).linvel().length();
        let max = RoleParams::of(role).max_speed;
        assert!(
            (v - max).abs() < 0.1 * max,
            "{model:?} {role:?}: {v} vs {max}"
        );
        assert!(
            w.robot_body(i).translation().x > -1.0,
            "{role:?} moved forward"
        );
    }
}

#[test]
fn heavier_robots_accelerate_differently() {
    for model in RobotModel::WHEELED {
        accelerations(model);
    }
}

fn accelerations(model: RobotModel) {
    // After 0.1 s of full forward the speed is torque-limited: a = 2 (T / r) / m. The simple
    // model applies that force; the jointed one gets there through wheel motors, contact
    // friction and a chassis that pitches on its skids, and reaches 40-60% of it
    // (docs/world.md, calibration).
    let band = match model {
        RobotModel::Simple => (0.75, 1.25),
        RobotModel::Jointed => (0.3, 1.1),
        RobotModel::Legged => unreachable!("the wheeled models only"),
    };
    let mut speeds = Vec::new();
    for (i, role) in [
        (0, Role::Goalkeeper),
        (1, Role::Defender),
        (3, Role::Forward),
    ] {
        let mut w = model_world(model, no_rules());
        scene(&mut w, &[(i, -3.0, 0.0, 0.0)], (3.0, -1.5));
        let mut cmds = stop();
        cmds[i] = forward();
        run(&mut w, &cmds, 2);
        let v = w.robot_body(i).linvel().length();
        let p = RoleParams::of(role);
        let expected = (2.0 * p.max_wheel_force() / p.total_mass() * 0.1).min(p.max_speed);
        assert!(
            v > band.0 * expected && v < band.1 * expected,
            "{model:?} {role:?}: {v} vs {expected}"
        );
        speeds.push(v);
    }
    // defender (1.2 N·m on 3.3 kg) > goalkeeper (0.8 on 3.8) > forward (0.4 on 2.8) in the
    // simple model. In the jointed one the wheels' torque turns the chassis back onto its rear
    // skids too: the torque-light forward gets most of its torque's worth, the heavy goalkeeper
    // is the slowest off the mark, and the defender, with three times the forward's torque,
    // tips back far enough to lift weight off its wheels and gets less than half of its own
    // (docs/world.md, calibration)
    let share = |k: usize, role: Role| {
        let p = RoleParams::of(role);
        speeds[k] / (2.0 * p.max_wheel_force() / p.total_mass() * 0.1).min(p.max_speed)
    };
    match model {
        RobotModel::Simple => assert!(
            speeds[1] > speeds[0] && speeds[0] > speeds[2],
            "{model:?}: {speeds:?}"
        ),
        RobotModel::Jointed => assert!(
            speeds[0] < speeds[1]
                && speeds[0] < speeds[2]
                && share(2, Role::Forward) > 0.8
                && share(1, Role::Defender) < 0.5,
            "{model:?}: {speeds:?}"
        ),
        RobotModel::Legged => unreachable!("the wheeled models only"),
    }
}

#[test]
fn kick_sends_ball_at_commanded_speed_and_angle() {
    // the simple model gives the ball the commanded velocity; the jointed one's plate, driven
    // at the commanded speed, gives it 80-110% (the plate's 200 N and its contact), and its
    // wedge turns a lift command into a lower lob (docs/world.md, calibration)
    for model in RobotModel::WHEELED {
        let (speed_band, lift_tolerance) = match model {
            RobotModel::Simple => ((0.9, 1.1), 5.0),
            RobotModel::Jointed => ((0.75, 1.15), 2.0),
            RobotModel::Legged => unreachable!("the wheeled models only"),
        };
        for (speed, angle) in [(10.0f32, 0.0f32), (6.0, 10.0)] {
            let mut w = model_world(model, no_rules());
            // the ball touching the robot's front
            scene(&mut w, &[(3, 0.0, 0.0, 0.0)], (0.13, 0.0));
            let mut cmds = stop();
            cmds[3] = Command {
                kick_speed: speed,
                kick_angle: angle,
                ..Command::STOP
            };
            // the fastest launch within 0.2 s of the command
            let mut v = rapier3d::prelude::Vector::ZERO;
            let mut peak: f32 = 0.0;
            for f in 0..20 {
                run(&mut w, &cmds, 1);
                cmds[3] = Command::STOP;
                let b = w.ball_body();
                if f < 4 && b.linvel().length() > v.length() {
                    v = b.linvel();
                }
                peak = peak.max(b.translation().z - 0.05);
            }
            let want = speed * 0.75;
            let got = v.length();
            assert!(
                got > speed_band.0 * want && got < speed_band.1 * want,
                "{model:?} speed {speed}: {got} vs {want}"
            );
            let lift = v.z.atan2((v.x * v.x + v.y * v.y).sqrt()).to_degrees();
            let lift_ok = match model {
                RobotModel::Simple => (lift - angle * 5.0).abs() < lift_tolerance,
                // the wedge lifts the ball, by less than the command
                RobotModel::Jointed => lift < angle * 5.0 + lift_tolerance,
                RobotModel::Legged => unreachable!("the wheeled models only"),
            };
            assert!(lift_ok, "{model:?} angle {angle}: lift {lift}°");
            if angle > 0.0 {
                assert!(
                    lift > 5.0 && peak > 0.05,
                    "{model:?}: a lob rises ({lift}°, {peak} m)"
                );
            } else {
                assert!(
                    peak < 0.02,
                    "{model:?}: a flat kick stays on the floor ({peak} m)"
                );
            }
            assert!(v.x > 0.0, "ball goes forward");
        }
    }
}

#[test]
fn kick_has_a_cooldown() {
    for model in RobotModel::WHEELED {
        kick_cooldown(model);
    }
}

fn kick_cooldown(model: RobotModel) {
    let mut w = model_world(model, no_rules());
    scene(&mut w, &[(3, 0.0, 0.0, 0.0)], (0.13, 0.0));
    let mut cmds = stop();
    cmds[3] = Command {
        kick_speed: 10.0,
        ..Command::STOP
    };
    run(&mut w, &cmds, 2);
    assert!(w.ball_body().linvel().length() > 5.0, "{model:?}");
    run(&mut w, &stop(), 2);
    // put the ball back in front: a kick within 1 s does nothing
    let mut s = w.field_state();
    s.ball = body(0.13, 0.0, 0.05, 0.0);
    s.robots[3] = body(0.0, 0.0, 0.045, 0.0);
    w.set_field_state(&s);
    run(&mut w, &cmds, 2);
    assert!(
        w.ball_body().linvel().length() < 1.0,
        "{model:?}: no second kick in the cooldown"
    );
}

#[test]
fn jump_lifts_the_robot_and_it_lands_upright() {
    for model in RobotModel::WHEELED {
        jump(model);
    }
}

fn jump(model: RobotModel) {
    for i in [0usize, 1, 3] {
        let mut w = model_world(model, no_rules());
        scene(&mut w, &[(i, 0.0, 0.0, 0.0)], (3.0, -1.5));
        let mut cmds = stop();
        cmds[i] = Command {
            jump: 10.0,
            ..Command::STOP
        };
        let z0 = w.robot_body(i).translation().z;
        let mut peak = z0;
        for _ in 0..30 {
            w.step_frame(&cmds).expect("running");
            peak = peak.max(w.robot_body(i).translation().z);
        }
        let rise = peak - z0;
        assert!(
            rise > JUMP_STROKE * 0.8 && rise < 3.0 * JUMP_STROKE,
            "{model:?} robot {i}: rose {rise}"
        );
        let b = w.robot_body(i);
        assert!(robot::upright(b.rotation()), "robot {i} landed upright");
        assert!(
            (b.translation().z - z0).abs() < 0.01,
            "robot {i} back on the floor"
        );
    }
}

#[test]
fn random_play_keeps_robots_upright() {
    for model in RobotModel::WHEELED {
        upright_in_random_play(model);
    }
}

fn upright_in_random_play(model: RobotModel) {
    use rand::{Rng, SeedableRng};
    let mut w = model_world(model, no_rules());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut upright = 0;
    let mut total = 0;
    for _ in 0..600 {
        let cmds: [Command; N_ROBOTS] = std::array::from_fn(|_| {
            Command::from_action(rng.random_range(0..20)).expect("id < 20")
        });
        w.step_frame(&cmds).expect("running");
        for i in 0..N_ROBOTS {
            total += 1;
            if robot::upright(w.robot_body(i).rotation()) {
                upright += 1;
            }
        }
    }
    assert!(
        upright as f64 / total as f64 > 0.9,
        "{model:?}: {upright}/{total} upright"
    );
}

#[test]
fn v2_plates_rest_at_their_stops_and_a_robot_stands_still() {
    // docs/world.md, robot model: a v2 plate at rest is held at its stop (as part of the
    // chassis), standing or driving, and a robot told to stop stands still on its wheels
    let mut w = model_world(RobotModel::Jointed, no_rules());
    assert_eq!(WorldConfig::default().robot_version, RobotVersion::V2);
    line_up(&mut w);
    let at_stops = |w: &World, what: &str| {
        for i in 0..N_ROBOTS {
            let travel = w.plate_travel(i).expect("jointed");
            assert_eq!(travel, [0.0, 0.0], "{what}: robot {i}'s plates are out");
        }
    };
    run(&mut w, &[Command::STOP; N_ROBOTS], 20);
    at_stops(&w, "settled");
    let before: Vec<_> = (0..N_ROBOTS)
        .map(|i| w.robot_body(i).translation())
        .collect();
    run(&mut w, &[Command::STOP; N_ROBOTS], 20);
    at_stops(&w, "standing");
    for i in 0..N_ROBOTS {
        let b = w.robot_body(i);
        let moved = b.translation() - before[i];
        assert!(
            moved.length() < 5e-4 && b.angvel().length() < 0.05,
            "robot {i} stands still: moved {moved:?}, turning {:?}",
            b.angvel()
        );
    }
    run(&mut w, &[forward(); N_ROBOTS], 20);
    at_stops(&w, "driving");
}

#[test]
fn the_idle_v1_jump_plate_rests_on_the_floor() {
    // docs/world.md, robot model: in v1 the jump plate's return spring (400 N/m) would need
    // 12 mm of travel to hold the plate's weight and the chassis stands 8 mm above the floor,
    // so the idle plate sags onto the floor, standing or driving; the kick plate stays at its
    // stop.
    let mut cfg = WorldConfig::default();
    cfg.robot_version = RobotVersion::V1;
    cfg.rules = no_rules();
    let mut w = World::new(cfg, 42).expect("valid config");
    line_up(&mut w);
    let travel = |w: &World, what: &str| {
        for i in 0..N_ROBOTS {
            let [kick, jump] = w.plate_travel(i).expect("jointed");
            assert!(
                kick.abs() < 1e-3,
                "{what}: robot {i}'s kick plate is out {kick} m"
            );
            // the plate's underside: the chassis' underside less the plate's travel
            let chassis_bottom = w.robot_body(i).translation().z - (HALF_HEIGHT - CLEARANCE);
            let underside = chassis_bottom - jump;
            assert!(
                jump > 0.003 && underside.abs() < 1.5e-3,
                "{what}: robot {i}'s jump plate is out {jump} m, its underside at {underside} m"
            );
        }
    };
    run(&mut w, &[Command::STOP; N_ROBOTS], 20);
    travel(&w, "standing");
    run(&mut w, &[forward(); N_ROBOTS], 20);
    travel(&w, "driving");
    assert!(model_world(RobotModel::Simple, no_rules())
        .plate_travel(0)
        .is_none());
}
