//! Helpers: worlds with chosen rules, bodies placed by hand.

use rapier3d::prelude::{Rotation, Vector};
use soccer_world::*;

/// Every rule off: pure physics.
pub fn no_rules() -> RuleSwitches {
    RuleSwitches::none()
}

pub fn world_with(rules: RuleSwitches) -> World {
    let mut cfg = WorldConfig::default();
    cfg.rules = rules;
    World::new(cfg, 42).expect("valid config")
}

/// A world of the given robot model.
pub fn model_world(model: RobotModel, rules: RuleSwitches) -> World {
    let mut cfg = WorldConfig::default();
    cfg.robot_model = model;
    cfg.rules = rules;
    World::new(cfg, 42).expect("valid config")
}

pub fn body(x: f32, y: f32, z: f32, heading: f32) -> BodyState {
    BodyState {
        pos: Vector::new(x, y, z),
        rot: Rotation::from_rotation_z(heading),
        linvel: Vector::ZERO,
        angvel: Vector::ZERO,
    }
}

/// Robot `i` at (x, y, heading), everyone else parked in a row far from it inside the field,
/// the ball at `ball`.
pub fn scene(world: &mut World, placed: &[(usize, f32, f32, f32)], ball: (f32, f32)) {
    let mut s = world.field_state();
    for i in 0..N_ROBOTS {
        // parked along the side walls, out of the way
        let x = -3.4 + 0.75 * (i % 5) as f32 + if i >= 5 { 0.3 } else { 0.0 };
        let y = if i < 5 { 2.05 } else { -2.05 };
        s.robots[i] = body(x, y, 0.045, 0.0);
    }
    for &(i, x, y, h) in placed {
        s.robots[i] = body(x, y, 0.045, h);
    }
    s.ball = body(ball.0, ball.1, 0.05, 0.0);
    world.set_field_state(&s);
}

pub fn stop() -> [Command; N_ROBOTS] {
    [Command::STOP; N_ROBOTS]
}

/// Every robot standing in a row across the home half, 0.45 m apart, facing +x.
pub fn line_up(world: &mut World) {
    let mut s = world.field_state();
    for i in 0..N_ROBOTS {
        s.robots[i] = body(-3.0, i as f32 * 0.45 - 2.0, 0.045, 0.0);
    }
    world.set_field_state(&s);
}

pub fn run(world: &mut World, cmds: &[Command; N_ROBOTS], frames: u32) -> Vec<Call> {
    (0..frames)
        .map(|_| world.step_frame(cmds).expect("game running"))
        .collect()
}
