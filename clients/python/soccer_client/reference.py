"""The reference team in Python: the twin of the server's built-in reference team
(world/src/reference.rs, docs/evaluation.md), action for action.

    python -m soccer_client.opponent --kind reference --server ADDR --match ID --team away --token T

Each robot decides from its own observation alone and plays one of the 20 discrete actions.
The arithmetic is the Rust team's, in the same order, in f64 (Rust converts each f32
observation value to f64 and computes in f64; its trigonometry and this module's `math` call
the same C library), so the same observation gives the same action: a table of cases from the
Rust team (world/tests/world/reference_cases.json) checks it, and a test plays a match where
this team and the server's built-in one drive the same seat, frame for frame.
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple

if TYPE_CHECKING:
    from soccer_client.v1 import soccer_pb2 as pb


def _f32(x: float) -> float:
    """`x` rounded to the nearest f32, as f64 (the Rust team's field constants are f32)."""
    return struct.unpack("f", struct.pack("f", x))[0]


HALF_LENGTH = _f32(7.8) / 2.0
HALF_WIDTH = _f32(4.65) / 2.0
DIAGONAL = _f32(9.080886)
PENALTY_DEPTH = _f32(0.9)
PENALTY_WIDTH = _f32(1.8)
PI = math.pi
TAU = 2.0 * math.pi

# observation indices (the names are checked against the server's layout)
SELF_X, SELF_Y, COS_HEADING, SIN_HEADING, CLOSEST, ACTIVE = 0, 1, 2, 3, 7, 9
BALL_DISTANCE, BALL_BEARING, MATES, OPPS = 12, 13, 19, 31
OBS_DIM = 46
ROBOTS_PER_TEAM = 5
NAMES = {
    SELF_X: "self.x",
    SELF_Y: "self.y",
    COS_HEADING: "self.cos_heading",
    SIN_HEADING: "self.sin_heading",
    CLOSEST: "self.closest",
    ACTIVE: "self.active",
    BALL_DISTANCE: "ball.distance",
    BALL_BEARING: "ball.bearing",
    MATES: "mate.D1.visible",
    OPPS: "opp.GK.visible",
}

FORWARD, BACKWARD = 0, 1
TURN_CW, TURN_CCW = 2, 3
SHARP_CW, SHARP_CCW = 4, 5
SLOW_CW, SLOW_CCW = 6, 7
BACK_CCW, BACK_CW = 8, 9
SPIN_CW, SPIN_CCW = 12, 13
KICK_FLAT, KICK_CHIP = 16, 17
STOP = 19

P = Tuple[float, float]


def wrap_angle(a: float) -> float:
    a = math.fmod(a, TAU)
    if a > PI:
        a -= TAU
    elif a <= -PI:
        a += TAU
    return a


def _clamp(x: float, lo: float, hi: float) -> float:
    # Rust's f64::clamp
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def _sub(a: P, b: P) -> P:
    return (a[0] - b[0], a[1] - b[1])


def _norm(a: P) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1])


def _unit(a: P) -> P:
    n = max(_norm(a), 1e-6)
    return (a[0] / n, a[1] / n)


def _point_at(me: P, heading: float, dist: float, bearing: float) -> P:
    a = heading + bearing
    return (me[0] + dist * math.cos(a), me[1] + dist * math.sin(a))


class _Seen:
    def __init__(self, o: Sequence[float]):
        self.me = (o[SELF_X] * HALF_LENGTH, o[SELF_Y] * HALF_WIDTH)
        self.heading = math.atan2(o[SIN_HEADING], o[COS_HEADING])
        self.ball_dist = o[BALL_DISTANCE] * DIAGONAL
        self.ball_bearing = o[BALL_BEARING] * PI

        def others(first: int, n: int) -> List[P]:
            return [
                _point_at(self.me, self.heading, o[first + 3 * k + 1] * DIAGONAL, o[first + 3 * k + 2] * PI)
                for k in range(n)
                if o[first + 3 * k] > 0.5
            ]

        self.ball = _point_at(self.me, self.heading, self.ball_dist, self.ball_bearing)
        self.closest = o[CLOSEST] > 0.5
        self.mates = others(MATES, ROBOTS_PER_TEAM - 1)
        self.opps = others(OPPS, ROBOTS_PER_TEAM)

    def bearing(self, p: P) -> float:
        d = _sub(p, self.me)
        return wrap_angle(math.atan2(d[1], d[0]) - self.heading)


def _steer(err: float) -> int:
    a = abs(err)
    ccw = err > 0.0

    def pick(cw: int, ccw_a: int) -> int:
        return ccw_a if ccw else cw

    if a < 0.12:
        return FORWARD
    if a < 0.4:
        return pick(TURN_CW, TURN_CCW)
    if a < 0.8:
        return pick(SHARP_CW, SHARP_CCW)
    if a < 1.4:
        return pick(SLOW_CW, SLOW_CCW)
    return pick(SPIN_CW, SPIN_CCW)


def _go_to(s: _Seen, target: P, reverse: bool) -> int:
    d = _norm(_sub(target, s.me))
    if d < 0.04:
        return STOP
    err = s.bearing(target)
    if reverse and abs(err) > 2.0 and d < 1.5:
        back = wrap_angle(err + PI)
        if abs(back) < 0.2:
            return BACKWARD
        return BACK_CCW if back > 0.0 else BACK_CW
    return _steer(err)


def _face_axis(s: _Seen, heading: float) -> int:
    err = wrap_angle(heading - s.heading)
    if abs(err) > PI / 2.0:
        err = wrap_angle(err + PI)
    if abs(err) < 0.25:
        return STOP
    return SPIN_CCW if err > 0.0 else SPIN_CW


def _in_own_area(p: P, margin: float) -> bool:
    return p[0] < -HALF_LENGTH + PENALTY_DEPTH + margin and abs(p[1]) < PENALTY_WIDTH / 2.0 + margin


def _in_opp_area(p: P) -> bool:
    return p[0] > HALF_LENGTH - PENALTY_DEPTH and abs(p[1]) < PENALTY_WIDTH / 2.0


def _off_segment(p: P, a: P, b: P) -> Tuple[float, float]:
    ab = _sub(b, a)
    l2 = max(ab[0] * ab[0] + ab[1] * ab[1], 1e-9)
    t = _clamp(((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / l2, 0.0, 1.0)
    q = (a[0] + t * ab[0], a[1] + t * ab[1])
    return (_norm(_sub(p, q)), t)


def _clear_path(s: _Seen, a: P, b: P, width: float) -> bool:
    for o in s.opps:
        d, t = _off_segment(o, a, b)
        if not (d > width or t <= 0.0):
            return False
    return True


def _aim(s: _Seen) -> Tuple[P, bool]:
    goal = (HALF_LENGTH + 0.1, _clamp(s.ball[1] * 0.25, -0.3, 0.3))
    if _clear_path(s, s.ball, goal, 0.15):
        return (goal, True)
    best: Optional[P] = None
    for m in s.mates:
        if m[0] > s.ball[0] + 0.2 and _norm(_sub(m, s.ball)) > 0.5 and _clear_path(s, s.ball, m, 0.15):
            # Rust's max_by keeps the last of equal maxima
            if best is None or m[0] >= best[0]:
                best = m
    if best is not None:
        return (best, False)
    return (goal, True)


def _attack(s: _Seen, may_kick: bool) -> int:
    target, shot = _aim(s)
    u = _unit(_sub(target, s.ball))
    rel = _sub(s.me, s.ball)
    along = rel[0] * u[0] + rel[1] * u[1]
    lat = rel[0] * u[1] - rel[1] * u[0]
    behind = along < -0.02 and abs(lat) < 0.5 * (-along) + 0.04
    if behind:
        heading_err = abs(wrap_angle(math.atan2(u[1], u[0]) - s.heading))
        to_goal = _norm(_sub(target, s.ball))
        range_ok = to_goal < 3.2 if shot else to_goal < 2.5
        if (
            may_kick
            and s.ball_dist < 0.22
            and abs(s.ball_bearing) < 0.35
            and heading_err < 0.3
            and range_ok
            and not _in_opp_area(s.me)
        ):
            return KICK_FLAT
        through = (s.ball[0] + 0.2 * u[0], s.ball[1] + 0.2 * u[1])
        return _steer(s.bearing(through))
    side = 1.0 if lat >= 0.0 else -1.0
    n = (u[1] * side, -u[0] * side)
    if along > -0.1 and abs(lat) < 0.25:
        waypoint = (s.ball[0] - 0.1 * u[0] + 0.3 * n[0], s.ball[1] - 0.1 * u[1] + 0.3 * n[1])
    else:
        waypoint = (s.ball[0] - 0.25 * u[0], s.ball[1] - 0.25 * u[1])
    return _go_to(s, waypoint, False)


def _goalkeeper(s: _Seen) -> int:
    goal = (-HALF_LENGTH, 0.0)
    ball_in_area = _in_own_area(s.ball, 0.0)
    if ball_in_area and s.ball[0] > s.me[0] - 0.05 and (s.closest or s.ball_dist < 0.35):
        u = _unit(_sub(s.ball, goal))
        facing = abs(wrap_angle(math.atan2(u[1], u[0]) - s.heading))
        if s.ball_dist < 0.22 and abs(s.ball_bearing) < 0.4 and facing < 0.9:
            return KICK_CHIP
        return _go_to(s, s.ball, True)
    u = _unit(_sub(s.ball, goal))
    r = 0.35
    target = (max(goal[0] + r * u[0], -HALF_LENGTH + 0.08), _clamp(goal[1] + r * u[1], -0.45, 0.45))
    if _norm(_sub(target, s.me)) < 0.05:
        return _face_axis(s, PI / 2.0)
    return _go_to(s, target, True)


def _steer_stop(s: _Seen) -> int:
    if abs(s.ball_bearing) < 0.3:
        return STOP
    return SPIN_CCW if s.ball_bearing > 0.0 else SPIN_CW


def _defender(s: _Seen, slot: int) -> int:
    if s.closest:
        return _attack(s, True)
    goal = (-HALF_LENGTH, 0.0)
    side = 1.0 if slot == 1 else -1.0
    mark: Optional[P] = None
    for o in s.opps:
        # Rust's min_by keeps the first of equal minima
        if o[0] < 0.0 and o[1] * side > -0.3 and (mark is None or _norm(_sub(o, goal)) < _norm(_sub(mark, goal))):
            mark = o
    if mark is not None:
        u = _unit(_sub(goal, mark))
        target = (mark[0] + 0.3 * u[0], mark[1] + 0.3 * u[1])
    else:
        k = 0.45
        target = (goal[0] + k * (s.ball[0] - goal[0]), goal[1] + k * (s.ball[1] - goal[1]) + 0.35 * side)
    target = (
        _clamp(target[0], -HALF_LENGTH + 0.5, max(s.ball[0] - 0.3, -HALF_LENGTH + 0.5)),
        _clamp(target[1], -HALF_WIDTH + 0.2, HALF_WIDTH - 0.2),
    )
    if _norm(_sub(target, s.me)) < 0.06:
        return _steer_stop(s)
    return _go_to(s, target, True)


def _forward(s: _Seen, slot: int) -> int:
    ball_in_own_area = _in_own_area(s.ball, 0.1)
    chase = (s.closest or (slot == 4 and s.ball[0] > -0.5)) and not ball_in_own_area
    if chase:
        return _attack(s, True)
    side = 1.0 if slot == 3 else -1.0
    target = (
        _clamp(s.ball[0] + 0.8, -HALF_LENGTH + PENALTY_DEPTH + 0.3, HALF_LENGTH - PENALTY_DEPTH - 0.2),
        _clamp(0.5 * s.ball[1] + 0.7 * side, -HALF_WIDTH + 0.3, HALF_WIDTH - 0.3),
    )
    if _in_own_area(target, 0.15):
        target = (-HALF_LENGTH + PENALTY_DEPTH + 0.3, target[1])
    if _norm(_sub(target, s.me)) < 0.08:
        return _steer_stop(s)
    return _go_to(s, target, False)


def reference_action(obs: Sequence[float], slot: int) -> int:
    """The reference team's action for the robot at `slot` from its observation (46 values,
    the team's view); a robot the rules hold stops."""
    if len(obs) < OBS_DIM or obs[ACTIVE] < 0.5:
        return STOP
    s = _Seen(obs)
    if slot == 0:
        return _goalkeeper(s)
    if slot in (1, 2):
        return _defender(s, slot)
    return _forward(s, slot)


class ReferenceTeam:
    """Plays the reference team for the worlds of a match; checks the server's layout first."""

    def __init__(self, spec: "pb.Spec"):
        names = {f.index: f.name for f in spec.observation}
        for i, name in NAMES.items():
            if names.get(i) != name:
                raise ValueError(f"observation index {i} is {names.get(i)!r} on this server, {name!r} wanted")
        if spec.obs_dim != OBS_DIM or spec.robots_per_team != ROBOTS_PER_TEAM:
            raise ValueError(f"a {OBS_DIM}-value observation and {ROBOTS_PER_TEAM} robots wanted")
        self.n = spec.robots_per_team
        self.obs_dim = spec.obs_dim

    def team(self, world: "pb.WorldStep") -> List[int]:
        o = world.obs
        return [reference_action(o[s * self.obs_dim : (s + 1) * self.obs_dim], s) for s in range(self.n)]
