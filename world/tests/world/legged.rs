//! The legged model (docs/world.md, legged robots): it stands, walks, turns, kicks by contact and
//! jumps on its gait; its games are deterministic and its snapshots continue bit for bit with
//! the joints; a fallen quadruped is treated as a toppled wheeled robot. (Determinism over
//! every model, the mirror, the fall rule and the scenario tests run it too: they iterate
//! `RobotModel::ALL`.)

use rand::{Rng, SeedableRng};
use soccer_world::legged::{LegParams, N_JOINTS, STAND_Z};
use soccer_world::*;

use crate::support::*;

fn legged(rules: RuleSwitches) -> World {
    model_world(RobotModel::Legged, rules)
}

fn run(w: &mut World, cmds: &[Command; N_ROBOTS], frames: u32) {
    for _ in 0..frames {
        w.step_frame(cmds).expect("running");
    }
}

/// Every body's bits (torsos and ball) and every joint's angle and speed bits.
fn bits(w: &World) -> Vec<u32> {
    let s = w.field_state();
    let mut out = Vec::new();
    for b in s.robots.iter().chain(std::iter::once(&s.ball)) {
        for v in [b.pos, b.linvel, b.angvel] {
            out.extend([v.x, v.y, v.z].map(f32::to_bits));
        }
        out.extend([b.rot.x, b.rot.y, b.rot.z, b.rot.w].map(f32::to_bits));
    }
    for i in 0..N_ROBOTS {
        let (q, dq, feet) = w.joint_state(i).expect("a legged world");
        out.extend(q.map(f32::to_bits));
        out.extend(dq.map(f32::to_bits));
        out.extend(feet.map(u32::from));
    }
    out
}

fn random_cmds(rng: &mut rand_chacha::ChaCha8Rng) -> [Command; N_ROBOTS] {
    std::array::from_fn(|_| {
        let mut c = Command::from_action(rng.random_range(0..20)).expect("id < 20");
        if rng.random_bool(0.05) {
            c.jump = 10.0;
        }
        c
    })
}

fn cmd(a: u32) -> [Command; N_ROBOTS] {
    [Command::from_action(a).expect("an action"); N_ROBOTS]
}

#[test]
fn quadrupeds_stand_on_their_legs() {
    let mut w = legged(no_rules());
    run(&mut w, &stop(), 40);
    for i in 0..N_ROBOTS {
        let b = w.robot_body(i);
        assert!(robot::upright(b.rotation()), "robot {i} stands");
        let z = b.translation().z;
        assert!((z - STAND_Z).abs() < 0.012, "robot {i}'s torso at {z}");
        let (_, _, feet) = w.joint_state(i).expect("legs");
        // four feet are one more than a stance needs: one may carry next to nothing
        let down = feet.iter().filter(|f| **f).count();
        assert!(down >= 3, "robot {i}: feet down {feet:?}");
        // the field state reads the reference point, as for the wheeled models
        let s = w.field_state();
        assert!((s.robots[i].pos.z - robot::HALF_HEIGHT).abs() < 0.012);
    }
    assert_eq!(w.joint_state(0).expect("legs").0.len(), N_JOINTS);
}

#[test]
fn the_gait_walks_forward_and_turns_in_place() {
    let mut w = legged(no_rules());
    line_up(&mut w);
    run(&mut w, &stop(), 10);
    let before = w.field_state();
    run(&mut w, &cmd(0), 80);
    let after = w.field_state();
    for i in 0..N_ROBOTS {
        let p = LegParams::of(RobotId::from_index(i).role());
        let dx = after.robots[i].pos.x - before.robots[i].pos.x;
        assert!(
            dx > 0.2 * p.top_speed() * 4.0,
            "robot {i} walked {dx} m in 4 s (top speed {})",
            p.top_speed()
        );
        assert!(robot::upright(w.robot_body(i).rotation()), "robot {i}");
    }
    // spin in place (action 12: left forward, right back) turns clockwise
    let mut w = legged(no_rules());
    line_up(&mut w);
    run(&mut w, &stop(), 10);
    let h0: Vec<f32> = (0..N_ROBOTS)
        .map(|i| robot::heading(w.robot_body(i).rotation()))
        .collect();
    run(&mut w, &cmd(12), 20);
    for (i, h) in h0.iter().enumerate() {
        let turned = world::wrap_angle(robot::heading(w.robot_body(i).rotation()) - h);
        assert!(turned < -0.1, "robot {i} turned {turned} rad in 1 s");
    }
}

#[test]
fn a_kick_is_a_leg_swing_that_meets_the_ball() {
    let mut w = legged(no_rules());
    // F1 facing +x, the ball just in front of its left front foot
    let p = LegParams::of(Role::Forward);
    let reach = p.half_length + 0.06;
    scene(&mut w, &[(3, 0.0, 0.0, 0.0)], (reach, p.half_width));
    run(&mut w, &stop(), 10);
    let mut cmds = stop();
    cmds[3] = Command {
        kick_speed: 10.0,
        ..Command::STOP
    };
    w.step_frame(&cmds).expect("running");
    run(&mut w, &stop(), 9);
    let ball = w.ball_body();
    assert!(
        ball.linvel().x > 0.3,
        "the ball leaves forward: {:?}",
        ball.linvel()
    );
    assert!(w.last_touch_frame(3).is_some(), "the kicker touched it");
}

#[test]
fn a_jump_lifts_the_torso() {
    let mut w = legged(no_rules());
    line_up(&mut w);
    run(&mut w, &stop(), 20);
    let mut jump = stop();
    for c in jump.iter_mut() {
        c.jump = 10.0;
    }
    let mut top = [0.0f32; N_ROBOTS];
    w.step_frame(&jump).expect("running");
    for _ in 0..10 {
        w.step_frame(&stop()).expect("running");
        for (i, t) in top.iter_mut().enumerate() {
            *t = t.max(w.robot_body(i).translation().z);
        }
    }
    for (i, t) in top.iter().enumerate() {
        assert!(*t > STAND_Z + 0.02, "robot {i} rose to {t}");
    }
}

#[test]
fn legged_games_are_deterministic_and_snapshots_carry_the_joints() {
    let mut a = World::new(
        WorldConfig {
            robot_model: RobotModel::Legged,
            ..WorldConfig::default()
        },
        9,
    )
    .expect("valid");
    let mut b = World::new(a.config().clone(), 9).expect("valid");
    let mut ra = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut rb = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..150 {
        a.step_frame(&random_cmds(&mut ra)).expect("running");
        b.step_frame(&random_cmds(&mut rb)).expect("running");
    }
    assert_eq!(bits(&a), bits(&b), "same seed, same commands");
    // a snapshot mid-game continues bit for bit, joints, gait and kicks included
    let mut c = World::restore(&a.snapshot()).expect("restores");
    assert_eq!(bits(&a), bits(&c));
    let mut rc = ra.clone();
    for _ in 0..150 {
        a.step_frame(&random_cmds(&mut ra)).expect("running");
        c.step_frame(&random_cmds(&mut rc)).expect("running");
    }
    assert_eq!(bits(&a), bits(&c), "restored game continues alike");
    // and the seed matters
    let mut d = World::new(a.config().clone(), 10).expect("valid");
    let mut rd = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..300 {
        d.step_frame(&random_cmds(&mut rd)).expect("running");
    }
    assert_ne!(bits(&a), bits(&d));
}
