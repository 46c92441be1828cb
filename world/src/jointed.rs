//! The jointed robot model (docs/world.md, robot model): a chassis with two wheels on revolute
//! joints driven by torque-limited velocity motors (traction comes from wheel–floor friction),
//! a kick plate on a prismatic joint in front of the chassis and a jump plate on a prismatic
//! joint under it, both driven by 200 N motors over their strokes. The ball leaves a kick by
//! contact with the plate, so its speed and direction follow from where and how fast the plate
//! meets it and how the robot moves.
//!
//! Two builds (`RobotVersion`): v1 keeps every plate a body on its joint, sprung back to rest;
//! v2 (the default) holds a plate at rest against its stop as part of the chassis and hands it
//! to its joint while its motor drives it, and has heavier wheels (docs/world.md, robot model).
//!
//! The chassis body keeps the simple model's reference point (its origin is 0.045 m above the
//! floor when the robot stands on its wheels), so poses, observations and the rules read both
//! models alike.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::action::Command;
use super::config::RobotVersion;
use super::robot::{self, ActuatorState, RoleParams};

/// Collision groups: who touches whom.
pub const FLOOR: Group = Group::GROUP_1;
pub const WALLS: Group = Group::GROUP_2;
pub const CHASSIS: Group = Group::GROUP_3;
pub const BALL: Group = Group::GROUP_4;
/// Wheels and jump plates touch the floor alone.
pub const UNDERCARRIAGE: Group = Group::GROUP_5;
/// Kick plates touch the ball alone.
pub const KICKER: Group = Group::GROUP_6;

/// Gap between the chassis' underside and the floor when standing: the chassis corners act as
/// skids (frictionless) when the robot pitches.
pub const CLEARANCE: f32 = 0.008;
/// The axle's height above the chassis origin (the wheels touch the floor at rest).
pub const AXLE_Z: f32 = robot::WHEEL_RADIUS - robot::HALF_HEIGHT;
/// Kick plate: half extents (thickness, width, height); its face is flush with the chassis
/// front when retracted.
pub const KICK_PLATE_HALF: [f32; 3] = [0.01, 0.06, 0.03];
/// Height of the kick plate's centre over the chassis origin: the ball's centre at rest.
pub const KICK_PLATE_Z: f32 = 0.05 - robot::HALF_HEIGHT;
/// Jump plate: half extents; its underside is flush with the chassis' underside retracted.
pub const JUMP_PLATE_HALF: [f32; 3] = [0.05, 0.05, 0.005];
/// Gain of the wheels' velocity motors (N·m per rad/s of error, capped by the role's torque).
pub const WHEEL_GAIN: f32 = 5.0;
/// Stiffness and damping of the plates' return to rest (force-based, capped at 200 N).
pub const RETURN_STIFFNESS: f32 = 400.0;
pub const RETURN_DAMPING: f32 = 20.0;
/// v2: the return spring's rest lies this far beyond the end stop (m), so a plate at
/// rest is pressed against the stop with 400 N/m × 0.05 m = 20 N, four times its weight.
pub const RETURN_PRELOAD: f32 = 0.05;
/// v2: a plate rejoins the chassis once within this distance of its stop (m) and this slow
/// relative to it (m/s).
pub const REST_GAP: f32 = 1.0e-3;
pub const REST_SPEED: f32 = 0.05;

/// The handles of one robot's parts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Parts {
    pub wheels: [RigidBodyHandle; 2],
    pub wheel_joints: [ImpulseJointHandle; 2],
    pub kick: RigidBodyHandle,
    pub kick_collider: ColliderHandle,
    pub kick_joint: ImpulseJointHandle,
    pub jump: RigidBodyHandle,
    pub jump_joint: ImpulseJointHandle,
    /// v2: the colliders on the chassis that stand in for the kick and the jump
    /// plate (their shapes and masses at the rest poses), enabled exactly while the plate's own
    /// body is disabled; `None` for v1.
    pub proxies: Option<[ColliderHandle; 2]>,
}

/// Where each part sits in the chassis frame at rest: left wheel, right wheel, kick plate,
/// jump plate.
pub fn rest_offsets() -> [Vector; 4] {
    let chassis_bottom = -robot::HALF_HEIGHT + CLEARANCE;
    [
        Vector::new(0.0, robot::AXLE / 2.0, AXLE_Z),
        Vector::new(0.0, -robot::AXLE / 2.0, AXLE_Z),
        Vector::new(robot::HALF_SIZE - KICK_PLATE_HALF[0], 0.0, KICK_PLATE_Z),
        Vector::new(0.0, 0.0, chassis_bottom + JUMP_PLATE_HALF[2]),
    ]
}

/// v2: each wheel's mass (kg); the chassis is lighter by the difference, so the
/// robot's total stays the role's.
pub const HEAVY_WHEEL_MASS: f32 = 0.4;

/// A wheel's mass (kg).
pub fn wheel_mass(version: RobotVersion) -> f32 {
    match version {
        RobotVersion::V1 => robot::WHEEL_MASS,
        RobotVersion::V2 => HEAVY_WHEEL_MASS,
    }
}

/// The chassis collider of a jointed robot: shorter than the simple model's by the clearance,
/// and balanced so that the whole robot's centre of mass lies under the axle's midpoint.
pub fn chassis_collider(params: &RoleParams, version: RobotVersion) -> ColliderBuilder {
    let half_h = robot::HALF_HEIGHT - CLEARANCE / 2.0;
    let offsets = rest_offsets();
    // the chassis carries the role's body mass; its centre of mass is set back so the kick
    // plate in front does not tip the robot forward
    let m = params.body_mass - 2.0 * (wheel_mass(version) - robot::WHEEL_MASS);
    let com_x = -robot::SLIDER_MASS * offsets[2].x / m;
    let s = 2.0 * robot::HALF_SIZE;
    let h = 2.0 * half_h;
    let ixx = m * (s * s + h * h) / 12.0;
    let izz = m * (s * s + s * s) / 12.0;
    ColliderBuilder::cuboid(robot::HALF_SIZE, robot::HALF_SIZE, half_h)
        .translation(Vector::new(0.0, 0.0, CLEARANCE / 2.0))
        .mass_properties(MassProperties::new(
            Vector::new(com_x, 0.0, -0.025),
            m,
            Vector::new(ixx, ixx, izz),
        ))
        .friction(0.0)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .restitution(0.1)
        .collision_groups(InteractionGroups::new(
            CHASSIS,
            FLOOR | WALLS | CHASSIS | BALL,
            InteractionTestMode::And,
        ))
}

/// The kick plate's collider: touches the ball alone.
fn kick_plate_collider() -> ColliderBuilder {
    let [hx, hy, hz] = KICK_PLATE_HALF;
    ColliderBuilder::cuboid(hx, hy, hz)
        .mass(robot::SLIDER_MASS)
        .friction(0.3)
        .restitution(0.3)
        .collision_groups(InteractionGroups::new(
            KICKER,
            BALL,
            InteractionTestMode::And,
        ))
}

/// The jump plate's collider: touches the floor alone.
fn jump_plate_collider() -> ColliderBuilder {
    let [hx, hy, hz] = JUMP_PLATE_HALF;
    ColliderBuilder::cuboid(hx, hy, hz)
        .mass(robot::SLIDER_MASS)
        .friction(0.5)
        .restitution(0.0)
        .collision_groups(InteractionGroups::new(
            UNDERCARRIAGE,
            FLOOR,
            InteractionTestMode::And,
        ))
}

/// Builds the wheels, the plates and their joints on the chassis `chassis` (already in
/// `physics`, at its pose); a v2 robot's plates start at rest on the chassis.
pub fn build(physics: &mut PhysicsWorld, chassis: RigidBodyHandle, version: RobotVersion) -> Parts {
    let pose = *physics.bodies[chassis].position();
    let offsets = rest_offsets();
    let part = |physics: &mut PhysicsWorld, offset: Vector, ccd: bool| {
        physics.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(pose * Pose::from_translation(offset))
                .ccd_enabled(ccd)
                .can_sleep(false),
        )
    };
    let under = InteractionGroups::new(UNDERCARRIAGE, FLOOR, InteractionTestMode::And);
    let mut wheels = [RigidBodyHandle::invalid(); 2];
    let mut wheel_joints = [ImpulseJointHandle::invalid(); 2];
    for k in 0..2 {
        let w = part(physics, offsets[k], false);
        physics.insert_collider(
            ColliderBuilder::ball(robot::WHEEL_RADIUS)
                .mass(wheel_mass(version))
                .friction(robot::WHEEL_FRICTION)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .restitution(0.0)
                .collision_groups(under),
            Some(w),
        );
        let joint = RevoluteJointBuilder::new(Vector::Y)
            .local_anchor1(offsets[k])
            .local_anchor2(Vector::ZERO)
            .contacts_enabled(false)
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(0.0, 1.0)
            .motor_max_force(0.0);
        wheel_joints[k] = physics.insert_impulse_joint(chassis, w, joint);
        wheels[k] = w;
    }
    let kick = part(physics, offsets[2], true);
    let kick_collider = physics.insert_collider(kick_plate_collider(), Some(kick));
    let kick_joint = physics.insert_impulse_joint(
        chassis,
        kick,
        PrismaticJointBuilder::new(Vector::X)
            .local_anchor1(offsets[2])
            .local_anchor2(Vector::ZERO)
            .limits([0.0, robot::KICK_STROKE])
            .contacts_enabled(false)
            .motor_model(MotorModel::ForceBased)
            .motor_max_force(robot::SLIDER_MAX_FORCE),
    );
    let jump = part(physics, offsets[3], false);
    physics.insert_collider(jump_plate_collider(), Some(jump));
    // the plate slides down (-z); the joint's coordinate grows as it extends
    let jump_joint = physics.insert_impulse_joint(
        chassis,
        jump,
        PrismaticJointBuilder::new(-Vector::Z)
            .local_anchor1(offsets[3])
            .local_anchor2(Vector::ZERO)
            .limits([0.0, robot::JUMP_STROKE])
            .contacts_enabled(false)
            .motor_model(MotorModel::ForceBased)
            .motor_max_force(robot::SLIDER_MAX_FORCE),
    );
    let proxies = match version {
        RobotVersion::V1 => None,
        RobotVersion::V2 => Some([
            physics.insert_collider(kick_plate_collider().translation(offsets[2]), Some(chassis)),
            physics.insert_collider(
                jump_plate_collider()
                    .translation(offsets[3])
                    .friction(0.0)
                    .friction_combine_rule(CoefficientCombineRule::Min),
                Some(chassis),
            ),
        ]),
    };
    let parts = Parts {
        wheels,
        wheel_joints,
        kick,
        kick_collider,
        kick_joint,
        jump,
        jump_joint,
        proxies,
    };
    rest_on_chassis(physics, &parts);
    parts
}

/// The plates' bodies with their rest offsets and the directions they extend in, in the
/// chassis frame: kick plate, jump plate.
fn plates_of(parts: &Parts) -> [(RigidBodyHandle, Vector, Vector); 2] {
    let offsets = rest_offsets();
    [
        (parts.kick, offsets[2], Vector::X),
        (parts.jump, offsets[3], -Vector::Z),
    ]
}

/// v2: plate `k` (0 kick, 1 jump) at rest on the chassis: its body off, its proxy
/// on.
fn rest(physics: &mut PhysicsWorld, parts: &Parts, k: usize) {
    if let Some(proxies) = parts.proxies {
        physics.bodies[plates_of(parts)[k].0].set_enabled(false);
        physics.colliders[proxies[k]].set_enabled(true);
    }
}

/// v2: both plates at rest on the chassis.
fn rest_on_chassis(physics: &mut PhysicsWorld, parts: &Parts) {
    rest(physics, parts, 0);
    rest(physics, parts, 1);
}

/// v2: each proxy on exactly while its plate's body is off (after the bodies'
/// states were copied in from elsewhere, as `World::mirrored` does).
pub fn sync_proxies(physics: &mut PhysicsWorld, parts: &Parts) {
    if let Some(proxies) = parts.proxies {
        for ((body, _, _), proxy) in plates_of(parts).into_iter().zip(proxies) {
            let off = !physics.bodies[body].is_enabled();
            physics.colliders[proxy].set_enabled(off);
        }
    }
}

/// v2: plate `k` (0 kick, 1 jump) leaves the chassis as its own body at its rest
/// pose, moving with the chassis there.
fn release(physics: &mut PhysicsWorld, parts: &Parts, chassis: RigidBodyHandle, k: usize) {
    let Some(proxies) = parts.proxies else { return };
    let (body, offset, _) = plates_of(parts)[k];
    let ch = &physics.bodies[chassis];
    let pose = *ch.position() * Pose::from_translation(offset);
    let (v, w) = (ch.velocity_at_point(pose.translation), ch.angvel());
    let b = &mut physics.bodies[body];
    b.set_enabled(true);
    b.set_position(pose, true);
    b.set_linvel(v, true);
    b.set_angvel(w, true);
    physics.colliders[proxies[k]].set_enabled(false);
}

/// v2: whether plate `k`'s body is back at its stop and at rest relative to the
/// chassis.
fn at_stop(physics: &PhysicsWorld, parts: &Parts, chassis: RigidBodyHandle, k: usize) -> bool {
    let (body, offset, axis) = plates_of(parts)[k];
    let ch = &physics.bodies[chassis];
    let b = &physics.bodies[body];
    let out = (ch.position().inverse_transform_point(b.translation()) - offset).dot(axis);
    let rel = b.linvel() - ch.velocity_at_point(b.translation());
    out <= REST_GAP && rel.dot(ch.rotation() * axis).abs() <= REST_SPEED
}

/// The poses of a robot's parts at rest around a chassis at `pose` moving with (`linvel`,
/// `angvel`), wheels rolling with it: left wheel, right wheel, kick plate, jump plate.
pub fn place(
    physics: &mut PhysicsWorld,
    parts: &Parts,
    pose: Pose,
    linvel: Vector,
    angvel: Vector,
) {
    let offsets = rest_offsets();
    let bodies = [parts.wheels[0], parts.wheels[1], parts.kick, parts.jump];
    let axle = pose.rotation * Vector::Y;
    for (k, (h, offset)) in bodies.iter().zip(offsets).enumerate() {
        let r = pose.rotation * offset;
        let v = linvel + angvel.cross(r);
        let spin = if k < 2 {
            // rolling: the wheel's spin about its axle carries the contact point at rest
            let fwd = pose.rotation * Vector::X;
            axle * (v.dot(fwd) / robot::WHEEL_RADIUS)
        } else {
            Vector::ZERO
        };
        let b = &mut physics.bodies[*h];
        b.set_position(pose * Pose::from_translation(offset), true);
        b.set_linvel(v, true);
        b.set_angvel(angvel + spin, true);
        b.reset_forces(true);
        b.reset_torques(true);
    }
    // the kick plate's face back to upright
    if let Some(c) = physics.colliders.get_mut(parts.kick_collider) {
        c.set_position_wrt_parent(Pose::IDENTITY);
    }
    rest_on_chassis(physics, parts);
}

/// How far the kick and the jump plate are out from their end stops along their joints (m).
pub fn plate_travel(physics: &PhysicsWorld, parts: &Parts, chassis: RigidBodyHandle) -> [f32; 2] {
    let offsets = rest_offsets();
    let ch = physics.bodies[chassis].position();
    let out = |plate: RigidBodyHandle, offset: Vector, axis: Vector| {
        let body = &physics.bodies[plate];
        if !body.is_enabled() && parts.proxies.is_some() {
            // a v2 plate at rest rides on the chassis at its stop
            return 0.0;
        }
        (ch.inverse_transform_point(body.translation()) - offset).dot(axis)
    };
    [
        out(parts.kick, offsets[2], Vector::X),
        out(parts.jump, offsets[3], -Vector::Z),
    ]
}

/// Enables or disables every part with its chassis (the foul zone); a v2 robot's plates stay
/// at rest on the chassis, whose proxies follow it.
pub fn set_enabled(physics: &mut PhysicsWorld, parts: &Parts, enabled: bool) {
    let plates: &[RigidBodyHandle] = match parts.proxies {
        Some(_) => &[],
        None => &[parts.kick, parts.jump],
    };
    for h in parts.wheels.iter().chain(plates) {
        physics.bodies[*h].set_enabled(enabled);
    }
    rest_on_chassis(physics, parts);
}

/// Drives the motors for one physics step: wheel speeds from the command, the kick plate out
/// at the kick's speed while the kick lasts (back to rest otherwise), the jump plate down while
/// the jump pushes.
pub fn drive(
    physics: &mut PhysicsWorld,
    chassis: RigidBodyHandle,
    parts: &Parts,
    cmd: &Command,
    params: &RoleParams,
    act: &mut ActuatorState,
) {
    for (k, wheel_cmd) in [cmd.left, cmd.right].into_iter().enumerate() {
        let omega = wheel_cmd * params.max_speed / robot::WHEEL_RADIUS;
        set_motor(physics, parts.wheel_joints[k], JointAxis::AngX, |d| {
            d.set_motor_velocity(JointAxis::AngX, omega, WHEEL_GAIN)
                .set_motor_max_force(JointAxis::AngX, params.max_torque);
        });
    }
    let kicking = act.kick_extending > 0;
    // the kick plate sweeps for the ball (CCD) from its kick until its cooldown ends, long
    // after it is back at rest; between kicks it rides with the chassis
    let sweeps = act.kick_cooldown > 0;
    if physics.bodies[parts.kick].is_ccd_enabled() != sweeps {
        physics.bodies[parts.kick].enable_ccd(sweeps);
    }
    let pushes = [
        kicking.then_some(act.kick_speed),
        (act.jump_steps > 0).then_some(act.jump_speed),
    ];
    let held = parts.proxies.is_some();
    let rest_target = if held { -RETURN_PRELOAD } else { 0.0 };
    for (k, (joint, push)) in [parts.kick_joint, parts.jump_joint]
        .into_iter()
        .zip(pushes)
        .enumerate()
    {
        if held {
            let resting = !physics.bodies[plates_of(parts)[k].0].is_enabled();
            if push.is_some() && resting {
                release(physics, parts, chassis, k);
            } else if push.is_none() && resting {
                continue;
            } else if push.is_none() && at_stop(physics, parts, chassis, k) {
                rest(physics, parts, k);
                continue;
            }
        }
        drive_plate(physics, joint, push, rest_target);
    }
    // the plate's face tilts by the kick's lift while the kick lasts (a chip kicker's wedge)
    let tilt = if kicking { act.kick_lift } else { 0.0 };
    let want = Pose::from_rotation(Rotation::from_rotation_y(-tilt));
    let stale = physics
        .colliders
        .get(parts.kick_collider)
        .is_some_and(|c| c.position_wrt_parent().map(|p| p.rotation) != Some(want.rotation));
    if stale {
        if let Some(c) = physics.colliders.get_mut(parts.kick_collider) {
            c.set_position_wrt_parent(want);
        }
    }
}

/// Sets joint `joint`'s motor on `axis` by `set`, touching the joint only when that changes the
/// motor's settings: rapier rebuilds its whole joint assembly (colouring and constraint
/// builders) after any step in which a joint was borrowed mutably, and the settings stay the
/// same for a decision's ten physics steps. The world plays the same game either way
/// (`world_bench`'s digests).
fn set_motor(
    physics: &mut PhysicsWorld,
    joint: ImpulseJointHandle,
    axis: JointAxis,
    set: impl FnOnce(&mut GenericJoint),
) {
    let Some(j) = physics.impulse_joints.get(joint) else {
        return;
    };
    let mut want = j.data;
    set(&mut want);
    let i = axis as usize;
    let settings = |m: &JointMotor| JointMotor { impulse: 0.0, ..*m };
    if want.motor_axes == j.data.motor_axes
        && settings(&want.motors[i]) == settings(&j.data.motors[i])
    {
        return;
    }
    if let Some(j) = physics.impulse_joints.get_mut(joint, true) {
        j.data = want;
    }
}

/// A plate's motor for one physics step: out at `speed` (200 N at most) while it pushes, back to
/// rest by a spring-damper otherwise, whose rest is the joint coordinate `rest_target` (0 at the
/// end stop).
fn drive_plate(
    physics: &mut PhysicsWorld,
    joint: ImpulseJointHandle,
    speed: Option<f32>,
    rest_target: f32,
) {
    set_motor(physics, joint, JointAxis::LinX, |d| {
        match speed {
            Some(v) => d.set_motor(JointAxis::LinX, 0.0, v, 0.0, 1.0e4),
            None => d.set_motor(
                JointAxis::LinX,
                rest_target,
                0.0,
                RETURN_STIFFNESS,
                RETURN_DAMPING,
            ),
        };
    });
}
