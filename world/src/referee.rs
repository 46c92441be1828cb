//! The AIWC supervisor's rules (docs/world.md, rules) as plain state and pure logic: it reads what
//! happened in a frame and says what the world must do (place robots and ball for a restart,
//! reposition a robot, send one to the foul zone, bring one back). It never touches physics.

use serde::{Deserialize, Serialize};

use super::config::{KickoffGoalRule, RuleSwitches, TimingConfig};
use super::field;
use super::ids::{RobotId, TeamId, N_ROBOTS, ROBOTS_PER_TEAM};

/// Why play restarted this frame, from the world's point of view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Call {
    None,
    GameStart,
    Goal { scorer: TeamId },
    GameEnd,
    Deadlock,
    GoalKick { team: TeamId },
    CornerKick { team: TeamId },
    PenaltyKick { team: TeamId },
    HalfTime,
}

/// The reset reason a team's client sees (docs/world.md, rules; team-relative for goals).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ResetReason {
    None = 0,
    GameStart = 1,
    ScoreMyTeam = 2,
    ScoreOpponent = 3,
    GameEnd = 4,
    Deadlock = 5,
    GoalKick = 6,
    CornerKick = 7,
    PenaltyKick = 8,
    HalfTime = 9,
    EpisodeEnd = 10,
}

impl Call {
    /// The reset reason `team` sees for this call.
    pub fn reason_for(self, team: TeamId) -> ResetReason {
        match self {
            Call::None => ResetReason::None,
            Call::GameStart => ResetReason::GameStart,
            Call::Goal { scorer } if scorer == team => ResetReason::ScoreMyTeam,
            Call::Goal { .. } => ResetReason::ScoreOpponent,
            Call::GameEnd => ResetReason::GameEnd,
            Call::Deadlock => ResetReason::Deadlock,
            Call::GoalKick { .. } => ResetReason::GoalKick,
            Call::CornerKick { .. } => ResetReason::CornerKick,
            Call::PenaltyKick { .. } => ResetReason::PenaltyKick,
            Call::HalfTime => ResetReason::HalfTime,
        }
    }

    /// Does this call end a training window (a restart of the game: goal, half time, end)?
    pub fn ends_window(self) -> bool {
        matches!(self, Call::Goal { .. } | Call::HalfTime | Call::GameEnd)
    }
}

/// A set piece: who may move until it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SetPiece {
    Kickoff,
    GoalKick,
    CornerKick,
    PenaltyKick,
}

/// A placement the world must carry out: every robot to its spot for `piece` taken by `team`,
/// the ball to the spot. `corner_y` picks the corner of a corner kick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    pub piece: SetPiece,
    pub team: TeamId,
    pub ball: (f32, f32),
}

/// What play is doing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Phase {
    /// Everyone may move.
    Playing,
    /// Nobody moves until `until`, then `piece` for `team` starts.
    Paused {
        until: u32,
        piece: SetPiece,
        team: TeamId,
    },
    /// Only the set piece's robots move until `until` (or the piece ends earlier).
    SetPiece {
        piece: SetPiece,
        team: TeamId,
        until: u32,
    },
    /// The game is over.
    Ended,
}

/// What the referee sees at the end of a frame.
#[derive(Debug, Clone)]
pub struct FrameView {
    /// Robot positions (world coordinates), by world index.
    pub robot_xy: [(f32, f32); N_ROBOTS],
    pub upright: [bool; N_ROBOTS],
    pub ball: (f32, f32, f32),
    pub ball_speed: f32,
    /// Robots that touched the ball this frame.
    pub touched: [bool; N_ROBOTS],
    /// The last physics step of the frame (1-based; 0: none) in which each robot touched it:
    /// the last touch is the latest, whichever team's robot comes first in world order.
    pub touch_step: [u32; N_ROBOTS],
}

/// What the world must do after a frame.
#[derive(Debug, Clone, Default)]
pub struct Orders {
    pub place: Option<Placement>,
    /// Move the ball alone (deadlock relocation).
    pub relocate_ball: Option<(f32, f32)>,
    pub reposition: Vec<RobotId>,
    pub send_off: Vec<RobotId>,
    pub bring_back: Vec<RobotId>,
}

/// Rule state of one game.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Referee {
    pub rules: RuleSwitches,
    pub half_frames: u32,
    /// Frames played in this game.
    pub frame: u32,
    /// 1 or 2.
    pub half: u32,
    pub phase: Phase,
    pub score: [u32; 2],
    pub last_touch: Option<TeamId>,
    deadlock_frames: u32,
    in_opponent_area_frames: [u32; N_ROBOTS],
    gk_outside_frames: [u32; 2],
    fallen_frames: [u32; N_ROBOTS],
    /// Frame at which a robot in the foul zone comes back.
    pub foul_until: [Option<u32>; N_ROBOTS],
    /// The team kicking off, from its kickoff until a touch ends the `no_goal_from_kickoff`
    /// spell (docs/world.md, rules): under `direct` any robot's but the kicking F2's, under
    /// `indirect` only one of the kicking team's other robots.
    #[serde(default)]
    pub kickoff_untouched: Option<TeamId>,
}

/// A rule judged on the ball while play is on: the call it makes, if any.
type BallRule = fn(&mut Referee, &FrameView, &mut Orders) -> Option<Call>;

/// Frames of the pause after a goal, of a set piece, and of the reposition / fall / foul timers.
const PAUSE_FRAMES: u32 = 60;
const SET_PIECE_FRAMES: u32 = 60;
const AREA_FRAMES: u32 = 20;
const FALLEN_FRAMES: u32 = 60;
const FOUL_FRAMES: u32 = 100;
const DEADLOCK_FRAMES: u32 = 80;
const DEADLOCK_SPEED: f32 = 0.4;

impl Referee {
    /// A new game; the first kickoff is the home team's.
    pub fn new(rules: RuleSwitches, timing: &TimingConfig) -> Referee {
        Referee {
            rules,
            half_frames: timing.half_frames,
            frame: 0,
            half: 1,
            phase: Phase::Playing,
            score: [0, 0],
            last_touch: None,
            deadlock_frames: 0,
            in_opponent_area_frames: [0; N_ROBOTS],
            gk_outside_frames: [0; 2],
            fallen_frames: [0; N_ROBOTS],
            foul_until: [None; N_ROBOTS],
            kickoff_untouched: None,
        }
    }

    /// The same rule state with the teams' labels swapped (the field turned by π): what the
    /// game looks like to the other side (tests of home/away symmetry).
    pub fn mirrored(&self) -> Referee {
        fn swap_robots<T: Copy>(a: &[T; N_ROBOTS]) -> [T; N_ROBOTS] {
            std::array::from_fn(|i| a[(i + ROBOTS_PER_TEAM) % N_ROBOTS])
        }
        let phase = match self.phase {
            Phase::Paused { until, piece, team } => Phase::Paused {
                until,
                piece,
                team: team.other(),
            },
            Phase::SetPiece { piece, team, until } => Phase::SetPiece {
                piece,
                team: team.other(),
                until,
            },
            p => p,
        };
        Referee {
            rules: self.rules.clone(),
            half_frames: self.half_frames,
            frame: self.frame,
            half: self.half,
            phase,
            score: [self.score[1], self.score[0]],
            last_touch: self.last_touch.map(TeamId::other),
            deadlock_frames: self.deadlock_frames,
            in_opponent_area_frames: swap_robots(&self.in_opponent_area_frames),
            gk_outside_frames: [self.gk_outside_frames[1], self.gk_outside_frames[0]],
            fallen_frames: swap_robots(&self.fallen_frames),
            foul_until: swap_robots(&self.foul_until),
            kickoff_untouched: self.kickoff_untouched.map(TeamId::other),
        }
    }

    /// The placement that starts the game (the world carries it out at reset).
    pub fn start(&mut self) -> Placement {
        self.start_piece(SetPiece::Kickoff, TeamId::Home, (0.0, 0.0))
    }

    /// +1 when `team` attacks +x now, -1 otherwise.
    pub fn attack_sign(&self, team: TeamId) -> f32 {
        let home = if self.half == 1 || !self.rules.halves {
            1.0
        } else {
            -1.0
        };
        match team {
            TeamId::Home => home,
            TeamId::Away => -home,
        }
    }

    /// May robot `id` move this frame?
    pub fn active(&self, id: RobotId) -> bool {
        if self.foul_until[id.index()].is_some() {
            return false;
        }
        match self.phase {
            Phase::Playing => true,
            Phase::Paused { .. } | Phase::Ended => false,
            Phase::SetPiece { piece, team, .. } => match piece {
                SetPiece::Kickoff | SetPiece::CornerKick => {
                    id.team == team && id.slot == RobotId::F2
                }
                SetPiece::GoalKick => id.team == team && id.slot == RobotId::GK,
                SetPiece::PenaltyKick => {
                    (id.team == team && id.slot == RobotId::F2)
                        || (id.team != team && id.slot == RobotId::GK)
                }
            },
        }
    }

    /// Is the game over?
    pub fn ended(&self) -> bool {
        self.phase == Phase::Ended
    }

    fn start_piece(&mut self, piece: SetPiece, team: TeamId, ball: (f32, f32)) -> Placement {
        let enabled = match piece {
            SetPiece::Kickoff => self.rules.kickoff,
            _ => true,
        };
        // with kickoffs switched off there is no kickoff to score from
        self.kickoff_untouched = (piece == SetPiece::Kickoff && enabled).then_some(team);
        self.phase = if enabled {
            Phase::SetPiece {
                piece,
                team,
                until: self.frame + SET_PIECE_FRAMES,
            }
        } else {
            Phase::Playing
        };
        self.deadlock_frames = 0;
        Placement { piece, team, ball }
    }

    /// Ball spot of a set piece for `team`, in world coordinates.
    fn spot(&self, piece: SetPiece, team: TeamId, ball_y: f32) -> (f32, f32) {
        let s = self.attack_sign(team);
        let (x, y) = match piece {
            SetPiece::Kickoff => (0.0, 0.0),
            SetPiece::GoalKick => (-field::HALF_LENGTH + 0.5, 0.0),
            SetPiece::CornerKick => {
                // the corner on the side the ball left, in the kicking team's view
                let side = if s * ball_y >= 0.0 { 1.0 } else { -1.0 };
                (field::HALF_LENGTH - 0.3, side * (field::HALF_WIDTH - 0.35))
            }
            SetPiece::PenaltyKick => (field::HALF_LENGTH - 0.65, 0.0),
        };
        (s * x, s * y)
    }

    fn restart(&mut self, piece: SetPiece, team: TeamId, ball_y: f32) -> Placement {
        let spot = self.spot(piece, team, ball_y);
        self.start_piece(piece, team, spot)
    }

    /// Judges one frame that has just been played and advances the clock: the rules in their
    /// order of precedence, the first that makes a call ending the frame's judgement
    /// (docs/world.md, rules).
    pub fn judge(&mut self, view: &FrameView) -> (Call, Orders) {
        let mut orders = Orders::default();
        if self.ended() {
            return (Call::GameEnd, orders);
        }
        self.frame += 1;
        self.note_touches(view);
        // foul-zone returns come first: they are due whatever else happens
        self.foul_zone_returns(&mut orders);
        if let Some(call) = self.clock(&mut orders) {
            return (call, orders);
        }
        if let Some(call) = self.goal(view, &mut orders) {
            return (call, orders);
        }
        self.advance_phase(view);
        if self.phase == Phase::Playing {
            let rules: [BallRule; 3] = [
                Self::out_of_play,
                Self::penalty_area_crowding,
                Self::deadlock,
            ];
            for rule in rules {
                if let Some(call) = rule(self, view, &mut orders) {
                    return (call, orders);
                }
            }
        }
        self.robot_rules(view, &mut orders);
        (Call::None, orders)
    }

    /// The last team to touch the ball, and the end of a kickoff's no-goal spell. Both judged
    /// with no side first: the latest touch of the frame decides; when robots of both teams
    /// touched it in that same physics step, the last touch stays as it was.
    fn note_touches(&mut self, view: &FrameView) {
        let latest = |team: TeamId| {
            (0..ROBOTS_PER_TEAM)
                .map(|slot| view.touch_step[RobotId { team, slot }.index()])
                .max()
                .unwrap_or(0)
        };
        let (h, a) = (latest(TeamId::Home), latest(TeamId::Away));
        if h > a {
            self.last_touch = Some(TeamId::Home);
        } else if a > h {
            self.last_touch = Some(TeamId::Away);
        }
        let Some(kicking) = self.kickoff_untouched else {
            return;
        };
        let ends = |id: RobotId| match self.rules.no_goal_from_kickoff {
            KickoffGoalRule::Off => true,
            KickoffGoalRule::Direct => !(id.team == kicking && id.slot == RobotId::F2),
            KickoffGoalRule::Indirect => id.team == kicking && id.slot != RobotId::F2,
        };
        if (0..N_ROBOTS).any(|i| view.touched[i] && ends(RobotId::from_index(i))) {
            self.kickoff_untouched = None;
        }
    }

    /// Robots whose time in the foul zone is up come back.
    fn foul_zone_returns(&mut self, orders: &mut Orders) {
        for i in 0..N_ROBOTS {
            if let Some(until) = self.foul_until[i] {
                if self.frame >= until {
                    self.foul_until[i] = None;
                    orders.bring_back.push(RobotId::from_index(i));
                }
            }
        }
    }

    /// Half time and the end of the game.
    fn clock(&mut self, orders: &mut Orders) -> Option<Call> {
        if self.frame >= 2 * self.half_frames {
            self.phase = Phase::Ended;
            return Some(Call::GameEnd);
        }
        if self.rules.halves && self.half == 1 && self.frame >= self.half_frames {
            self.half = 2;
            orders.place = Some(self.restart(SetPiece::Kickoff, TeamId::Away, 0.0));
            return Some(Call::HalfTime);
        }
        None
    }

    /// A goal (or, straight from a kickoff, a goal kick): play pauses, the conceding team
    /// kicks off.
    fn goal(&mut self, view: &FrameView, orders: &mut Orders) -> Option<Call> {
        let (bx, by, bz) = view.ball;
        for team in TeamId::BOTH {
            let s = self.attack_sign(team);
            if field::in_goal(bx, by, s) && bz < field::GOAL_HEIGHT {
                let conceding = team.other();
                if self.rules.no_goal_from_kickoff != KickoffGoalRule::Off
                    && self.kickoff_untouched == Some(team)
                {
                    // straight from the kickoff: no goal, a goal kick to the defenders
                    orders.place = Some(self.restart(SetPiece::GoalKick, conceding, by));
                    return Some(Call::GoalKick { team: conceding });
                }
                self.score[team.index()] += 1;
                let placement = Placement {
                    piece: SetPiece::Kickoff,
                    team: conceding,
                    ball: (0.0, 0.0),
                };
                self.phase = Phase::Paused {
                    until: self.frame + PAUSE_FRAMES,
                    piece: SetPiece::Kickoff,
                    team: conceding,
                };
                self.deadlock_frames = 0;
                orders.place = Some(placement);
                return Some(Call::Goal { scorer: team });
            }
        }
        None
    }

    /// The end of a pause (the set piece starts) and of a set piece (play goes on).
    fn advance_phase(&mut self, view: &FrameView) {
        let (bx, by, _) = view.ball;
        match self.phase {
            Phase::Paused { until, piece, team } if self.frame >= until => {
                // the ball already lies on the spot: no new placement is needed
                self.start_piece(piece, team, (bx, by));
            }
            Phase::SetPiece { piece, team, until } => {
                let taker = match piece {
                    SetPiece::GoalKick => RobotId::GK,
                    _ => RobotId::F2,
                };
                let touched = view.touched[RobotId { team, slot: taker }.index()];
                let left_circle =
                    piece == SetPiece::Kickoff && (bx * bx + by * by).sqrt() > field::CENTRE_CIRCLE;
                if touched || left_circle || self.frame >= until {
                    self.phase = Phase::Playing;
                }
            }
            _ => {}
        }
    }

    /// Ball out of play: a corner kick if the defenders touched it last, else a goal kick.
    fn out_of_play(&mut self, view: &FrameView, orders: &mut Orders) -> Option<Call> {
        let (bx, by, _) = view.ball;
        if !self.rules.out_of_play || field::inside(bx, by) {
            return None;
        }
        let defender = self.defender_of_x(bx);
        Some(if self.last_touch == Some(defender) {
            orders.place = Some(self.restart(SetPiece::CornerKick, defender.other(), by));
            Call::CornerKick {
                team: defender.other(),
            }
        } else {
            orders.place = Some(self.restart(SetPiece::GoalKick, defender, by));
            Call::GoalKick { team: defender }
        })
    }

    /// Penalty-area crowding: too many defenders give a penalty kick, too many attackers a goal
    /// kick.
    fn penalty_area_crowding(&mut self, view: &FrameView, orders: &mut Orders) -> Option<Call> {
        let (bx, by, _) = view.ball;
        if !self.rules.penalty_area_crowding {
            return None;
        }
        let defender = self.defender_of_x(bx);
        let goal_sign = -self.attack_sign(defender);
        if !field::in_penalty_area(bx, by, goal_sign) {
            return None;
        }
        let (def_n, att_n) = self.count_in_area(view, defender, goal_sign);
        if def_n > 3 {
            let team = defender.other();
            orders.place = Some(self.restart(SetPiece::PenaltyKick, team, by));
            return Some(Call::PenaltyKick { team });
        }
        if att_n > 2 {
            orders.place = Some(self.restart(SetPiece::GoalKick, defender, by));
            return Some(Call::GoalKick { team: defender });
        }
        None
    }

    /// Deadlock: a ball too slow for too long is restarted by where it lies.
    fn deadlock(&mut self, view: &FrameView, orders: &mut Orders) -> Option<Call> {
        let (bx, by, _) = view.ball;
        if !self.rules.deadlock {
            return None;
        }
        if view.ball_speed < DEADLOCK_SPEED {
            self.deadlock_frames += 1;
        } else {
            self.deadlock_frames = 0;
        }
        if self.deadlock_frames < DEADLOCK_FRAMES {
            return None;
        }
        self.deadlock_frames = 0;
        let defender = self.defender_of_x(bx);
        let goal_sign = -self.attack_sign(defender);
        if field::in_penalty_area(bx, by, goal_sign) {
            let (def_n, att_n) = self.count_in_area(view, defender, goal_sign);
            return Some(if def_n >= att_n {
                orders.place = Some(self.restart(SetPiece::GoalKick, defender, by));
                Call::GoalKick { team: defender }
            } else {
                let team = defender.other();
                orders.place = Some(self.restart(SetPiece::PenaltyKick, team, by));
                Call::PenaltyKick { team }
            });
        }
        if field::in_corner(bx, by, goal_sign) {
            let team = defender.other();
            orders.place = Some(self.restart(SetPiece::CornerKick, team, by));
            return Some(Call::CornerKick { team });
        }
        let sx = if bx >= 0.0 { 1.0 } else { -1.0 };
        let sy = if by >= 0.0 { 1.0 } else { -1.0 };
        orders.relocate_ball = Some((1.5 * sx, 1.0 * sy));
        Some(Call::Deadlock)
    }

    /// The team whose goal is on the side of `x`.
    fn defender_of_x(&self, x: f32) -> TeamId {
        let side = if x >= 0.0 { 1.0 } else { -1.0 };
        if -self.attack_sign(TeamId::Home) == side {
            TeamId::Home
        } else {
            TeamId::Away
        }
    }

    fn count_in_area(&self, view: &FrameView, defender: TeamId, goal_sign: f32) -> (u32, u32) {
        let mut def_n = 0;
        let mut att_n = 0;
        for i in 0..N_ROBOTS {
            if self.foul_until[i].is_some() {
                continue;
            }
            let (x, y) = view.robot_xy[i];
            if field::in_penalty_area(x, y, goal_sign) {
                if RobotId::from_index(i).team == defender {
                    def_n += 1;
                } else {
                    att_n += 1;
                }
            }
        }
        (def_n, att_n)
    }

    /// Per-robot rules: stays in the opponent's area, a GK outside its area, falls, off field.
    fn robot_rules(&mut self, view: &FrameView, orders: &mut Orders) {
        for i in 0..N_ROBOTS {
            let id = RobotId::from_index(i);
            // a robot coming back this frame still stands in the foul zone in `view`
            if self.foul_until[i].is_some() || orders.bring_back.contains(&id) {
                continue;
            }
            let (x, y) = view.robot_xy[i];
            let s = self.attack_sign(id.team);
            if self.rules.foul_zone {
                let off_field = !field::inside(x, y);
                self.fallen_frames[i] = if view.upright[i] {
                    0
                } else {
                    self.fallen_frames[i] + 1
                };
                if off_field || self.fallen_frames[i] >= FALLEN_FRAMES {
                    self.fallen_frames[i] = 0;
                    self.foul_until[i] = Some(self.frame + FOUL_FRAMES);
                    orders.send_off.push(id);
                    continue;
                }
            }
            if !self.rules.reposition {
                continue;
            }
            let in_opp = field::in_penalty_area(x, y, s);
            self.in_opponent_area_frames[i] = if in_opp {
                self.in_opponent_area_frames[i] + 1
            } else {
                0
            };
            if self.in_opponent_area_frames[i] > AREA_FRAMES {
                self.in_opponent_area_frames[i] = 0;
                orders.reposition.push(id);
                continue;
            }
            if id.slot == RobotId::GK {
                let t = id.team.index();
                let in_own = field::in_penalty_area(x, y, -s);
                self.gk_outside_frames[t] = if in_own {
                    0
                } else {
                    self.gk_outside_frames[t] + 1
                };
                if self.gk_outside_frames[t] > AREA_FRAMES {
                    self.gk_outside_frames[t] = 0;
                    orders.reposition.push(id);
                }
            }
        }
    }

    /// Robots of `team` in the foul zone.
    pub fn in_foul_zone(&self, id: RobotId) -> bool {
        self.foul_until[id.index()].is_some()
    }
}
