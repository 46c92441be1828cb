//! The reference team: a stronger built-in yardstick than the scripted team (docs/evaluation.md,
//! the reference team). Each robot decides from its own observation alone (the 46 values a
//! client gets), in the team's view, and plays one of the 20 discrete actions, so a client can
//! play it exactly as the server does (`clients/python/soccer_client/reference.py` is its twin;
//! both are tested on the table of cases `world/tests/world/reference_cases.json`). It has
//! no state and draws nothing: the same observation gives the same action.
//!
//! Roles: the goalkeeper stands on the line from its goal centre to the ball inside its area,
//! facing across the goal, and clears a ball that comes into its area; the robot closest to the
//! ball goes for it, approaching from behind on the line ball → aim, and kicks when lined up
//! (toward the goal, or to a visible teammate when an opponent blocks the way); the other
//! defenders stand between the ball and their goal, each on its own side, marking a visible
//! opponent there; the other forwards stand ahead of the ball, ready for a pass or a rebound.
//! Forwards keep out of their own penalty area (a fourth defender there gives a penalty kick).

use std::f64::consts::{PI, TAU};

use super::action::{Command, STOP_ACTION};
use super::field;
use super::ids::{RobotId, TeamId, ROBOTS_PER_TEAM};
use super::observation::{observe, OBS_DIM};
use super::world::World;

// The team computes in f64 from the f64 observation, so that its Python twin, whose floats are
// f64 and whose math module calls the same C library, computes the same numbers.
const HALF_LENGTH: f64 = field::HALF_LENGTH as f64;
const HALF_WIDTH: f64 = field::HALF_WIDTH as f64;
const DIAGONAL: f64 = field::DIAGONAL as f64;
const PENALTY_DEPTH: f64 = field::PENALTY_DEPTH as f64;
const PENALTY_WIDTH: f64 = field::PENALTY_WIDTH as f64;

/// `a` wrapped into (-π, π] (as `World`'s `wrap_angle`, in f64).
fn wrap_angle(a: f64) -> f64 {
    let mut a = a % TAU;
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// Indices of the observation values the team reads (the layout's names; a test checks them).
pub mod idx {
    pub const SELF_X: usize = 0;
    pub const SELF_Y: usize = 1;
    pub const COS_HEADING: usize = 2;
    pub const SIN_HEADING: usize = 3;
    pub const CLOSEST: usize = 7;
    pub const ACTIVE: usize = 9;
    pub const BALL_DISTANCE: usize = 12;
    pub const BALL_BEARING: usize = 13;
    /// First of the four teammates' (visible, distance, bearing) triples.
    pub const MATES: usize = 19;
    /// First of the five opponents' triples.
    pub const OPPS: usize = 31;
}

// discrete actions (docs/world.md, actions)
const FORWARD: u32 = 0;
const BACKWARD: u32 = 1;
const TURN_CW: u32 = 2; // (1, .5)
const TURN_CCW: u32 = 3;
const SHARP_CW: u32 = 4; // (.65, .2)
const SHARP_CCW: u32 = 5;
const SLOW_CW: u32 = 6; // (.5, .1)
const SLOW_CCW: u32 = 7;
const BACK_CCW: u32 = 8; // (-.65, -.2): backing, the rear swings ccw
const BACK_CW: u32 = 9;
const SPIN_CW: u32 = 12;
const SPIN_CCW: u32 = 13;
const KICK_FLAT: u32 = 16; // (.5, .5), kick (5, 0)
const KICK_CHIP: u32 = 17; // (.5, .5), kick (8, 8)

/// A point in the team's view.
type P = (f64, f64);

fn sub(a: P, b: P) -> P {
    (a.0 - b.0, a.1 - b.1)
}

fn norm(a: P) -> f64 {
    (a.0 * a.0 + a.1 * a.1).sqrt()
}

fn unit(a: P) -> P {
    let n = norm(a).max(1e-6);
    (a.0 / n, a.1 / n)
}

/// What one robot reads off its observation, in metres and radians (team view).
struct Seen {
    me: P,
    heading: f64,
    ball: P,
    ball_dist: f64,
    /// Bearing of the ball from the heading.
    ball_bearing: f64,
    closest: bool,
    mates: Vec<P>,
    opps: Vec<P>,
}

fn point_at(me: P, heading: f64, dist: f64, bearing: f64) -> P {
    let a = heading + bearing;
    (me.0 + dist * a.cos(), me.1 + dist * a.sin())
}

impl Seen {
    fn of(obs: &[f32]) -> Seen {
        let o = |i: usize| obs[i] as f64;
        let me = (o(idx::SELF_X) * HALF_LENGTH, o(idx::SELF_Y) * HALF_WIDTH);
        let heading = o(idx::SIN_HEADING).atan2(o(idx::COS_HEADING));
        let ball_dist = o(idx::BALL_DISTANCE) * DIAGONAL;
        let ball_bearing = o(idx::BALL_BEARING) * PI;
        let others = |first: usize, n: usize| -> Vec<P> {
            (0..n)
                .filter(|k| o(first + 3 * k) > 0.5)
                .map(|k| {
                    let d = o(first + 3 * k + 1) * DIAGONAL;
                    let b = o(first + 3 * k + 2) * PI;
                    point_at(me, heading, d, b)
                })
                .collect()
        };
        Seen {
            me,
            heading,
            ball: point_at(me, heading, ball_dist, ball_bearing),
            ball_dist,
            ball_bearing,
            closest: o(idx::CLOSEST) > 0.5,
            mates: others(idx::MATES, ROBOTS_PER_TEAM - 1),
            opps: others(idx::OPPS, ROBOTS_PER_TEAM),
        }
    }

    /// Bearing from the heading to `p`.
    fn bearing(&self, p: P) -> f64 {
        let d = sub(p, self.me);
        wrap_angle(d.1.atan2(d.0) - self.heading)
    }
}

/// The action that turns toward bearing `err` while driving forward, or that turns in place
/// when the target is far off the heading.
fn steer(err: f64) -> u32 {
    let a = err.abs();
    let ccw = err > 0.0;
    let pick = |cw: u32, ccw_a: u32| if ccw { ccw_a } else { cw };
    if a < 0.12 {
        FORWARD
    } else if a < 0.4 {
        pick(TURN_CW, TURN_CCW)
    } else if a < 0.8 {
        pick(SHARP_CW, SHARP_CCW)
    } else if a < 1.4 {
        pick(SLOW_CW, SLOW_CCW)
    } else {
        pick(SPIN_CW, SPIN_CCW)
    }
}

/// Drives to `target`; with `reverse`, backs up when the target lies behind.
fn go_to(s: &Seen, target: P, reverse: bool) -> u32 {
    let d = norm(sub(target, s.me));
    if d < 0.04 {
        return STOP_ACTION;
    }
    let err = s.bearing(target);
    if reverse && err.abs() > 2.0 && d < 1.5 {
        // the rear faces the target: back toward it
        let back = wrap_angle(err + PI);
        return if back.abs() < 0.2 {
            BACKWARD
        } else if back > 0.0 {
            BACK_CCW
        } else {
            BACK_CW
        };
    }
    steer(err)
}

/// Turns in place to `heading` (or its opposite, whichever is nearer), stopping when there.
fn face_axis(s: &Seen, heading: f64) -> u32 {
    let mut err = wrap_angle(heading - s.heading);
    if err.abs() > PI / 2.0 {
        err = wrap_angle(err + PI);
    }
    if err.abs() < 0.25 {
        STOP_ACTION
    } else if err > 0.0 {
        SPIN_CCW
    } else {
        SPIN_CW
    }
}

/// Is `p` inside the penalty area at our own goal (-x)?
fn in_own_area(p: P, margin: f64) -> bool {
    p.0 < -HALF_LENGTH + PENALTY_DEPTH + margin && p.1.abs() < PENALTY_WIDTH / 2.0 + margin
}

/// Is `p` inside the opponent's penalty area (+x), where kicking is off?
fn in_opp_area(p: P) -> bool {
    p.0 > HALF_LENGTH - PENALTY_DEPTH && p.1.abs() < PENALTY_WIDTH / 2.0
}

/// Distance from `p` to the segment a → b, and how far along it (0..1) the nearest point is.
fn off_segment(p: P, a: P, b: P) -> (f64, f64) {
    let ab = sub(b, a);
    let l2 = (ab.0 * ab.0 + ab.1 * ab.1).max(1e-9);
    let t = (((p.0 - a.0) * ab.0 + (p.1 - a.1) * ab.1) / l2).clamp(0.0, 1.0);
    let q = (a.0 + t * ab.0, a.1 + t * ab.1);
    (norm(sub(p, q)), t)
}

/// Is the way from `a` to `b` free of every visible opponent?
fn clear_path(s: &Seen, a: P, b: P, width: f64) -> bool {
    s.opps.iter().all(|&o| {
        let (d, t) = off_segment(o, a, b);
        d > width || t <= 0.0
    })
}

/// Where the robot with the ball aims: the goal, or a visible teammate ahead when an opponent
/// blocks the way to the goal. Returns the aim and whether it is a shot.
fn aim(s: &Seen) -> (P, bool) {
    let goal = (HALF_LENGTH + 0.1, (s.ball.1 * 0.25).clamp(-0.3, 0.3));
    if clear_path(s, s.ball, goal, 0.15) {
        return (goal, true);
    }
    let pass = s
        .mates
        .iter()
        .copied()
        .filter(|m| m.0 > s.ball.0 + 0.2 && norm(sub(*m, s.ball)) > 0.5)
        .filter(|m| clear_path(s, s.ball, *m, 0.15))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match pass {
        Some(m) => (m, false),
        None => (goal, true),
    }
}

/// The robot that goes for the ball: around it to the point behind it on the line ball → aim,
/// then through it, kicking when lined up.
fn attack(s: &Seen, may_kick: bool) -> u32 {
    let (target, shot) = aim(s);
    let u = unit(sub(target, s.ball));
    let rel = sub(s.me, s.ball);
    let along = rel.0 * u.0 + rel.1 * u.1; // < 0: behind the ball
    let lat = rel.0 * u.1 - rel.1 * u.0;
    let behind = along < -0.02 && lat.abs() < 0.5 * (-along) + 0.04;
    if behind {
        let heading_err = wrap_angle(u.1.atan2(u.0) - s.heading).abs();
        let to_goal = norm(sub(target, s.ball));
        let range_ok = if shot { to_goal < 3.2 } else { to_goal < 2.5 };
        if may_kick
            && s.ball_dist < 0.22
            && s.ball_bearing.abs() < 0.35
            && heading_err < 0.3
            && range_ok
            && !in_opp_area(s.me)
        {
            return KICK_FLAT;
        }
        // through the ball, toward the aim
        let through = (s.ball.0 + 0.2 * u.0, s.ball.1 + 0.2 * u.1);
        return steer(s.bearing(through));
    }
    // go round: to a point behind the ball, sidestepping it when on the wrong side
    let side = if lat >= 0.0 { 1.0 } else { -1.0 };
    let n = (u.1 * side, -u.0 * side); // perpendicular, on my side of the line
    let waypoint = if along > -0.1 && lat.abs() < 0.25 {
        (
            s.ball.0 - 0.1 * u.0 + 0.3 * n.0,
            s.ball.1 - 0.1 * u.1 + 0.3 * n.1,
        )
    } else {
        (s.ball.0 - 0.25 * u.0, s.ball.1 - 0.25 * u.1)
    };
    go_to(s, waypoint, false)
}

fn goalkeeper(s: &Seen) -> u32 {
    let goal = (-HALF_LENGTH, 0.0);
    let ball_in_area = in_own_area(s.ball, 0.0);
    if ball_in_area && s.ball.0 > s.me.0 - 0.05 && (s.closest || s.ball_dist < 0.35) {
        // clear it, from the goal side
        let u = unit(sub(s.ball, goal));
        let facing = wrap_angle(u.1.atan2(u.0) - s.heading).abs();
        if s.ball_dist < 0.22 && s.ball_bearing.abs() < 0.4 && facing < 0.9 {
            return KICK_CHIP;
        }
        return go_to(s, s.ball, true);
    }
    let u = unit(sub(s.ball, goal));
    let r = 0.35;
    let target = (
        (goal.0 + r * u.0).max(-HALF_LENGTH + 0.08),
        (goal.1 + r * u.1).clamp(-0.45, 0.45),
    );
    if norm(sub(target, s.me)) < 0.05 {
        return face_axis(s, PI / 2.0);
    }
    go_to(s, target, true)
}

fn defender(s: &Seen, slot: usize) -> u32 {
    if s.closest {
        return attack(s, true);
    }
    let goal = (-HALF_LENGTH, 0.0);
    let side = if slot == 1 { 1.0 } else { -1.0 };
    // mark the visible opponent nearest our goal on my side, if it is in our half
    let mark = s
        .opps
        .iter()
        .copied()
        .filter(|o| o.0 < 0.0 && o.1 * side > -0.3)
        .min_by(|a, b| norm(sub(*a, goal)).total_cmp(&norm(sub(*b, goal))));
    let target = match mark {
        Some(o) => {
            // between it and our goal
            let u = unit(sub(goal, o));
            (o.0 + 0.3 * u.0, o.1 + 0.3 * u.1)
        }
        None => {
            let k = 0.45;
            (
                goal.0 + k * (s.ball.0 - goal.0),
                goal.1 + k * (s.ball.1 - goal.1) + 0.35 * side,
            )
        }
    };
    let target = (
        target
            .0
            .clamp(-HALF_LENGTH + 0.5, (s.ball.0 - 0.3).max(-HALF_LENGTH + 0.5)),
        target.1.clamp(-HALF_WIDTH + 0.2, HALF_WIDTH - 0.2),
    );
    if norm(sub(target, s.me)) < 0.06 {
        return steer_stop(s);
    }
    go_to(s, target, true)
}

/// Turns to face the ball in place (stops once facing it).
fn steer_stop(s: &Seen) -> u32 {
    if s.ball_bearing.abs() < 0.3 {
        STOP_ACTION
    } else if s.ball_bearing > 0.0 {
        SPIN_CCW
    } else {
        SPIN_CW
    }
}

fn forward(s: &Seen, slot: usize) -> u32 {
    let ball_in_own_area = in_own_area(s.ball, 0.1);
    let chase = (s.closest || (slot == 4 && s.ball.0 > -0.5)) && !ball_in_own_area;
    if chase {
        return attack(s, true);
    }
    // ahead of the ball, on my side, out of our own area
    let side = if slot == 3 { 1.0 } else { -1.0 };
    let mut target = (
        (s.ball.0 + 0.8).clamp(
            -HALF_LENGTH + PENALTY_DEPTH + 0.3,
            HALF_LENGTH - PENALTY_DEPTH - 0.2,
        ),
        (0.5 * s.ball.1 + 0.7 * side).clamp(-HALF_WIDTH + 0.3, HALF_WIDTH - 0.3),
    );
    if in_own_area(target, 0.15) {
        target.0 = -HALF_LENGTH + PENALTY_DEPTH + 0.3;
    }
    if norm(sub(target, s.me)) < 0.08 {
        return steer_stop(s);
    }
    go_to(s, target, false)
}

/// The reference team's action for the robot at `slot` from its observation `obs` (length
/// `OBS_DIM`, in the team's view). A robot the rules hold stops.
pub fn reference_action(obs: &[f32], slot: usize) -> u32 {
    if obs.len() < OBS_DIM || obs[idx::ACTIVE] < 0.5 {
        return STOP_ACTION;
    }
    let s = Seen::of(obs);
    match slot {
        0 => goalkeeper(&s),
        1 | 2 => defender(&s, slot),
        _ => forward(&s, slot),
    }
}

/// The reference team's actions for `team` in `world`, slot order.
pub fn reference_actions(world: &World, team: TeamId) -> [u32; ROBOTS_PER_TEAM] {
    let mut obs = [0.0f32; OBS_DIM];
    std::array::from_fn(|slot| {
        observe(world, RobotId { team, slot }, &mut obs);
        reference_action(&obs, slot)
    })
}

/// The reference team's commands for `team` in `world`, slot order.
pub fn reference_commands(world: &World, team: TeamId) -> [Command; ROBOTS_PER_TEAM] {
    reference_actions(world, team).map(|a| Command::from_action(a).unwrap_or(Command::STOP))
}
