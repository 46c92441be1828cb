//! The robot model: role parameters (docs/world.md, field and robots) and the actuators — two torque-limited wheel
//! feet, a front kick slider and a bottom jump slider — applied to one rigid chassis.
//!
//! This module holds the simple model (`robot_model = "simple"`): the wheels are traction forces
//! at their contact points, each capped by the role's wheel torque over the wheel radius and by
//! wheel-floor friction; the kick slider is a stroke- and force-limited impulse on the ball when
//! it lies in the slider's reach; the jump slider pushes the chassis with a bounded force over
//! its stroke. The jointed model (the default) is `jointed.rs`; both share the role table, the
//! actuators' state and their triggers.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::action::Command;
use super::config::RobotModel;
use super::ids::Role;

/// Chassis half extents (0.15 m square, 0.09 m high).
pub const HALF_SIZE: f32 = 0.075;
pub const HALF_HEIGHT: f32 = 0.045;
/// Wheel radius and axle length.
pub const WHEEL_RADIUS: f32 = 0.04;
pub const AXLE: f32 = 0.14;
pub const WHEEL_MASS: f32 = 0.15;
pub const WHEEL_FRICTION: f32 = 3.0;
/// Slider strokes, force cap and mass.
pub const KICK_STROKE: f32 = 0.15;
pub const JUMP_STROKE: f32 = 0.07;
pub const SLIDER_MAX_FORCE: f32 = 200.0;
pub const SLIDER_MASS: f32 = 0.5;
/// Top speed of the jump plate's motor at jump = 10 (m/s, downward).
pub const JUMP_PLATE_SPEED: f32 = 1.2;
/// How long a jump plate pushes before it retracts (s).
pub const JUMP_PUSH_S: f32 = 0.1;
/// Kick and jump cooldown: 20 frames.
pub const COOLDOWN_FRAMES: u32 = 20;
/// Ball speed per kick-speed unit and lift per kick-angle unit (AIWC 3D).
pub const KICK_SPEED_PER_UNIT: f32 = 0.75;
pub const KICK_DEG_PER_UNIT: f32 = 5.0;
/// Time the kick slider takes to extend fully.
pub const KICK_EXTEND_S: f32 = 0.03;
/// Dribble damping of the ball's velocity relative to the robot, per physics step.
pub const DRIBBLE_DAMPING: f32 = 0.2;
/// Gravity.
pub const GRAVITY: f32 = 9.81;

/// Body figures of one role.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoleParams {
    pub body_mass: f32,
    pub max_speed: f32,
    pub max_torque: f32,
}

impl RoleParams {
    /// The role table of docs/world.md (field and robots).
    pub fn of(role: Role) -> RoleParams {
        match role {
            Role::Goalkeeper => RoleParams {
                body_mass: 2.5,
                max_speed: 1.8,
                max_torque: 0.8,
            },
            Role::Defender => RoleParams {
                body_mass: 2.0,
                max_speed: 2.1,
                max_torque: 1.2,
            },
            Role::Forward => RoleParams {
                body_mass: 1.5,
                max_speed: 2.55,
                max_torque: 0.4,
            },
        }
    }

    /// Chassis + two wheels + two sliders.
    pub fn total_mass(&self) -> f32 {
        self.body_mass + 2.0 * WHEEL_MASS + 2.0 * SLIDER_MASS
    }

    /// Largest traction force of one wheel: torque over radius, at most wheel-floor friction.
    pub fn max_wheel_force(&self) -> f32 {
        let torque_force = self.max_torque / WHEEL_RADIUS;
        let friction_force = WHEEL_FRICTION * self.total_mass() * GRAVITY / 2.0;
        torque_force.min(friction_force)
    }
}

/// Actuator state of one robot (plain data, part of a snapshot).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ActuatorState {
    /// Physics steps until the kick may fire again.
    pub kick_cooldown: u32,
    /// Physics steps left in the kick's extension; 0 when retracted.
    pub kick_extending: u32,
    /// Ball speed and lift (rad) of the kick in progress.
    pub kick_speed: f32,
    pub kick_lift: f32,
    /// Has the kick in progress already struck the ball?
    pub kick_hit: bool,
    /// Physics steps until the jump may fire again.
    pub jump_cooldown: u32,
    /// Height the jump slider still has to push the chassis; 0 when not pushing.
    pub jump_push_left: f32,
    /// Chassis z when the push started.
    pub jump_start_z: f32,
    /// Jointed model: physics steps the jump plate still pushes, and its motor's speed.
    #[serde(default)]
    pub jump_steps: u32,
    #[serde(default)]
    pub jump_speed: f32,
}

/// Low centre of mass: the wheels, sliders and battery sit at the bottom of the chassis.
pub fn mass_properties(params: &RoleParams) -> MassProperties {
    let m = params.total_mass();
    let s = 2.0 * HALF_SIZE;
    let h = 2.0 * HALF_HEIGHT;
    let ixx = m * (s * s + h * h) / 12.0;
    let izz = m * (s * s + s * s) / 12.0;
    MassProperties::new(Vector::new(0.0, 0.0, -0.025), m, Vector::new(ixx, ixx, izz))
}

/// Is the chassis upright (within ~25°)?
pub fn upright(rot: &Rotation) -> bool {
    (*rot * Vector::Z).z > 0.9
}

/// Heading (yaw) of a chassis.
pub fn heading(rot: &Rotation) -> f32 {
    let f = *rot * Vector::X;
    f.y.atan2(f.x)
}

/// A legged torso's standing height over the floor, m (docs/world.md, legged robots).
pub const LEGGED_STAND_Z: f32 = 0.075;

/// The kicking leg's swing, s (docs/world.md, legged robots).
pub const LEGGED_KICK_S: f32 = 0.16;

/// Is a legged torso standing on its legs (upright, not in the air)?
pub fn legged_grounded(torso: &RigidBody) -> bool {
    upright(torso.rotation()) && torso.translation().z < LEGGED_STAND_Z + 0.02
}

/// `a` wrapped into (-π, π].
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let mut a = a % TAU;
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// Does the chassis rest on its wheels (upright and at floor height)?
pub fn grounded(body: &RigidBody) -> bool {
    upright(body.rotation()) && body.translation().z < HALF_HEIGHT + 0.01
}

/// Applies wheel traction and the jump push for one physics step; returns nothing, the
/// forces are stored on the body (reset every step).
pub fn apply_drive(
    body: &mut RigidBody,
    cmd: &Command,
    params: &RoleParams,
    act: &mut ActuatorState,
    dt: f32,
) {
    body.reset_forces(false);
    body.reset_torques(false);
    let on_ground = grounded(body);
    body.set_linear_damping(if upright(body.rotation()) { 0.0 } else { 3.0 });
    if on_ground {
        let rot = *body.rotation();
        let fwd = rot * Vector::X;
        let left = rot * Vector::Y;
        let com = body.center_of_mass();
        let linvel = body.linvel();
        let angvel = body.angvel();
        let half_m = params.total_mass() / 2.0;
        let f_max = params.max_wheel_force();
        // Lateral grip is bounded by friction of both wheels together.
        let lat_max = WHEEL_FRICTION * half_m * GRAVITY;
        for (side, wheel_cmd) in [(1.0f32, cmd.left), (-1.0f32, cmd.right)] {
            let contact = body.translation() + left * (side * AXLE / 2.0) - Vector::Z * HALF_HEIGHT;
            let r = contact - com;
            let v_pt = linvel + angvel.cross(r);
            let target = wheel_cmd * params.max_speed;
            // Velocity control of the wheel: reach the target within ~50 ms, torque-limited.
            let drive = (half_m * (target - v_pt.dot(fwd)) / 0.05).clamp(-f_max, f_max);
            let slip = v_pt.dot(left);
            let lateral = (-half_m * slip / (4.0 * dt)).clamp(-lat_max, lat_max);
            body.add_force_at_point(fwd * drive + left * lateral, contact, true);
        }
    }
    // Jump slider: push with twice the robot's weight (capped at the slider's 200 N) until the
    // stroke is used, then let the chassis fly. A stiff position motor at 200 N throws robots
    // half a metre and topples them (docs/world.md, robot model).
    if act.jump_push_left > 0.0 {
        let risen = body.translation().z - act.jump_start_z;
        if risen >= act.jump_push_left || !upright(body.rotation()) {
            act.jump_push_left = 0.0;
        } else {
            let f = (2.0 * params.total_mass() * GRAVITY).min(SLIDER_MAX_FORCE);
            body.add_force(Vector::Z * f, true);
        }
    }
}

/// Starts the actuators a command asks for, if their cooldowns allow. `kick_allowed` is false
/// inside the opponent's penalty area.
pub fn trigger(
    model: RobotModel,
    body: &RigidBody,
    cmd: &Command,
    act: &mut ActuatorState,
    steps_per_frame: u32,
    kick_allowed: bool,
) {
    let cooldown = COOLDOWN_FRAMES * steps_per_frame;
    if cmd.kick_speed > 0.0 && act.kick_cooldown == 0 && kick_allowed {
        let dt = super::config::TimingConfig::FRAME_S / steps_per_frame as f32;
        let speed = cmd.kick_speed * KICK_SPEED_PER_UNIT;
        let extend_s = match model {
            RobotModel::Simple => KICK_EXTEND_S,
            // the plate is driven out until it has had time to cover its stroke at the kick's
            // speed (plus its acceleration at 200 N), then returns
            RobotModel::Jointed => (KICK_STROKE / speed.max(0.5) + 0.02).min(0.3),
            // the kicking leg's swing (super::legged)
            RobotModel::Legged => LEGGED_KICK_S,
        };
        act.kick_extending = ((extend_s / dt).round() as u32).max(1);
        act.kick_speed = cmd.kick_speed * KICK_SPEED_PER_UNIT;
        act.kick_lift = (cmd.kick_angle * KICK_DEG_PER_UNIT).to_radians();
        act.kick_hit = false;
        act.kick_cooldown = cooldown;
    }
    let on_ground = match model {
        RobotModel::Legged => legged_grounded(body),
        _ => grounded(body),
    };
    if cmd.jump > 0.0 && act.jump_cooldown == 0 && on_ground {
        match model {
            RobotModel::Simple => {
                act.jump_push_left = JUMP_STROKE * cmd.jump / 10.0;
                act.jump_start_z = body.translation().z;
            }
            RobotModel::Jointed | RobotModel::Legged => {
                let dt = super::config::TimingConfig::FRAME_S / steps_per_frame as f32;
                act.jump_steps = ((JUMP_PUSH_S / dt).round() as u32).max(1);
                act.jump_speed = JUMP_PLATE_SPEED * cmd.jump / 10.0;
            }
        }
        act.jump_cooldown = cooldown;
    }
}

/// Where the kick slider's plate reaches this step (metres in front of the chassis face).
pub fn kick_reach(act: &ActuatorState, steps_to_extend: u32) -> f32 {
    if act.kick_extending == 0 {
        return 0.0;
    }
    let done = steps_to_extend.saturating_sub(act.kick_extending) + 1;
    KICK_STROKE * done as f32 / steps_to_extend as f32
}

/// If the ball lies in front of the chassis within the plate's reach, the velocity the kick
/// gives it, limited by what 200 N can impart over the extension.
pub fn kick_ball(
    body: &RigidBody,
    ball_pos: Vector,
    ball_vel: Vector,
    reach: f32,
    act: &ActuatorState,
    ball_radius: f32,
    ball_mass: f32,
) -> Option<Vector> {
    let rot = *body.rotation();
    let local = rot.inverse() * (ball_pos - body.translation());
    let in_front = local.x > HALF_SIZE - 0.01 && local.x < HALF_SIZE + reach + ball_radius;
    let in_width = local.y.abs() < HALF_SIZE + ball_radius * 0.5;
    let in_height = local.z < HALF_HEIGHT + ball_radius && local.z > -HALF_HEIGHT - ball_radius;
    if !(in_front && in_width && in_height) {
        return None;
    }
    let fwd = rot * Vector::X;
    let flat = Vector::new(fwd.x, fwd.y, 0.0).normalize_or_zero();
    let robot_v = body.linvel();
    let target = Vector::new(robot_v.x, robot_v.y, 0.0)
        + flat * (act.kick_speed * act.kick_lift.cos())
        + Vector::Z * (act.kick_speed * act.kick_lift.sin());
    let max_impulse = SLIDER_MAX_FORCE * KICK_EXTEND_S;
    let dv = target - ball_vel;
    let needed = dv.length() * ball_mass;
    Some(if needed > max_impulse {
        ball_vel + dv * (max_impulse / needed)
    } else {
        target
    })
}

/// Counts cooldowns and the kick's extension down by one physics step.
pub fn tick(act: &mut ActuatorState) {
    act.kick_cooldown = act.kick_cooldown.saturating_sub(1);
    act.jump_cooldown = act.jump_cooldown.saturating_sub(1);
    act.kick_extending = act.kick_extending.saturating_sub(1);
    act.jump_steps = act.jump_steps.saturating_sub(1);
}
