//! Built-in opponents: idle, random, a scripted team (the project's first yardstick) and the
//! reference team (`super::reference`, the stronger one). The scripted team plays from its own
//! mirrored view: the GK tracks the ball along its goal mouth, defenders hold their expected
//! positions between ball and goal, forwards chase the ball and kick toward the opponent goal
//! when lined up.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::action::{Command, N_ACTIONS};
use super::field::HALF_LENGTH;
use super::ids::{RobotId, TeamId, ROBOTS_PER_TEAM};
use super::observation::{closest_to_ball, expected_position, TeamView};
use super::world::{wrap_angle, World};

/// A team that needs no client.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BuiltIn {
    /// Stands still.
    Idle,
    /// A uniformly random discrete action per robot and decision.
    Random,
    /// The scripted team.
    Scripted,
    /// The reference team (`super::reference`): role-aware, from its own observation.
    Reference,
}

/// Wheel commands that drive a robot at `me` with `heading` toward `target` (team view).
fn go_to(me: (f32, f32), heading: f32, target: (f32, f32), speed: f32) -> (f32, f32) {
    let (dx, dy) = (target.0 - me.0, target.1 - me.1);
    let d = (dx * dx + dy * dy).sqrt();
    if d < 0.03 {
        return (0.0, 0.0);
    }
    let err = wrap_angle(dy.atan2(dx) - heading);
    // drive backwards when the target is behind
    let (err, dir) = if err.abs() > std::f32::consts::FRAC_PI_2 * 1.2 {
        (wrap_angle(err + std::f32::consts::PI), -1.0)
    } else {
        (err, 1.0)
    };
    let fwd = dir
        * speed
        * (1.0 - (err.abs() / std::f32::consts::FRAC_PI_2).min(1.0))
        * (d / 0.3).min(1.0);
    let turn = (1.2 * err).clamp(-1.0, 1.0);
    ((fwd - turn).clamp(-1.0, 1.0), (fwd + turn).clamp(-1.0, 1.0))
}

/// The scripted team's commands for `team` in `world`, slot order.
pub fn scripted_commands(world: &World, team: TeamId) -> [Command; ROBOTS_PER_TEAM] {
    let view = TeamView::of(world, team);
    let ball = view.point(world.ball_body().translation());
    let closest = closest_to_ball(world, team);
    std::array::from_fn(|slot| {
        let id = RobotId { team, slot };
        let body = world.robot_body(id.index());
        let me = view.point(body.translation());
        let h = view.heading(body);
        let mut cmd = Command {
            dribble: true,
            ..Command::STOP
        };
        let target = match slot {
            0 => {
                // stay on the goal mouth, following the ball's y
                (-HALF_LENGTH + 0.15, ball.1.clamp(-0.45, 0.45))
            }
            3 | 4 if slot == closest || slot == 4 => {
                // approach the ball from behind, on the line ball → goal centre
                let (gx, gy) = (HALF_LENGTH + 0.3, 0.0);
                let (dx, dy) = (gx - ball.0, gy - ball.1);
                let n = (dx * dx + dy * dy).sqrt().max(1e-6);
                let behind = (ball.0 - 0.12 * dx / n, ball.1 - 0.12 * dy / n);
                let to_ball = (ball.0 - me.0, ball.1 - me.1);
                let dist = (to_ball.0 * to_ball.0 + to_ball.1 * to_ball.1).sqrt();
                let aim = wrap_angle(dy.atan2(dx) - h).abs();
                let facing_ball = wrap_angle(to_ball.1.atan2(to_ball.0) - h).abs();
                if dist < 0.2 && aim < 0.5 && facing_ball < 0.5 {
                    cmd.kick_speed = 8.0;
                    cmd.kick_angle = 1.0;
                    ball
                } else if dist < 0.35 {
                    ball
                } else {
                    behind
                }
            }
            _ => expected_position(slot, ball, slot == closest),
        };
        let speed = if slot == 0 { 0.8 } else { 1.0 };
        let (l, r) = go_to(me, h, target, speed);
        cmd.left = l;
        cmd.right = r;
        cmd
    })
}

/// The random team's commands: a uniformly random discrete action per robot, slot order, drawn
/// from `rng` (they need no world: a client can draw them as the built-in team does).
pub fn random_commands(rng: &mut ChaCha8Rng) -> [Command; ROBOTS_PER_TEAM] {
    std::array::from_fn(|_| {
        Command::from_action(rng.random_range(0..N_ACTIONS as u32)).unwrap_or(Command::STOP)
    })
}

/// Commands of a built-in team; `rng` drives the random team.
pub fn builtin_commands(
    kind: BuiltIn,
    world: &World,
    team: TeamId,
    rng: &mut ChaCha8Rng,
) -> [Command; ROBOTS_PER_TEAM] {
    match kind {
        BuiltIn::Idle => [Command::STOP; ROBOTS_PER_TEAM],
        BuiltIn::Random => random_commands(rng),
        BuiltIn::Scripted => scripted_commands(world, team),
        BuiltIn::Reference => super::reference::reference_commands(world, team),
    }
}
