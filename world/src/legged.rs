//! The legged robot model (`robot_model = "legged"`, docs/world.md, legged robots): a
//! quadruped of nine rapier bodies — a box torso and four legs, each a thigh on a motorised hip
//! (pitch) joint and a shank on a motorised knee (pitch) joint ending in a ball-shaped foot with
//! friction. Every joint is a revolute impulse joint whose motor is a torque-limited position
//! servo (a spring-damper towards its target, capped by the role's hip or knee torque).
//!
//! A gait layer turns the world's commands into joint targets every physics step, so every
//! player of the wheeled world (the 20 discrete actions, the raw command, the scripted team)
//! plays this one unchanged: a trot (diagonal legs in phase) whose stride on each side follows
//! that side's wheel speed (`left`, `right`: forward and turn, like skid steering), foot
//! targets turned into joint angles by two-link inverse kinematics; a kick swings the front leg
//! on the ball's side forward through the ball (the ball leaves by contact); a jump extends all
//! four legs at full torque. Low-level commands (one normalised target a joint) bypass the gait.
//!
//! The torso's origin is its hips' plane. `REFERENCE_DROP` below it is the robot's reference
//! point, which stands 0.045 m above the floor like the wheeled chassis' origin: field states,
//! placements and the rules read all models alike.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::action::Command;
use super::ids::Role;
use super::jointed::{BALL, FLOOR, KICKER, UNDERCARRIAGE};
use super::robot::{self, ActuatorState};

/// Height of the torso's origin (the hips' plane) over the floor when standing (m).
pub const STAND_Z: f32 = robot::LEGGED_STAND_Z;
/// The torso origin's height over the robot's reference point: a standing robot's reference
/// point is at `robot::HALF_HEIGHT` like the wheeled chassis' origin.
pub const REFERENCE_DROP: f32 = STAND_Z - robot::HALF_HEIGHT;
/// Torso half height (m): its underside is 0.05 m over the floor standing, the ball's centre.
pub const TORSO_HALF_HEIGHT: f32 = 0.025;
/// Radius of a foot (m).
pub const FOOT_RADIUS: f32 = 0.015;
/// Radius of a thigh's capsule (m).
pub const THIGH_RADIUS: f32 = 0.012;
/// Masses of a thigh and of a shank with its foot (kg).
pub const THIGH_MASS: f32 = 0.12;
pub const SHANK_MASS: f32 = 0.08;
/// Each leg part's moment of inertia about every axis through its centre of mass (kg·m²): the
/// servo's rotor reflected through its gearbox (a joint's "armature"), ~10× the bare part's, which
/// also lets the two-iteration solver hold the servos stiff (docs/world.md, legged robots).
pub const LEG_INERTIA: f32 = 3.0e-4;
/// Foot friction (rubber; combined with the floor's by the larger).
pub const FOOT_FRICTION: f32 = 1.2;
/// Joint servo gains of a forward: stiffness (N·m/rad) and damping (N·m·s/rad), capped by the
/// role's torque; a heavier role's servos are stiffer in proportion to its torso's mass, so
/// every role sags alike under its weight (`LegParams::servo`).
pub const SERVO_STIFFNESS: f32 = 30.0;
pub const SERVO_DAMPING: f32 = 0.6;
/// The forward's torso mass, the gains' reference (kg).
const SERVO_REFERENCE_MASS: f32 = 1.0;
/// Levelling: each foot's target moves down by this much (m) per unit of the torso's tilt
/// towards its corner (the world's up seen in the torso frame), so the low side pushes up.
pub const LEVELLING: f32 = 0.15;
/// The gait (docs/world.md, legged robots): each foot is on the floor for this fraction of a
/// cycle, the legs a quarter cycle apart (a walking trot: diagonal legs half a cycle apart, three feet down most of the time).
/// The order is the lateral sequence of a walk: rear left, front left, rear right, front right.
pub const DUTY: f32 = 0.75;
pub const PHASE_OFFSETS: [f32; N_LEGS] = [0.25, 0.75, 0.0, 0.5];
/// How much more of the stride a side's turn part asks for than its forward part: each side's
/// stride is `forward ± TURN_GAIN · turn` of the role's largest, where forward and turn are the
/// half sum and half difference of the command's `left` and `right`.
pub const TURN_GAIN: f32 = 3.0;
/// The yaw rate a whole turn part asks for (rad/s), and how much stride difference a rad/s of
/// yaw-rate error adds (the gait holds its heading: a walk's own yaw moments do not steer it).
pub const TURN_RATE: f32 = 2.0;
pub const YAW_GAIN: f32 = 0.5;
/// Foot lift in a swing (m).
pub const SWING_LIFT: f32 = 0.025;
/// A kick: the whole leg swing lasts this long (s); the first `KICK_WINDUP` of it draws the
/// foot back, the rest strikes forward through the ball's height.
pub const KICK_S: f32 = robot::LEGGED_KICK_S;
pub const KICK_WINDUP: f32 = 0.35;
/// How far forward of its hip the striking foot aims (m) and at what height over the floor
/// (the ball's centre).
pub const KICK_REACH: f32 = 0.1;
pub const KICK_HEIGHT: f32 = 0.05;
/// A jump: all legs extend to this fraction of their length at full torque for
/// `robot::JUMP_PUSH_S`.
pub const JUMP_EXTEND: f32 = 0.97;
/// Joint ranges (rad): hips swing ±1.6, knees bend one way (0 straight .. -2.6).
pub const HIP_RANGE: [f32; 2] = [-1.6, 1.6];
pub const KNEE_RANGE: [f32; 2] = [-2.6, 0.0];
/// A foot this close to the floor (m) counts as on it (the contact's allowed penetration and
/// the servos' give are a few millimetres).
pub const FOOT_CONTACT_GAP: f32 = 0.004;
/// Joints a robot: hip and knee of each leg.
pub const N_JOINTS: usize = 8;
/// Legs in order: front left, front right, rear left, rear right.
pub const N_LEGS: usize = 4;

/// The body figures of one role (docs/world.md, legged robots).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegParams {
    /// Torso half length and half width (m).
    pub half_length: f32,
    pub half_width: f32,
    pub torso_mass: f32,
    /// Thigh and shank lengths (hip to knee, knee to foot centre; m).
    pub thigh: f32,
    pub shank: f32,
    /// Trot frequency (Hz) and the largest stride a side (m): top speed 2 · stride · frequency.
    pub gait_hz: f32,
    pub stride: f32,
    /// Torque limits of the hip and knee servos (N·m).
    pub hip_torque: f32,
    pub knee_torque: f32,
}

impl LegParams {
    /// The role table of docs/world.md (legged robots): the goalkeeper heavier and wider, the
    /// forwards lighter, longer-legged and faster.
    pub fn of(role: Role) -> LegParams {
        match role {
            Role::Goalkeeper => LegParams {
                half_length: 0.085,
                half_width: 0.065,
                torso_mass: 1.4,
                thigh: 0.06,
                shank: 0.06,
                gait_hz: 2.5,
                stride: 0.05,
                hip_torque: 3.0,
                knee_torque: 3.0,
            },
            Role::Defender => LegParams {
                half_length: 0.085,
                half_width: 0.06,
                torso_mass: 1.2,
                thigh: 0.06,
                shank: 0.06,
                gait_hz: 2.75,
                stride: 0.055,
                hip_torque: 2.5,
                knee_torque: 2.5,
            },
            Role::Forward => LegParams {
                half_length: 0.08,
                half_width: 0.05,
                torso_mass: 1.0,
                thigh: 0.06,
                shank: 0.06,
                gait_hz: 3.0,
                stride: 0.063,
                hip_torque: 2.0,
                knee_torque: 2.0,
            },
        }
    }

    /// Top walking speed the gait asks for (m/s): a stride in each foot's stance.
    pub fn top_speed(&self) -> f32 {
        self.stride * self.gait_hz / DUTY
    }

    /// The servos' stiffness and damping.
    pub fn servo(&self) -> (f32, f32) {
        let k = self.torso_mass / SERVO_REFERENCE_MASS;
        (SERVO_STIFFNESS * k, SERVO_DAMPING * k)
    }

    /// The whole robot's mass (kg).
    pub fn total_mass(&self) -> f32 {
        self.torso_mass + N_LEGS as f32 * (THIGH_MASS + SHANK_MASS)
    }

    /// Where leg `k`'s hip sits in the torso frame.
    pub fn hip(&self, k: usize) -> Vector {
        let x = if k < 2 { 1.0 } else { -1.0 } * (self.half_length - 0.02);
        let y = if k.is_multiple_of(2) { 1.0 } else { -1.0 } * self.half_width;
        Vector::new(x, y, 0.0)
    }

    /// Foot height under the hip when standing (m, negative).
    pub fn stand_depth(&self) -> f32 {
        -(STAND_Z - FOOT_RADIUS)
    }
}

/// Gait state of one robot (plain data, part of a snapshot).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Gait {
    /// Trot phase in [0, 1).
    pub phase: f32,
    /// The leg of the kick in progress (0 front left, 1 front right).
    pub kick_leg: u8,
    /// Low-level joint targets (normalised, -1..1 over each joint's range) in force, if any:
    /// they replace the gait while set.
    pub targets: Option<[f32; N_JOINTS]>,
}

/// The handles of one legged robot's parts and its gait.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Legs {
    /// Thigh and shank of each leg: [thigh FL, shank FL, thigh FR, shank FR, ...].
    pub bodies: [RigidBodyHandle; N_JOINTS],
    /// Hip and knee of each leg, in the bodies' order.
    pub joints: [ImpulseJointHandle; N_JOINTS],
    /// Thigh capsule and foot ball of each leg, in the bodies' order.
    pub colliders: [ColliderHandle; N_JOINTS],
    pub gait: Gait,
}

/// The torso's collider: a box carrying the torso's mass.
pub fn torso_collider(p: &LegParams) -> ColliderBuilder {
    ColliderBuilder::cuboid(p.half_length, p.half_width, TORSO_HALF_HEIGHT)
        .mass(p.torso_mass)
        .friction(0.3)
        .restitution(0.1)
        .collision_groups(InteractionGroups::new(
            super::jointed::CHASSIS,
            FLOOR | super::jointed::WALLS | super::jointed::CHASSIS | BALL,
            InteractionTestMode::And,
        ))
}

/// Angles (hip, knee) that put a foot at (`x` forward, `z` up) of its hip, by two-link inverse
/// kinematics with the knee bent backwards-down (knee angle ≤ 0); a target out of reach is
/// pulled in along its direction.
pub fn ik(p: &LegParams, x: f32, z: f32) -> (f32, f32) {
    let (l1, l2) = (p.thigh, p.shank);
    let d = (x * x + z * z).sqrt();
    let dmin = (l1 - l2).abs() + 0.01;
    let dmax = (l1 + l2) * 0.999;
    let d = d.clamp(dmin, dmax);
    let c2 = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    // a rotation θ about +y carries the foot (0, 0, -l) to (-l sin θ, 0, -l cos θ)
    let q2 = -c2.acos();
    let alpha = (-x).atan2(-z);
    let q1 = alpha - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
    (q1, q2)
}

/// The foot's position under its hip for joint angles (hip, knee): the forward kinematics `ik`
/// inverts.
pub fn fk(p: &LegParams, q1: f32, q2: f32) -> (f32, f32) {
    let x = -(p.thigh * q1.sin() + p.shank * (q1 + q2).sin());
    let z = -(p.thigh * q1.cos() + p.shank * (q1 + q2).cos());
    (x, z)
}

/// The standing pose's joint angles.
pub fn stand_angles(p: &LegParams) -> (f32, f32) {
    ik(p, 0.0, p.stand_depth())
}

/// The poses of a leg's thigh and shank for joint angles (q1, q2) on a torso at `torso`.
fn leg_poses(p: &LegParams, torso: &Pose, k: usize, q1: f32, q2: f32) -> [Pose; 2] {
    let thigh = *torso * Pose::from_parts(p.hip(k), Rotation::from_rotation_y(q1));
    let shank = thigh
        * Pose::from_parts(
            Vector::new(0.0, 0.0, -p.thigh),
            Rotation::from_rotation_y(q2),
        );
    [thigh, shank]
}

/// Builds the legs and their joints on the torso `torso` (already in `physics`, at its pose),
/// in the standing pose.
pub fn build(physics: &mut PhysicsWorld, torso: RigidBodyHandle, role: Role) -> Legs {
    let p = LegParams::of(role);
    let pose = *physics.bodies[torso].position();
    let (q1, q2) = stand_angles(&p);
    let mut bodies = [RigidBodyHandle::invalid(); N_JOINTS];
    let mut joints = [ImpulseJointHandle::invalid(); N_JOINTS];
    let mut colliders = [ColliderHandle::invalid(); N_JOINTS];
    for k in 0..N_LEGS {
        let [thigh_pose, shank_pose] = leg_poses(&p, &pose, k, q1, q2);
        let thigh = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(thigh_pose)
                .can_sleep(false),
        );
        // a thigh touches the ball alone
        colliders[2 * k] = physics.insert_collider(
            ColliderBuilder::capsule_z(p.thigh / 2.0, THIGH_RADIUS)
                .translation(Vector::new(0.0, 0.0, -p.thigh / 2.0))
                .mass_properties(MassProperties::new(
                    Vector::ZERO,
                    THIGH_MASS,
                    Vector::splat(LEG_INERTIA),
                ))
                .friction(0.3)
                .restitution(0.2)
                .collision_groups(InteractionGroups::new(
                    KICKER,
                    BALL,
                    InteractionTestMode::And,
                )),
            Some(thigh),
        );
        let shank = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(shank_pose)
                .can_sleep(false),
        );
        // a foot touches the floor and the ball; the shank's mass spread from knee to foot
        let l = p.shank;
        colliders[2 * k + 1] = physics.insert_collider(
            ColliderBuilder::ball(FOOT_RADIUS)
                .translation(Vector::new(0.0, 0.0, -l))
                // (centre of mass relative to the collider, which sits at the foot)
                .mass_properties(MassProperties::new(
                    Vector::new(0.0, 0.0, l / 2.0),
                    SHANK_MASS,
                    Vector::splat(LEG_INERTIA),
                ))
                .friction(FOOT_FRICTION)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .restitution(0.0)
                .collision_groups(InteractionGroups::new(
                    UNDERCARRIAGE | KICKER,
                    FLOOR | BALL,
                    InteractionTestMode::And,
                )),
            Some(shank),
        );
        let (stiffness, damping) = p.servo();
        let servo = |axis_anchor1: Vector, target: f32, torque: f32| {
            RevoluteJointBuilder::new(Vector::Y)
                .local_anchor1(axis_anchor1)
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false)
                .motor_model(MotorModel::ForceBased)
                .motor_position(target, stiffness, damping)
                .motor_max_force(torque)
        };
        joints[2 * k] =
            physics.insert_impulse_joint(torso, thigh, servo(p.hip(k), q1, p.hip_torque));
        joints[2 * k + 1] = physics.insert_impulse_joint(
            thigh,
            shank,
            servo(Vector::new(0.0, 0.0, -p.thigh), q2, p.knee_torque),
        );
        bodies[2 * k] = thigh;
        bodies[2 * k + 1] = shank;
    }
    Legs {
        bodies,
        joints,
        colliders,
        gait: Gait::default(),
    }
}

/// Puts the legs in the standing pose around a torso at `pose` moving with (`linvel`,
/// `angvel`), and resets the gait.
pub fn place(
    physics: &mut PhysicsWorld,
    legs: &mut Legs,
    role: Role,
    pose: Pose,
    linvel: Vector,
    angvel: Vector,
) {
    let p = LegParams::of(role);
    let (q1, q2) = stand_angles(&p);
    for k in 0..N_LEGS {
        let poses = leg_poses(&p, &pose, k, q1, q2);
        for (j, leg_pose) in poses.into_iter().enumerate() {
            let b = &mut physics.bodies[legs.bodies[2 * k + j]];
            let r = leg_pose.translation - pose.translation;
            b.set_position(leg_pose, true);
            b.set_linvel(linvel + angvel.cross(r), true);
            b.set_angvel(angvel, true);
            b.reset_forces(true);
            b.reset_torques(true);
        }
    }
    legs.gait = Gait {
        targets: legs.gait.targets,
        ..Gait::default()
    };
}

/// Enables or disables every leg with its torso (the foul zone).
pub fn set_enabled(physics: &mut PhysicsWorld, legs: &Legs, enabled: bool) {
    for h in legs.bodies {
        physics.bodies[h].set_enabled(enabled);
    }
}

/// Is the torso standing on its legs (upright, not in the air)?
pub use robot::legged_grounded as grounded;

/// Joint `j`'s range (hip or knee).
pub fn joint_range(j: usize) -> [f32; 2] {
    if j.is_multiple_of(2) {
        HIP_RANGE
    } else {
        KNEE_RANGE
    }
}

/// A normalised target (-1..1 over the joint's range) as an angle.
pub fn denormalise(j: usize, t: f32) -> f32 {
    let [lo, hi] = joint_range(j);
    lo + (t.clamp(-1.0, 1.0) + 1.0) * 0.5 * (hi - lo)
}

/// An angle as a normalised target (-1..1 over the joint's range).
pub fn normalise(j: usize, q: f32) -> f32 {
    let [lo, hi] = joint_range(j);
    2.0 * (q - lo) / (hi - lo) - 1.0
}

/// The body joint `j` turns against: the torso for a hip, the thigh for a knee.
fn parent_of(torso: RigidBodyHandle, legs: &Legs, j: usize) -> RigidBodyHandle {
    if j.is_multiple_of(2) {
        torso
    } else {
        legs.bodies[j - 1]
    }
}

/// The joints' angles now (rad): hip and knee of each leg.
pub fn joint_angles(
    physics: &PhysicsWorld,
    torso: RigidBodyHandle,
    legs: &Legs,
) -> [f32; N_JOINTS] {
    std::array::from_fn(|j| {
        let parent = parent_of(torso, legs, j);
        let (r1, r2) = (
            physics.bodies[parent].rotation(),
            physics.bodies[legs.bodies[j]].rotation(),
        );
        let rel = r1.inverse() * *r2;
        // the rotation about the hip's / knee's axis (+y)
        2.0 * rel.y.atan2(rel.w)
    })
    .map(robot::wrap_angle)
}

/// The joints' angular velocities (rad/s) about their axes.
pub fn joint_speeds(
    physics: &PhysicsWorld,
    torso: RigidBodyHandle,
    legs: &Legs,
) -> [f32; N_JOINTS] {
    std::array::from_fn(|j| {
        let parent = parent_of(torso, legs, j);
        let (a, b) = (&physics.bodies[parent], &physics.bodies[legs.bodies[j]]);
        let axis = *a.rotation() * Vector::Y;
        (b.angvel() - a.angvel()).dot(axis)
    })
}

/// Which feet touch the floor (within `FOOT_CONTACT_GAP` of it).
pub fn foot_contacts(physics: &PhysicsWorld, legs: &Legs) -> [bool; N_LEGS] {
    std::array::from_fn(|k| {
        let foot = &physics.colliders[legs.colliders[2 * k + 1]];
        foot.position().translation.z < FOOT_RADIUS + FOOT_CONTACT_GAP
    })
}

/// The gait's joint targets and torque limits for one physics step: hip and knee of each leg.
fn gait_targets(
    p: &LegParams,
    (up, yaw_rate): (Vector, f32),
    gait: &mut Gait,
    cmd: &Command,
    act: &ActuatorState,
    dt: f32,
    kick_steps: u32,
) -> ([f32; N_JOINTS], [f32; N_JOINTS]) {
    let mut q = [0.0; N_JOINTS];
    let mut torque = [0.0; N_JOINTS];
    for k in 0..N_LEGS {
        torque[2 * k] = p.hip_torque;
        torque[2 * k + 1] = p.knee_torque;
    }
    if let Some(t) = gait.targets {
        for (j, (qj, tj)) in q.iter_mut().zip(t).enumerate() {
            *qj = denormalise(j, tj);
        }
        return (q, torque);
    }
    let depth = p.stand_depth();
    if act.jump_steps > 0 {
        // every leg straight down at full length, harder the higher the jump
        let reach = JUMP_EXTEND * (p.thigh + p.shank);
        let z = depth + (reach + depth) * (act.jump_speed / robot::JUMP_PLATE_SPEED);
        let (q1, q2) = ik(p, 0.0, z);
        for k in 0..N_LEGS {
            q[2 * k] = q1;
            q[2 * k + 1] = q2;
        }
        return (q, torque);
    }
    // forward and turn parts of the wheel speeds; the turn part amplified (a stride's sideways
    // slip turns a quadruped far less than a wheel pair's difference turns a wheeled robot)
    let (fwd, turn) = ((cmd.left + cmd.right) / 2.0, (cmd.left - cmd.right) / 2.0);
    // and held to the yaw rate the turn part asks for (clockwise for left > right)
    let steer = TURN_GAIN * turn + YAW_GAIN * (-turn * TURN_RATE - yaw_rate);
    let l = (fwd + steer).clamp(-1.0, 1.0);
    let r = (fwd - steer).clamp(-1.0, 1.0);
    let moving = l.abs().max(r.abs()) > 0.01;
    if moving {
        gait.phase = (gait.phase + dt * p.gait_hz).fract();
    }
    let kicking = act.kick_extending > 0;
    for k in 0..N_LEGS {
        let (x, z) = if kicking && k == gait.kick_leg as usize {
            // the kick: draw back, then strike forward through the ball's height
            let done = 1.0 - act.kick_extending as f32 / kick_steps.max(1) as f32;
            if done < KICK_WINDUP {
                (-0.03, depth + 0.01)
            } else {
                (KICK_REACH, KICK_HEIGHT - STAND_Z)
            }
        } else if kicking {
            (0.0, depth)
        } else {
            let side = if k % 2 == 0 { l } else { r };
            let stride = side * p.stride;
            // diagonal pairs: front left with rear right, front right with rear left
            let phi = (gait.phase + PHASE_OFFSETS[k]).fract();
            if !moving {
                (0.0, depth)
            } else if phi < DUTY {
                // stance: the foot sweeps back under the hip
                (stride * (0.5 - phi / DUTY), depth)
            } else {
                let u = (phi - DUTY) / (1.0 - DUTY);
                let x = -0.5 * stride * (std::f32::consts::PI * u).cos();
                (x, depth + SWING_LIFT * (std::f32::consts::PI * u).sin())
            }
        };
        let hip = p.hip(k);
        let level = LEVELLING * (up.x * hip.x.signum() + up.y * hip.y.signum());
        let (q1, q2) = ik(p, x, z + level);
        q[2 * k] = q1;
        q[2 * k + 1] = q2;
    }
    if kicking {
        // the striking leg's servo works harder the faster the kick (its full torque at 10)
        let boost = (act.kick_speed / (10.0 * robot::KICK_SPEED_PER_UNIT)).clamp(0.3, 1.0);
        let k = gait.kick_leg as usize;
        torque[2 * k] *= 0.5 + 0.5 * boost;
        torque[2 * k + 1] *= 0.5 + 0.5 * boost;
    }
    (q, torque)
}

/// Physics steps a kick's leg swing lasts.
pub fn kick_steps(dt: f32) -> u32 {
    ((KICK_S / dt).round() as u32).max(1)
}

/// A kick starting: it swings the front leg on the ball's side (`ball`, the ball's position).
pub fn start_kick(physics: &PhysicsWorld, torso: RigidBodyHandle, legs: &mut Legs, ball: Vector) {
    let local = physics.bodies[torso]
        .position()
        .inverse_transform_point(ball);
    legs.gait.kick_leg = if local.y >= 0.0 { 0 } else { 1 };
}

/// Drives the joints for one physics step from the command (through the gait) or from the
/// low-level targets in force.
pub fn drive(
    physics: &mut PhysicsWorld,
    torso: RigidBodyHandle,
    legs: &mut Legs,
    role: Role,
    cmd: &Command,
    act: &ActuatorState,
    dt: f32,
) {
    let p = LegParams::of(role);
    let kick_steps = kick_steps(dt);
    let body = &physics.bodies[torso];
    let up = body.rotation().inverse() * Vector::Z;
    let yaw_rate = body.angvel().z;
    let sense = (up, yaw_rate);
    let (q, torque) = gait_targets(&p, sense, &mut legs.gait, cmd, act, dt, kick_steps);
    let (stiffness, damping) = p.servo();
    for j in 0..N_JOINTS {
        if let Some(joint) = physics.impulse_joints.get_mut(legs.joints[j], true) {
            joint
                .data
                .set_motor_position(JointAxis::AngX, q[j], stiffness, damping)
                .set_motor_max_force(JointAxis::AngX, torque[j]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ik_inverts_fk_within_reach() {
        let p = LegParams::of(Role::Forward);
        for (x, z) in [(0.0, -0.06), (0.04, -0.07), (-0.05, -0.05), (0.08, -0.03)] {
            let (q1, q2) = ik(&p, x, z);
            let (fx, fz) = fk(&p, q1, q2);
            assert!(
                (fx - x).abs() < 1e-4 && (fz - z).abs() < 1e-4,
                "{x},{z}: {fx},{fz}"
            );
            assert!(q2 <= 0.0);
        }
    }

    #[test]
    fn normalised_targets_span_the_joint_ranges() {
        for j in 0..N_JOINTS {
            let [lo, hi] = joint_range(j);
            assert_eq!(denormalise(j, -1.0), lo);
            assert_eq!(denormalise(j, 1.0), hi);
            assert!((normalise(j, denormalise(j, 0.3)) - 0.3).abs() < 1e-5);
            assert_eq!(denormalise(j, 7.0), hi, "clamped");
        }
    }
}
