//! A world's snapshot: the whole game (physics, rules, RNG) as versioned bytes with a digest,
//! and the checks a decoded snapshot passes before it is used.

use rapier3d::prelude::*;

use super::{World, WorldError};
use crate::field;

/// Snapshot header: magic and format version (2: a SHA-256 digest at the end; 3: the legged
/// model's legs).
const SNAPSHOT_MAGIC: &[u8; 8] = b"SOCCERW\0";
const SNAPSHOT_VERSION: u32 = 3;
const DIGEST_BYTES: usize = 32;

fn digest(bytes: &[u8]) -> [u8; DIGEST_BYTES] {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).into()
}

impl World {
    /// Serialises the whole game (physics, rules, RNG) to versioned bytes.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 * 1024);
        out.extend_from_slice(SNAPSHOT_MAGIC);
        out.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        // A World is plain data; serialising it cannot fail.
        if let Err(e) = bincode::serialize_into(&mut out, self) {
            unreachable!("world serialisation failed: {e}");
        }
        let d = digest(&out);
        out.extend_from_slice(&d);
        out
    }

    /// Rebuilds a game from `snapshot`'s bytes; refuses bytes that are not a world snapshot
    /// of this version, or whose state fails `validate_restored`. Rapier's own structures
    /// (islands, broad and narrow phase) cannot be checked from outside: should stepping one
    /// panic later, `step_frame` contains it and the game reports itself broken.
    pub fn restore(bytes: &[u8]) -> Result<World, WorldError> {
        if bytes.len() < 12 || &bytes[..8] != SNAPSHOT_MAGIC {
            return Err(WorldError::Snapshot("not a soccer world snapshot".into()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != SNAPSHOT_VERSION {
            return Err(WorldError::Snapshot(format!(
                "snapshot version {version}, this build reads {SNAPSHOT_VERSION}"
            )));
        }
        // a digest against torn or damaged bytes (not against forgery: the server's snapshots
        // carry a MAC for that, server::seal)
        let Some(body_len) = bytes.len().checked_sub(DIGEST_BYTES).filter(|n| *n >= 12) else {
            return Err(WorldError::Snapshot("truncated snapshot".into()));
        };
        let (body, d) = bytes.split_at(body_len);
        if digest(body) != d {
            return Err(WorldError::Snapshot(
                "the snapshot's digest does not match (torn or damaged)".into(),
            ));
        }
        let world: World = bincode::deserialize(&body[12..])
            .map_err(|e| WorldError::Snapshot(format!("corrupt snapshot: {e}")))?;
        world.cfg.validate()?;
        world.validate_restored()?;
        Ok(world)
    }

    /// Checks a decoded snapshot before use: every handle the world holds exists, the sets
    /// have the sizes this config builds, every collider's and joint's bodies exist, every
    /// number is finite and every body near the field, and the rules' clock is in range.
    fn validate_restored(&self) -> Result<(), WorldError> {
        let bad = |m: String| Err(WorldError::Snapshot(m));
        let p = &self.physics;
        let fresh = World::new(self.cfg.clone(), 0)?;
        let q = &fresh.physics;
        let sizes = [
            ("bodies", p.bodies.len(), q.bodies.len()),
            ("colliders", p.colliders.len(), q.colliders.len()),
            ("joints", p.impulse_joints.len(), q.impulse_joints.len()),
            (
                "multibody joints",
                p.multibody_joints.iter().count(),
                q.multibody_joints.iter().count(),
            ),
        ];
        for (what, got, want) in sizes {
            if got != want {
                return bad(format!("{got} {what}, this config builds {want}"));
            }
        }
        let bodies_ok = self
            .robot_bodies
            .iter()
            .chain([&self.ball_body])
            .all(|h| p.bodies.get(*h).is_some());
        let colliders_ok = self
            .robot_colliders
            .iter()
            .chain([&self.ball_collider])
            .all(|h| p.colliders.get(*h).is_some());
        let parts_ok = self.parts.len() == fresh.parts.len()
            && self.parts.iter().all(|pt| {
                pt.wheels
                    .iter()
                    .chain([&pt.kick, &pt.jump])
                    .all(|h| p.bodies.get(*h).is_some())
                    && p.colliders.get(pt.kick_collider).is_some()
                    && pt
                        .wheel_joints
                        .iter()
                        .chain([&pt.kick_joint, &pt.jump_joint])
                        .all(|j| p.impulse_joints.get(*j).is_some())
            });
        let legs_ok = self.legs.len() == fresh.legs.len()
            && self.legs.iter().all(|l| {
                l.bodies.iter().all(|h| p.bodies.get(*h).is_some())
                    && l.colliders.iter().all(|h| p.colliders.get(*h).is_some())
                    && l.joints.iter().all(|h| p.impulse_joints.get(*h).is_some())
                    && l.gait.phase.is_finite()
                    && (0.0..1.0).contains(&l.gait.phase)
                    && l.gait.kick_leg < 2
                    && l.gait
                        .targets
                        .is_none_or(|t| t.iter().all(|x| x.is_finite()))
            });
        if !bodies_ok || !colliders_ok || !parts_ok || !legs_ok {
            return bad("a robot or ball handle names no body or collider".into());
        }
        for (_, c) in p.colliders.iter() {
            if c.parent().is_some_and(|b| p.bodies.get(b).is_none()) {
                return bad("a collider's body does not exist".into());
            }
        }
        for (_, j) in p.impulse_joints.iter() {
            if p.bodies.get(j.body1()).is_none() || p.bodies.get(j.body2()).is_none() {
                return bad("a joint's body does not exist".into());
            }
        }
        let near = |v: Vector| {
            v.is_finite()
                && v.x.abs() <= field::HALF_LENGTH + 3.0
                && v.y.abs() <= field::HALF_WIDTH + 3.0
                && (-2.0..=10.0).contains(&v.z)
        };
        let bounded = |v: Vector| v.is_finite() && v.length() <= 1000.0;
        for (_, b) in p.bodies.iter() {
            let r = b.rotation();
            let rot_ok = [r.x, r.y, r.z, r.w].iter().all(|c| c.is_finite())
                && (r.length() - 1.0).abs() < 1e-3;
            if !near(b.translation()) || !rot_ok || !bounded(b.linvel()) || !bounded(b.angvel()) {
                return bad(
                    "a body's pose or velocity is not finite or lies far off the field".into(),
                );
            }
        }
        let r = &self.referee;
        if !(1..=2).contains(&r.half) || r.frame > 2 * r.half_frames + 1 {
            return bad(format!(
                "half {} at frame {}: out of range",
                r.half, r.frame
            ));
        }
        Ok(())
    }
}
