//! Per-agent observations and the global state (docs/world.md, observations), in the view of the team that
//! observes (it attacks +x). The layout is defined once: the same writer fills values and,
//! run with a name-collecting sink, produces the documented index → meaning table.

use std::f32::consts::PI;

use rapier3d::prelude::*;
use serde::Serialize;

use super::field::{self, DIAGONAL, HALF_LENGTH, HALF_WIDTH};
use super::ids::{RobotId, TeamId, ROBOTS_PER_TEAM, SLOT_NAMES};
use super::robot::RoleParams;
use super::world::{wrap_angle, World, BALL_RADIUS};

/// Robots farther than this are invisible in a partial observation.
pub const VISIBILITY: f32 = 2.0;
/// Length of one agent's observation.
pub const OBS_DIM: usize = 46;
/// Length of the global state.
pub const STATE_DIM: usize = 76;

/// One entry of a layout: its index, name, meaning and range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldSpec {
    pub index: usize,
    pub name: String,
    pub meaning: &'static str,
    pub low: f32,
    pub high: f32,
}

/// Where a writer sends each value.
trait Sink {
    fn put(&mut self, name: &dyn Fn() -> String, meaning: &'static str, range: (f32, f32), v: f32);
}

struct Values<'a> {
    out: &'a mut [f32],
    i: usize,
}

impl Sink for Values<'_> {
    #[inline]
    fn put(&mut self, _: &dyn Fn() -> String, _: &'static str, _: (f32, f32), v: f32) {
        self.out[self.i] = v;
        self.i += 1;
    }
}

#[derive(Default)]
struct Names(Vec<FieldSpec>);

impl Sink for Names {
    fn put(&mut self, name: &dyn Fn() -> String, meaning: &'static str, r: (f32, f32), _: f32) {
        let index = self.0.len();
        self.0.push(FieldSpec {
            index,
            name: name(),
            meaning,
            low: r.0,
            high: r.1,
        });
    }
}

const UNIT: (f32, f32) = (-1.0, 1.0);
const FLAG: (f32, f32) = (0.0, 1.0);
const DIST: (f32, f32) = (0.0, 1.5);
const POS_X: (f32, f32) = (-1.2, 1.2);

/// A team's view of the field: positions turned so that the team attacks +x.
#[derive(Debug, Clone, Copy)]
pub struct TeamView {
    sign: f32,
}

impl TeamView {
    /// The view of `team` in `world` now.
    pub fn of(world: &World, team: TeamId) -> TeamView {
        TeamView {
            sign: world.referee().attack_sign(team),
        }
    }

    /// A point in the team's view.
    pub fn point(&self, v: Vector) -> (f32, f32) {
        (self.sign * v.x, self.sign * v.y)
    }

    /// A body's heading in the team's view.
    pub fn heading(&self, body: &RigidBody) -> f32 {
        let f = *body.rotation() * Vector::X;
        (self.sign * f.y).atan2(self.sign * f.x)
    }
}

/// Expected position of robot `slot` of a team given the ball, both in the team's view
/// (docs/world.md, observations). `closest` is true for the team's robot closest to the ball.
pub fn expected_position(slot: usize, ball: (f32, f32), closest: bool) -> (f32, f32) {
    let (bx, by) = ball;
    if closest {
        return ball;
    }
    match super::ids::Role::of_slot(slot) {
        super::ids::Role::Goalkeeper => {
            let goal = (-HALF_LENGTH, 0.0);
            let (dx, dy) = (bx - goal.0, by - goal.1);
            let n = (dx * dx + dy * dy).sqrt().max(1e-6);
            (goal.0 + 0.6 * dx / n, goal.1 + 0.6 * dy / n)
        }
        super::ids::Role::Defender => (0.5 * (bx - 4.125), 0.5 * by),
        super::ids::Role::Forward => (0.5 * (bx + 1.3), 0.5 * by),
    }
}

/// Slot (0..5) of `team`'s robot closest to the ball, among those on the field.
pub fn closest_to_ball(world: &World, team: TeamId) -> usize {
    let b = world.ball_body().translation();
    let mut best = (f32::INFINITY, 0);
    for slot in 0..ROBOTS_PER_TEAM {
        let id = RobotId { team, slot };
        let body = world.robot_body(id.index());
        if !body.is_enabled() {
            continue;
        }
        let p = body.translation();
        let d = (p.x - b.x).hypot(p.y - b.y);
        if d < best.0 {
            best = (d, slot);
        }
    }
    best.1
}

fn polar(from: (f32, f32), heading: f32, to: (f32, f32)) -> (f32, f32) {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let d = (dx * dx + dy * dy).sqrt();
    let bearing = if d > 1e-9 {
        wrap_angle(dy.atan2(dx) - heading)
    } else {
        0.0
    };
    (d, bearing)
}

fn write_obs<S: Sink>(s: &mut S, world: &World, id: RobotId) {
    let view = TeamView::of(world, id.team);
    let body = world.robot_body(id.index());
    let params = RoleParams::of(id.role());
    let me = view.point(body.translation());
    let h = view.heading(body);
    let v = view.point(body.linvel());
    let ball_body = world.ball_body();
    let ball = view.point(ball_body.translation());
    let ball_v = view.point(ball_body.linvel());
    let closest = closest_to_ball(world, id.team) == id.slot;

    s.put(
        &|| "self.x".into(),
        "own x / half length",
        POS_X,
        me.0 / HALF_LENGTH,
    );
    s.put(
        &|| "self.y".into(),
        "own y / half width",
        POS_X,
        me.1 / HALF_WIDTH,
    );
    s.put(
        &|| "self.cos_heading".into(),
        "cos of own heading",
        UNIT,
        h.cos(),
    );
    s.put(
        &|| "self.sin_heading".into(),
        "sin of own heading",
        UNIT,
        h.sin(),
    );
    s.put(
        &|| "self.vx".into(),
        "own x velocity / role max speed",
        UNIT,
        v.0 / params.max_speed,
    );
    s.put(
        &|| "self.vy".into(),
        "own y velocity / role max speed",
        UNIT,
        v.1 / params.max_speed,
    );
    let w = body.angvel().z / 10.0;
    s.put(&|| "self.omega".into(), "own yaw rate / 10 rad/s", UNIT, w);
    s.put(
        &|| "self.closest".into(),
        "1 if closest of its team to the ball",
        FLAG,
        flag(closest),
    );
    let poss = world.possesses(id.index());
    s.put(
        &|| "self.possession".into(),
        "1 if in possession of the ball",
        FLAG,
        flag(poss),
    );
    let active = world.referee().active(id);
    s.put(
        &|| "self.active".into(),
        "1 if the rules let it move now",
        FLAG,
        flag(active),
    );
    let target = expected_position(id.slot, ball, closest);
    let (d, b) = polar(me, h, target);
    s.put(
        &|| "target.distance".into(),
        "distance to role's expected position / diagonal",
        DIST,
        d / DIAGONAL,
    );
    s.put(
        &|| "target.bearing".into(),
        "bearing to role's expected position / pi",
        UNIT,
        b / PI,
    );
    let (d, b) = polar(me, h, ball);
    s.put(
        &|| "ball.distance".into(),
        "distance to the ball / diagonal",
        DIST,
        d / DIAGONAL,
    );
    s.put(
        &|| "ball.bearing".into(),
        "bearing to the ball / pi",
        UNIT,
        b / PI,
    );
    let bz = (ball_body.translation().z - BALL_RADIUS) / field::GOAL_HEIGHT;
    s.put(
        &|| "ball.height".into(),
        "ball height above the floor / 0.33 m",
        (0.0, 3.0),
        bz,
    );
    let goal = (HALF_LENGTH, 0.0);
    let (d, b) = polar(me, h, goal);
    s.put(
        &|| "goal.distance".into(),
        "distance to the opponent goal / diagonal",
        DIST,
        d / DIAGONAL,
    );
    s.put(
        &|| "goal.bearing".into(),
        "bearing to the opponent goal / pi",
        UNIT,
        b / PI,
    );
    let (bgd, closing) = ball_to_goal(ball, ball_v);
    s.put(
        &|| "ball_goal.distance".into(),
        "ball to opponent goal / diagonal",
        DIST,
        bgd / DIAGONAL,
    );
    s.put(
        &|| "ball_goal.closing_speed".into(),
        "ball speed toward opponent goal / 7.5 m/s",
        (-2.0, 2.0),
        closing / 7.5,
    );
    for other in 0..ROBOTS_PER_TEAM {
        if other == id.slot {
            continue;
        }
        let o = RobotId {
            team: id.team,
            slot: other,
        };
        let name = SLOT_NAMES[other];
        neighbour(s, world, &view, me, h, o, "mate", name);
    }
    for other in 0..ROBOTS_PER_TEAM {
        let o = RobotId {
            team: id.team.other(),
            slot: other,
        };
        neighbour(s, world, &view, me, h, o, "opp", SLOT_NAMES[other]);
    }
}

#[allow(clippy::too_many_arguments)]
fn neighbour<S: Sink>(
    s: &mut S,
    world: &World,
    view: &TeamView,
    me: (f32, f32),
    h: f32,
    o: RobotId,
    group: &'static str,
    name: &'static str,
) {
    let body = world.robot_body(o.index());
    let p = view.point(body.translation());
    let (d, b) = polar(me, h, p);
    let visible = body.is_enabled() && d <= VISIBILITY;
    let (d, b) = if visible {
        (d / DIAGONAL, b / PI)
    } else {
        (0.0, 0.0)
    };
    s.put(
        &|| format!("{group}.{name}.visible"),
        "1 if within 2 m",
        FLAG,
        flag(visible),
    );
    s.put(
        &|| format!("{group}.{name}.distance"),
        "distance / diagonal (0 if not visible)",
        DIST,
        d,
    );
    s.put(
        &|| format!("{group}.{name}.bearing"),
        "bearing / pi (0 if not visible)",
        UNIT,
        b,
    );
}

fn flag(b: bool) -> f32 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// Distance from the ball to the opponent goal centre and the ball's speed toward it, in a
/// team's view.
pub fn ball_to_goal(ball: (f32, f32), ball_v: (f32, f32)) -> (f32, f32) {
    let (dx, dy) = (HALF_LENGTH - ball.0, -ball.1);
    let d = (dx * dx + dy * dy).sqrt();
    let closing = if d > 1e-9 {
        (ball_v.0 * dx + ball_v.1 * dy) / d
    } else {
        0.0
    };
    (d, closing)
}

fn write_state<S: Sink>(s: &mut S, world: &World, team: TeamId) {
    let view = TeamView::of(world, team);
    for t in [team, team.other()] {
        let group = if t == team { "own" } else { "opp" };
        for slot in 0..ROBOTS_PER_TEAM {
            let body = world.robot_body(RobotId { team: t, slot }.index());
            let p = view.point(body.translation());
            let h = view.heading(body);
            let v = view.point(body.linvel());
            let n = SLOT_NAMES[slot];
            s.put(
                &|| format!("{group}.{n}.x"),
                "x / half length",
                POS_X,
                p.0 / HALF_LENGTH,
            );
            s.put(
                &|| format!("{group}.{n}.y"),
                "y / half width",
                POS_X,
                p.1 / HALF_WIDTH,
            );
            s.put(
                &|| format!("{group}.{n}.cos_heading"),
                "cos heading",
                UNIT,
                h.cos(),
            );
            s.put(
                &|| format!("{group}.{n}.sin_heading"),
                "sin heading",
                UNIT,
                h.sin(),
            );
            s.put(
                &|| format!("{group}.{n}.vx"),
                "x velocity / 3 m/s",
                UNIT,
                v.0 / 3.0,
            );
            s.put(
                &|| format!("{group}.{n}.vy"),
                "y velocity / 3 m/s",
                UNIT,
                v.1 / 3.0,
            );
            s.put(
                &|| format!("{group}.{n}.omega"),
                "yaw rate / 10 rad/s",
                UNIT,
                body.angvel().z / 10.0,
            );
        }
    }
    let b = world.ball_body();
    let p = view.point(b.translation());
    let v = view.point(b.linvel());
    s.put(
        &|| "ball.x".into(),
        "x / half length",
        POS_X,
        p.0 / HALF_LENGTH,
    );
    s.put(
        &|| "ball.y".into(),
        "y / half width",
        POS_X,
        p.1 / HALF_WIDTH,
    );
    s.put(
        &|| "ball.z".into(),
        "height / 0.5 m",
        (0.0, 2.0),
        b.translation().z / 0.5,
    );
    s.put(
        &|| "ball.vx".into(),
        "x velocity / 7.5 m/s",
        UNIT,
        v.0 / 7.5,
    );
    s.put(
        &|| "ball.vy".into(),
        "y velocity / 7.5 m/s",
        UNIT,
        v.1 / 7.5,
    );
    s.put(
        &|| "ball.vz".into(),
        "z velocity / 7.5 m/s",
        UNIT,
        b.linvel().z / 7.5,
    );
}

/// Writes robot `id`'s observation into `out` (length `OBS_DIM`).
pub fn observe(world: &World, id: RobotId, out: &mut [f32]) {
    let mut s = Values { out, i: 0 };
    write_obs(&mut s, world, id);
    debug_assert_eq!(s.i, OBS_DIM);
}

/// Writes `team`'s global state into `out` (length `STATE_DIM`).
pub fn global_state(world: &World, team: TeamId, out: &mut [f32]) {
    let mut s = Values { out, i: 0 };
    write_state(&mut s, world, team);
    debug_assert_eq!(s.i, STATE_DIM);
}

/// The observation layout, index by index.
pub fn observation_layout() -> Vec<FieldSpec> {
    let world = layout_world();
    let mut s = Names::default();
    write_obs(
        &mut s,
        &world,
        RobotId {
            team: TeamId::Home,
            slot: 0,
        },
    );
    s.0
}

/// The global state layout, index by index.
pub fn state_layout() -> Vec<FieldSpec> {
    let world = layout_world();
    let mut s = Names::default();
    write_state(&mut s, &world, TeamId::Home);
    s.0
}

fn layout_world() -> World {
    // Building a default world cannot fail: its config is the validated default.
    match World::new(Default::default(), 0) {
        Ok(w) => w,
        Err(e) => unreachable!("default world: {e}"),
    }
}

/// The layout tables as Markdown (docs/observation_layout.md is this text).
pub fn layout_markdown() -> String {
    let mut md = String::from(
        "# Observation and state layout\n\nGenerated from `world/src/observation.rs` \
         (`cargo run -p soccer-world --bin layout_doc`). Every value is in the view of the team \
         that observes: it attacks +x. Bearings are relative to the robot's heading.\n\n",
    );
    for (title, layout) in [
        ("Per-agent observation", observation_layout()),
        ("Global state", state_layout()),
    ] {
        md.push_str(&format!(
            "## {title} ({} values)\n\n| index | name | meaning | range |\n|---|---|---|---|\n",
            layout.len()
        ));
        for f in layout {
            md.push_str(&format!(
                "| {} | `{}` | {} | {}..{} |\n",
                f.index, f.name, f.meaning, f.low, f.high
            ));
        }
        md.push('\n');
    }
    md
}

/// The robot's bearing error to the ball and its approach speed, in the team's view
/// (reward terms).
pub fn ball_bearing_and_approach(world: &World, id: RobotId) -> (f32, f32) {
    let view = TeamView::of(world, id.team);
    let body = world.robot_body(id.index());
    let me = view.point(body.translation());
    let h = view.heading(body);
    let ball = view.point(world.ball_body().translation());
    let (d, b) = polar(me, h, ball);
    let v = view.point(body.linvel());
    let approach = if d > 1e-9 {
        (v.0 * (ball.0 - me.0) + v.1 * (ball.1 - me.1)) / d
    } else {
        0.0
    };
    (b.abs(), approach)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_declared_lengths() {
        assert_eq!(observation_layout().len(), OBS_DIM);
        assert_eq!(state_layout().len(), STATE_DIM);
        let names: std::collections::HashSet<_> =
            observation_layout().into_iter().map(|f| f.name).collect();
        assert_eq!(names.len(), OBS_DIM, "names are unique");
    }

    #[test]
    fn expected_positions_follow_design() {
        assert_eq!(
            expected_position(1, (1.0, 0.4), false),
            (0.5 * (1.0 - 4.125), 0.2)
        );
        assert_eq!(expected_position(3, (1.0, 0.4), false), (0.5 * 2.3, 0.2));
        assert_eq!(expected_position(3, (1.0, 0.4), true), (1.0, 0.4));
        let gk = expected_position(0, (-HALF_LENGTH + 1.0, 0.0), false);
        assert!((gk.0 - (-HALF_LENGTH + 0.6)).abs() < 1e-6 && gk.1.abs() < 1e-6);
    }
}
