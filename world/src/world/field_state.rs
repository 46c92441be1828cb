//! The field's state as plain numbers (tests, mirroring, replays): each body's pose and
//! velocity, reading and setting them, and the same game seen from the other end.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::{World, WorldError};
use crate::ids::{N_ROBOTS, ROBOTS_PER_TEAM};
use crate::jointed;

/// Pose and velocity of one body, as plain numbers (tests, mirroring, replays).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyState {
    pub pos: Vector,
    /// Orientation quaternion with w ≥ 0.
    pub rot: Rotation,
    pub linvel: Vector,
    pub angvel: Vector,
}

impl BodyState {
    /// The state of `b` now, its quaternion with w ≥ 0.
    pub fn of(b: &RigidBody) -> BodyState {
        let q = *b.rotation();
        BodyState {
            pos: b.translation(),
            rot: if q.w < 0.0 { -q } else { q },
            linvel: b.linvel(),
            angvel: b.angvel(),
        }
    }

    /// The same body seen after turning the field by π about the centre spot. Exact in
    /// floating point, so mirroring twice gives back the same bits.
    pub fn mirrored(&self) -> BodyState {
        let q = self.rot;
        // (0,0,1,0) ⊗ q, then the sign that keeps w ≥ 0.
        let m = Rotation::from_xyzw(-q.y, q.x, q.w, -q.z);
        let m = if m.w < 0.0 || (m.w == 0.0 && m.z < 0.0) {
            -m
        } else {
            m
        };
        BodyState {
            pos: Vector::new(-self.pos.x, -self.pos.y, self.pos.z),
            rot: m,
            linvel: Vector::new(-self.linvel.x, -self.linvel.y, self.linvel.z),
            angvel: Vector::new(-self.angvel.x, -self.angvel.y, self.angvel.z),
        }
    }
}

/// The physical state of the field: ten robots (home first) and the ball.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldState {
    pub robots: [BodyState; N_ROBOTS],
    pub ball: BodyState,
}

impl FieldState {
    /// The field turned by π with the teams' labels swapped: what the away team sees.
    pub fn mirrored(&self) -> FieldState {
        let mut robots = self.robots;
        for (i, r) in robots.iter_mut().enumerate() {
            let j = (i + ROBOTS_PER_TEAM) % N_ROBOTS;
            *r = self.robots[j].mirrored();
        }
        FieldState {
            robots,
            ball: self.ball.mirrored(),
        }
    }
}

impl World {
    /// The pose and velocity of every body; a robot's at its reference point (a legged
    /// torso's `legged::REFERENCE_DROP` lower, where a wheeled chassis' origin would be).
    pub fn field_state(&self) -> FieldState {
        let body_state = |h: RigidBodyHandle| BodyState::of(&self.physics.bodies[h]);
        let mut robots = [body_state(self.robot_bodies[0]); N_ROBOTS];
        let drop = super::reference_drop(self.cfg.robot_model);
        for (i, r) in robots.iter_mut().enumerate() {
            *r = body_state(self.robot_bodies[i]);
            if drop != 0.0 {
                r.pos.z -= drop;
            }
        }
        FieldState {
            robots,
            ball: body_state(self.ball_body),
        }
    }

    /// Puts every body where `state` says (tests and scripted scenarios).
    /// The jointed model's parts are put at rest with their chassis.
    pub fn set_field_state(&mut self, state: &FieldState) {
        for (i, s) in state.robots.iter().enumerate() {
            self.set_robot_pose(i, Pose::from_parts(s.pos, s.rot), s.linvel, s.angvel);
        }
        let b = &mut self.physics.bodies[self.ball_body];
        let s = &state.ball;
        b.set_position(Pose::from_parts(s.pos, s.rot), true);
        b.set_linvel(s.linvel, true);
        b.set_angvel(s.angvel, true);
    }

    /// The same game with the field turned by π and the teams' labels swapped: every body
    /// (the jointed robots' parts too), the actuators, the commands in force and the rule state.
    /// The away team's view of this world is the home team's view of the mirrored one.
    pub fn mirrored(&self) -> Result<World, WorldError> {
        let mut m = World::restore(&self.snapshot())?;
        let swap = |i: usize| (i + ROBOTS_PER_TEAM) % N_ROBOTS;
        let mirror = |b: &RigidBody| BodyState::of(b).mirrored();
        let mut moves = Vec::new();
        for i in 0..N_ROBOTS {
            let j = swap(i);
            moves.push((self.robot_bodies[j], m.robot_bodies[i]));
            if let (Some(from), Some(to)) = (self.parts.get(j), m.parts.get(i)) {
                for (a, b) in [from.wheels[0], from.wheels[1], from.kick, from.jump]
                    .into_iter()
                    .zip([to.wheels[0], to.wheels[1], to.kick, to.jump])
                {
                    moves.push((a, b));
                }
            }
            if let (Some(from), Some(to)) = (self.legs.get(j), m.legs.get(i)) {
                moves.extend(from.bodies.into_iter().zip(to.bodies));
            }
        }
        moves.push((self.ball_body, m.ball_body));
        for (from, to) in moves {
            let src = &self.physics.bodies[from];
            let s = mirror(src);
            let enabled = src.is_enabled();
            let b = &mut m.physics.bodies[to];
            b.set_position(Pose::from_parts(s.pos, s.rot), true);
            b.set_linvel(s.linvel, true);
            b.set_angvel(s.angvel, true);
            b.set_enabled(enabled);
        }
        for parts in &m.parts {
            jointed::sync_proxies(&mut m.physics, parts);
        }
        for i in 0..m.legs.len() {
            m.legs[i].gait = self.legs[swap(i)].gait;
            // the joints' motors as the robot they now carry had them
            for (a, b) in self.legs[swap(i)].joints.into_iter().zip(m.legs[i].joints) {
                let motors = self.physics.impulse_joints.get(a).map(|j| j.data.motors);
                if let (Some(motors), Some(j)) =
                    (motors, m.physics.impulse_joints.get_mut(b, false))
                {
                    j.data.motors = motors;
                }
            }
        }
        m.act = std::array::from_fn(|i| self.act[swap(i)]);
        m.commands = std::array::from_fn(|i| self.commands[swap(i)]);
        m.last_touch_frame = std::array::from_fn(|i| self.last_touch_frame[swap(i)]);
        m.referee = self.referee.mirrored();
        let (p, v) = self.ball_at_frame_end;
        m.ball_at_frame_end = (Vector::new(-p.x, -p.y, p.z), Vector::new(-v.x, -v.y, v.z));
        Ok(m)
    }
}
