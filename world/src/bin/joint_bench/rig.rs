//! The benchmark's rig: the world's static field and ten `jointed::build` robots, their
//! joints as rapier impulse joints (as the world has them) or moved into a multibody each, and
//! the motors driven for either.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use soccer_world::jointed::{RETURN_DAMPING, RETURN_STIFFNESS, WHEEL_GAIN};
use soccer_world::robot::{self, ActuatorState, RoleParams};
use soccer_world::world::TOPPLED_DAMPING;
use soccer_world::{field, jointed, Command, RobotId, RobotModel, TimingConfig, N_ROBOTS};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Joints {
    Impulse,
    Multibody,
}

impl Joints {
    pub fn name(self) -> &'static str {
        match self {
            Joints::Impulse => "impulse",
            Joints::Multibody => "multibody",
        }
    }

    pub fn from_name(s: &str) -> Option<Joints> {
        [Joints::Impulse, Joints::Multibody]
            .into_iter()
            .find(|j| j.name() == s)
    }
}

/// One robot's multibody joint handles (each is the handle of the joint's child body).
#[derive(Debug, Clone, Copy)]
pub struct MbJoints {
    pub wheels: [MultibodyJointHandle; 2],
    pub kick: MultibodyJointHandle,
    pub jump: MultibodyJointHandle,
}

/// The ten robots on the field.
pub struct Rig {
    pub joints: Joints,
    pub physics: PhysicsWorld,
    pub chassis: [RigidBodyHandle; N_ROBOTS],
    pub params: [RoleParams; N_ROBOTS],
    /// Bodies and colliders of each robot's parts; its joint handles are the impulse joints
    /// (stale for the multibody rig, whose handles are in `mb`).
    pub parts: Vec<jointed::Parts>,
    pub mb: Vec<MbJoints>,
    pub act: [ActuatorState; N_ROBOTS],
    pub spf: u32,
}

impl Rig {
    pub fn new(joints: Joints, seed: u64, mb_default_damping: bool) -> Rig {
        let timing = TimingConfig::default();
        let mut physics = PhysicsWorld::new();
        // as World::new sets them
        physics.gravity = Vector::new(0.0, 0.0, -robot::GRAVITY);
        physics.integration_parameters.dt = timing.physics_dt();
        physics.integration_parameters.num_solver_iterations = timing.solver_iterations as usize;
        field::build_static(&mut physics);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut chassis = [RigidBodyHandle::invalid(); N_ROBOTS];
        let mut parts = Vec::new();
        let mut mb = Vec::new();
        let params: [RoleParams; N_ROBOTS] =
            std::array::from_fn(|i| RoleParams::of(RobotId::from_index(i).role()));
        for i in 0..N_ROBOTS {
            // two rows of five, 1.2 m apart along x and 1.6 m across, random headings
            let x = -2.4 + 1.2 * (i % 5) as f32;
            let y = if i < 5 { -0.8 } else { 0.8 };
            let heading = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
            let body = RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(
                    Vector::new(x, y, robot::HALF_HEIGHT),
                    Rotation::from_rotation_z(heading),
                ))
                .can_sleep(false);
            let (b, _) = physics.insert(
                body,
                jointed::chassis_collider(&params[i], soccer_world::RobotVersion::V1),
            );
            chassis[i] = b;
            let p = jointed::build(&mut physics, b, soccer_world::RobotVersion::V1);
            if joints == Joints::Multibody {
                mb.push(to_multibody(&mut physics, b, &p, mb_default_damping));
            }
            parts.push(p);
        }
        Rig {
            joints,
            physics,
            chassis,
            params,
            parts,
            mb,
            act: [ActuatorState::default(); N_ROBOTS],
            spf: timing.physics_steps_per_frame,
        }
    }

    /// One 50 ms frame as `World::step_frame` plays it (every robot active, kicks allowed);
    /// `each_step` samples after every physics step.
    pub fn frame(&mut self, cmds: &[Command; N_ROBOTS], mut each_step: impl FnMut(&Rig)) {
        for i in 0..N_ROBOTS {
            let body = &self.physics.bodies[self.chassis[i]];
            robot::trigger(
                RobotModel::Jointed,
                body,
                &cmds[i],
                &mut self.act[i],
                self.spf,
                true,
            );
        }
        for _ in 0..self.spf {
            for i in 0..N_ROBOTS {
                let upright = robot::upright(self.physics.bodies[self.chassis[i]].rotation());
                let damping = if upright { 0.0 } else { TOPPLED_DAMPING };
                match self.joints {
                    Joints::Impulse => {
                        self.physics.bodies[self.chassis[i]].set_linear_damping(damping);
                        jointed::drive(
                            &mut self.physics,
                            self.chassis[i],
                            &self.parts[i],
                            &cmds[i],
                            &self.params[i],
                            &mut self.act[i],
                        );
                    }
                    Joints::Multibody => {
                        // the chassis' damping as a force on the root's linear freedoms
                        set_root_damping(
                            &mut self.physics,
                            self.mb[i].kick,
                            damping * self.params[i].body_mass,
                        );
                        drive_multibody(
                            &mut self.physics,
                            &self.parts[i],
                            &self.mb[i],
                            &cmds[i],
                            &self.params[i],
                            &self.act[i],
                        );
                    }
                }
            }
            self.physics.step();
            for a in self.act.iter_mut() {
                robot::tick(a);
            }
            each_step(self);
        }
    }

    /// `p`'s position in robot `i`'s chassis frame.
    pub fn local(&self, i: usize, p: Vector) -> Vector {
        let c = &self.physics.bodies[self.chassis[i]];
        c.rotation().inverse() * (p - c.translation())
    }

    /// How far robot `i`'s kick plate (forward) and jump plate (down) stand out of rest.
    pub fn plate_extensions(&self, i: usize) -> (f32, f32) {
        let rest = jointed::rest_offsets();
        let kick = self.local(i, self.physics.bodies[self.parts[i].kick].translation());
        let jump = self.local(i, self.physics.bodies[self.parts[i].jump].translation());
        (kick.x - rest[2].x, rest[3].z - jump.z)
    }

    /// Distance of robot `i`'s wheel centres from their anchors (joint drift), mean of both.
    pub fn wheel_drift(&self, i: usize) -> f32 {
        let rest = jointed::rest_offsets();
        (0..2)
            .map(|k| {
                let w = self.local(
                    i,
                    self.physics.bodies[self.parts[i].wheels[k]].translation(),
                );
                (w - rest[k]).length()
            })
            .sum::<f32>()
            / 2.0
    }
}

/// Moves robot `parts`' four joints from the impulse joint set into the multibody joint set,
/// their data unchanged, the chassis as the root link.
pub fn to_multibody(
    physics: &mut PhysicsWorld,
    chassis: RigidBodyHandle,
    parts: &jointed::Parts,
    keep_default_damping: bool,
) -> MbJoints {
    let mut moved = |joint: ImpulseJointHandle, child: RigidBodyHandle| {
        let data = physics
            .impulse_joints
            .remove(joint, true)
            .expect("the joint jointed::build made")
            .data;
        physics
            .multibody_joints
            .insert(chassis, child, data, true)
            .expect("a tree: each part has one parent, the chassis")
    };
    let joints = MbJoints {
        wheels: [
            moved(parts.wheel_joints[0], parts.wheels[0]),
            moved(parts.wheel_joints[1], parts.wheels[1]),
        ],
        kick: moved(parts.kick_joint, parts.kick),
        jump: moved(parts.jump_joint, parts.jump),
    };
    if !keep_default_damping {
        if let Some((mb, _)) = physics.multibody_joints.get_mut(joints.kick) {
            mb.damping_mut().fill(0.0);
        }
    }
    joints
}

/// The damping of the root's (the chassis') three linear degrees of freedom (N·s/m).
pub fn set_root_damping(physics: &mut PhysicsWorld, any_joint: MultibodyJointHandle, c: f32) {
    if let Some((mb, _)) = physics.multibody_joints.get_mut(any_joint) {
        debug_assert_eq!(mb.root().joint().ndofs(), 6, "a free root");
        let d = mb.damping_mut();
        for k in 0..3 {
            d[k] = c;
        }
    }
}

/// The joint data of a multibody joint.
pub fn mb_joint(physics: &mut PhysicsWorld, h: MultibodyJointHandle) -> Option<&mut GenericJoint> {
    let (mb, id) = physics.multibody_joints.get_mut(h)?;
    mb.link_mut(id).map(|l| &mut l.joint.data)
}

/// `jointed::drive` for the multibody rig: the same motor targets, gains and caps.
pub fn drive_multibody(
    physics: &mut PhysicsWorld,
    parts: &jointed::Parts,
    joints: &MbJoints,
    cmd: &Command,
    params: &RoleParams,
    act: &ActuatorState,
) {
    for (k, wheel_cmd) in [cmd.left, cmd.right].into_iter().enumerate() {
        if let Some(j) = mb_joint(physics, joints.wheels[k]) {
            let omega = wheel_cmd * params.max_speed / robot::WHEEL_RADIUS;
            j.set_motor_velocity(JointAxis::AngX, omega, WHEEL_GAIN)
                .set_motor_max_force(JointAxis::AngX, params.max_torque);
        }
    }
    let kicking = act.kick_extending > 0;
    let plates = [
        (joints.kick, kicking.then_some(act.kick_speed)),
        (joints.jump, (act.jump_steps > 0).then_some(act.jump_speed)),
    ];
    for (h, speed) in plates {
        if let Some(j) = mb_joint(physics, h) {
            match speed {
                Some(v) => j.set_motor(JointAxis::LinX, 0.0, v, 0.0, 1.0e4),
                None => j.set_motor(JointAxis::LinX, 0.0, 0.0, RETURN_STIFFNESS, RETURN_DAMPING),
            };
        }
    }
    if let Some(c) = physics.colliders.get_mut(parts.kick_collider) {
        let tilt = if kicking { act.kick_lift } else { 0.0 };
        let want = Pose::from_rotation(Rotation::from_rotation_y(-tilt));
        if c.position_wrt_parent().map(|p| p.rotation) != Some(want.rotation) {
            c.set_position_wrt_parent(want);
        }
    }
}
