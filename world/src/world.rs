//! `World`: one 5 vs 5 game — the rapier scene, the robots' actuators and the referee —
//! stepped a 50 ms frame at a time. All of its state is plain serialisable data, so a world
//! can be snapshot to bytes and restored to continue bit-identically.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::action::Command;
use super::config::{ConfigError, RobotModel, WorldConfig};
use super::field;
use super::ids::{RobotId, TeamId, N_ROBOTS, ROBOTS_PER_TEAM};
use super::jointed;
use super::referee::{Call, FrameView, Placement, Referee, SetPiece};
use super::robot::{self, ActuatorState, RoleParams};

/// Ball radius and mass (docs/world.md, field and robots).
pub const BALL_RADIUS: f32 = 0.05;
pub const BALL_MASS: f32 = 0.0184;
/// Rolling resistance of the ball, as linear and angular damping.
const BALL_DAMPING: f32 = 0.4;

/// Snapshot header: magic and format version (2: a SHA-256 digest at the end).
const SNAPSHOT_MAGIC: &[u8; 8] = b"SOCCERW\0";
const SNAPSHOT_VERSION: u32 = 2;
const DIGEST_BYTES: usize = 32;

fn digest(bytes: &[u8]) -> [u8; DIGEST_BYTES] {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).into()
}

/// Errors of a world's own operations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    #[error("the game is over (frame {frame}); reset the world to play again")]
    GameOver { frame: u32 },
    #[error("snapshot: {0}")]
    Snapshot(String),
    /// The physics panicked while stepping (an inconsistent state, e.g. restored from altered
    /// bytes): the game cannot go on; every later step says so.
    #[error("the game is broken and cannot be stepped: {0}")]
    Broken(String),
    #[error(transparent)]
    Config(#[from] ConfigError),
}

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

/// One game.
#[derive(Serialize, Deserialize)]
pub struct World {
    cfg: WorldConfig,
    physics: PhysicsWorld,
    robot_bodies: [RigidBodyHandle; N_ROBOTS],
    robot_colliders: [ColliderHandle; N_ROBOTS],
    /// The jointed model's wheels and plates, one entry a robot (empty for the simple model).
    #[serde(default)]
    parts: Vec<jointed::Parts>,
    ball_body: RigidBodyHandle,
    ball_collider: ColliderHandle,
    act: [ActuatorState; N_ROBOTS],
    referee: Referee,
    rng: ChaCha8Rng,
    /// Game frame at which each robot last touched the ball.
    last_touch_frame: [Option<u32>; N_ROBOTS],
    /// Commands in force (after the rules froze whoever may not move).
    commands: [Command; N_ROBOTS],
    last_call: Call,
    /// Ball position and velocity at the end of the last frame, before any restart moved it.
    ball_at_frame_end: (Vector, Vector),
    /// Why the game broke (a panic while stepping): set once, then every step refuses.
    #[serde(skip)]
    broken: Option<String>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("frame", &self.referee.frame)
            .field("score", &self.referee.score)
            .field("phase", &self.referee.phase)
            .finish_non_exhaustive()
    }
}

impl World {
    /// A new game from `seed`, at its kickoff.
    pub fn new(cfg: WorldConfig, seed: u64) -> Result<World, WorldError> {
        cfg.validate()?;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -robot::GRAVITY);
        physics.integration_parameters.dt = cfg.timing.physics_dt();
        physics.integration_parameters.num_solver_iterations =
            cfg.timing.solver_iterations as usize;
        field::build_static(&mut physics);

        let mut robot_bodies = [RigidBodyHandle::invalid(); N_ROBOTS];
        let mut robot_colliders = [ColliderHandle::invalid(); N_ROBOTS];
        let mut parts = Vec::new();
        for i in 0..N_ROBOTS {
            let params = RoleParams::of(RobotId::from_index(i).role());
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, robot::HALF_HEIGHT))
                .can_sleep(false);
            let collider = match cfg.robot_model {
                RobotModel::Simple => {
                    ColliderBuilder::cuboid(robot::HALF_SIZE, robot::HALF_SIZE, robot::HALF_HEIGHT)
                        .mass_properties(robot::mass_properties(&params))
                        .friction(0.0)
                        .friction_combine_rule(CoefficientCombineRule::Min)
                        .restitution(0.1)
                }
                RobotModel::Jointed => jointed::chassis_collider(&params),
            };
            let (b, c) = physics.insert(body, collider);
            robot_bodies[i] = b;
            robot_colliders[i] = c;
            if cfg.robot_model == RobotModel::Jointed {
                parts.push(jointed::build(&mut physics, b));
            }
        }
        let ball = RigidBodyBuilder::dynamic()
            .translation(Vector::new(0.0, 0.0, BALL_RADIUS))
            .ccd_enabled(true)
            .linear_damping(BALL_DAMPING)
            .angular_damping(BALL_DAMPING)
            .can_sleep(false);
        let ball_col = ColliderBuilder::ball(BALL_RADIUS)
            .mass(BALL_MASS)
            .friction(0.1)
            .restitution(0.3)
            .collision_groups(InteractionGroups::new(
                jointed::BALL,
                jointed::FLOOR
                    | jointed::WALLS
                    | jointed::CHASSIS
                    | jointed::BALL
                    | jointed::KICKER,
                InteractionTestMode::And,
            ));
        let (ball_body, ball_collider) = physics.insert(ball, ball_col);

        let referee = Referee::new(cfg.rules.clone(), &cfg.timing);
        let mut world = World {
            cfg,
            physics,
            robot_bodies,
            robot_colliders,
            parts,
            ball_body,
            ball_collider,
            act: [ActuatorState::default(); N_ROBOTS],
            referee,
            rng: ChaCha8Rng::seed_from_u64(seed),
            last_touch_frame: [None; N_ROBOTS],
            commands: [Command::STOP; N_ROBOTS],
            last_call: Call::GameStart,
            ball_at_frame_end: (Vector::new(0.0, 0.0, BALL_RADIUS), Vector::ZERO),
            broken: None,
        };
        let start = world.referee.start();
        world.place(&start);
        Ok(world)
    }

    /// The configuration this world runs with.
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// The referee's state: clock, half, phase, score.
    pub fn referee(&self) -> &Referee {
        &self.referee
    }

    /// The call of the last frame (GameStart before the first frame).
    pub fn last_call(&self) -> Call {
        self.last_call
    }

    /// Plays one 50 ms frame with one command per robot (world index order, home first).
    /// Robots the rules freeze play `Command::STOP` whatever they were told. A panic inside
    /// (the physics of an inconsistent state) is contained: the game is marked broken and this
    /// and every later step answer `WorldError::Broken`.
    pub fn step_frame(&mut self, cmds: &[Command; N_ROBOTS]) -> Result<Call, WorldError> {
        if let Some(why) = &self.broken {
            return Err(WorldError::Broken(why.clone()));
        }
        let stepped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.step_frame_unguarded(cmds)
        }));
        stepped.unwrap_or_else(|p| {
            let why = format!("frame {}: {}", self.referee.frame, panic_text(&*p));
            self.broken = Some(why.clone());
            Err(WorldError::Broken(why))
        })
    }

    fn step_frame_unguarded(&mut self, cmds: &[Command; N_ROBOTS]) -> Result<Call, WorldError> {
        if self.referee.ended() {
            return Err(WorldError::GameOver {
                frame: self.referee.frame,
            });
        }
        let spf = self.cfg.timing.physics_steps_per_frame;
        for i in 0..N_ROBOTS {
            let id = RobotId::from_index(i);
            self.commands[i] = if self.referee.active(id) {
                cmds[i]
            } else {
                Command::STOP
            };
            let body = &self.physics.bodies[self.robot_bodies[i]];
            let kick_allowed = !(self.cfg.rules.no_kick_in_opponent_penalty_area && {
                let p = body.translation();
                field::in_penalty_area(p.x, p.y, self.referee.attack_sign(id.team))
            });
            if self.referee.active(id) {
                let model = self.cfg.robot_model;
                robot::trigger(
                    model,
                    body,
                    &self.commands[i],
                    &mut self.act[i],
                    spf,
                    kick_allowed,
                );
            }
        }
        let mut touch_step = [0u32; N_ROBOTS];
        for step in 1..=spf {
            self.physics_step(&mut touch_step, step);
        }
        let view = self.frame_view(touch_step);
        let touched = view.touched;
        let ball = &self.physics.bodies[self.ball_body];
        self.ball_at_frame_end = (ball.translation(), ball.linvel());
        let (call, orders) = self.referee.judge(&view);
        for (i, t) in touched.iter().enumerate() {
            if *t {
                self.last_touch_frame[i] = Some(self.referee.frame);
            }
        }
        if let Some(p) = orders.place {
            self.place(&p);
        }
        if let Some((x, y)) = orders.relocate_ball {
            self.place_ball(x, y);
        }
        // one jitter a slot, shared by both teams' robots of that slot: no side draws first
        let back: Vec<RobotId> = orders
            .reposition
            .iter()
            .chain(orders.bring_back.iter())
            .copied()
            .collect();
        for slot in 0..ROBOTS_PER_TEAM {
            if !back.iter().any(|id| id.slot == slot) {
                continue;
            }
            let j = self.jitter();
            for id in back.iter().filter(|id| id.slot == slot) {
                let (x, y, h) = field::formation_position(id.slot);
                self.place_robot_team_view(*id, x, y, h, j);
            }
        }
        for id in &orders.send_off {
            let i = id.index();
            let (x, y) = field::foul_zone_spot(i);
            self.place_robot(i, x, y, 0.0);
            self.set_robot_enabled(i, false);
        }
        for id in &orders.bring_back {
            self.set_robot_enabled(id.index(), true);
        }
        self.last_call = call;
        Ok(call)
    }

    fn set_robot_enabled(&mut self, i: usize, enabled: bool) {
        self.physics.bodies[self.robot_bodies[i]].set_enabled(enabled);
        if let Some(parts) = self.parts.get(i) {
            jointed::set_enabled(&mut self.physics, parts, enabled);
        }
    }

    /// One physics step; `touch_step[i]` becomes `step` for every robot touching the ball.
    fn physics_step(&mut self, touch_step: &mut [u32; N_ROBOTS], step: u32) {
        let dt = self.cfg.timing.physics_dt();
        let extend_steps = ((robot::KICK_EXTEND_S / dt).round() as u32).max(1);
        for i in 0..N_ROBOTS {
            if !self.physics.bodies[self.robot_bodies[i]].is_enabled() {
                continue;
            }
            let params = RoleParams::of(RobotId::from_index(i).role());
            match self.parts.get(i) {
                None => {
                    let body = &mut self.physics.bodies[self.robot_bodies[i]];
                    robot::apply_drive(body, &self.commands[i], &params, &mut self.act[i], dt);
                }
                Some(parts) => {
                    let parts = *parts;
                    let body = &mut self.physics.bodies[self.robot_bodies[i]];
                    body.set_linear_damping(if robot::upright(body.rotation()) {
                        0.0
                    } else {
                        3.0
                    });
                    jointed::drive(
                        &mut self.physics,
                        &parts,
                        &self.commands[i],
                        &params,
                        &mut self.act[i],
                    );
                }
            }
        }
        // Kicks (simple model) and dribbling act on the ball's velocity. Every robot's effect
        // is worked out from the same ball state, and several at once are averaged with each
        // team's summed on its own first, so neither side's robots act first.
        let ball = &self.physics.bodies[self.ball_body];
        let (bpos, bvel) = (ball.translation(), ball.linvel());
        let simple = self.parts.is_empty();
        let mut team_sum = [Vector::ZERO; 2];
        let mut n = 0u32;
        for i in 0..N_ROBOTS {
            let act = self.act[i];
            let body = &self.physics.bodies[self.robot_bodies[i]];
            if !body.is_enabled() {
                continue;
            }
            let new_vel = if simple && act.kick_extending > 0 && !act.kick_hit {
                let reach = robot::kick_reach(&act, extend_steps);
                let v = robot::kick_ball(body, bpos, bvel, reach, &act, BALL_RADIUS, BALL_MASS);
                if v.is_some() {
                    self.act[i].kick_hit = true;
                    touch_step[i] = step;
                }
                v
            } else if self.commands[i].dribble
                && act.kick_cooldown == 0
                && possesses(body, bpos, bvel)
            {
                let rv = body.linvel();
                let rel = bvel - rv;
                let k = 1.0 - robot::DRIBBLE_DAMPING;
                Some(Vector::new(rv.x + rel.x * k, rv.y + rel.y * k, bvel.z))
            } else {
                None
            };
            if let Some(v) = new_vel {
                team_sum[RobotId::from_index(i).team.index()] += v;
                n += 1;
            }
        }
        if n > 0 {
            let v = (team_sum[0] + team_sum[1]) / n as f32;
            self.physics.bodies[self.ball_body].set_linvel(v, true);
        }
        self.physics.step();
        for a in self.act.iter_mut() {
            robot::tick(a);
        }
        for pair in self
            .physics
            .narrow_phase
            .contact_pairs_with(self.ball_collider)
        {
            if !pair.has_any_active_contact() {
                continue;
            }
            let other = if pair.collider1 == self.ball_collider {
                pair.collider2
            } else {
                pair.collider1
            };
            let robot = self
                .robot_colliders
                .iter()
                .position(|c| *c == other)
                .or_else(|| self.parts.iter().position(|p| p.kick_collider == other));
            if let Some(i) = robot {
                touch_step[i] = step;
            }
        }
    }

    fn frame_view(&self, touch_step: [u32; N_ROBOTS]) -> FrameView {
        let mut robot_xy = [(0.0, 0.0); N_ROBOTS];
        let mut upright = [true; N_ROBOTS];
        for i in 0..N_ROBOTS {
            let b = &self.physics.bodies[self.robot_bodies[i]];
            let p = b.translation();
            robot_xy[i] = (p.x, p.y);
            upright[i] = robot::upright(b.rotation());
        }
        let ball = &self.physics.bodies[self.ball_body];
        let bp = ball.translation();
        FrameView {
            robot_xy,
            upright,
            ball: (bp.x, bp.y, bp.z),
            ball_speed: ball.linvel().length(),
            touched: touch_step.map(|s| s > 0),
            touch_step,
        }
    }

    /// Carries out a restart: every robot to its spot, the ball to the set piece's spot.
    /// Each slot's jitter is drawn once and given to both teams' robots of that slot, each in
    /// its own view, so neither side's formation depends on which is home.
    fn place(&mut self, p: &Placement) {
        for slot in 0..ROBOTS_PER_TEAM {
            let j = self.jitter();
            for team in TeamId::BOTH {
                let kicking = team == p.team;
                let formation = field::kickoff_formation(kicking && p.piece == SetPiece::Kickoff);
                let (x, y, h) = formation[slot];
                let id = RobotId { team, slot };
                if self.referee.in_foul_zone(id) {
                    continue;
                }
                self.place_robot_team_view(id, x, y, h, j);
            }
        }
        self.place_ball(p.ball.0, p.ball.1);
        let s = self.referee.attack_sign(p.team);
        let (bx, by) = (s * p.ball.0, s * p.ball.1);
        match p.piece {
            SetPiece::Kickoff => {}
            SetPiece::GoalKick => {
                let gk = RobotId {
                    team: p.team,
                    slot: RobotId::GK,
                };
                let j = self.jitter();
                self.place_robot_team_view(gk, bx - 0.2, by, 0.0, j);
            }
            SetPiece::CornerKick | SetPiece::PenaltyKick => {
                let f2 = RobotId {
                    team: p.team,
                    slot: RobotId::F2,
                };
                // behind the ball, facing the goal centre
                let (dx, dy) = (field::HALF_LENGTH - bx, -by);
                let n = (dx * dx + dy * dy).sqrt().max(1e-6);
                let (ux, uy) = (dx / n, dy / n);
                let j = self.jitter();
                self.place_robot_team_view(f2, bx - 0.2 * ux, by - 0.2 * uy, uy.atan2(ux), j);
            }
        }
    }

    /// A small seeded jitter of a placement (x, y in m, heading in rad).
    fn jitter(&mut self) -> (f32, f32, f32) {
        let jx = self.rng.random_range(-0.02..0.02);
        let jy = self.rng.random_range(-0.02..0.02);
        let jh = self.rng.random_range(-0.05..0.05);
        (jx, jy, jh)
    }

    /// Places a robot given in its own team's view (attacking +x), jittered by `j` in that view.
    fn place_robot_team_view(
        &mut self,
        id: RobotId,
        x: f32,
        y: f32,
        heading: f32,
        (jx, jy, jh): (f32, f32, f32),
    ) {
        let s = self.referee.attack_sign(id.team);
        let h = if s > 0.0 {
            heading
        } else {
            heading + std::f32::consts::PI
        };
        self.place_robot(id.index(), s * (x + jx), s * (y + jy), h + jh);
    }

    fn place_robot(&mut self, i: usize, x: f32, y: f32, heading: f32) {
        let pose = Pose::from_parts(
            Vector::new(x, y, robot::HALF_HEIGHT),
            Rotation::from_rotation_z(heading),
        );
        self.set_robot_pose(i, pose, Vector::ZERO, Vector::ZERO);
        let cooldowns = (self.act[i].kick_cooldown, self.act[i].jump_cooldown);
        self.act[i] = ActuatorState {
            kick_cooldown: cooldowns.0,
            jump_cooldown: cooldowns.1,
            ..ActuatorState::default()
        };
    }

    /// Puts robot `i`'s chassis at `pose` with the given velocities, its parts at rest with it.
    fn set_robot_pose(&mut self, i: usize, pose: Pose, linvel: Vector, angvel: Vector) {
        let body = &mut self.physics.bodies[self.robot_bodies[i]];
        body.set_position(pose, true);
        body.set_linvel(linvel, true);
        body.set_angvel(angvel, true);
        body.reset_forces(true);
        body.reset_torques(true);
        if let Some(parts) = self.parts.get(i) {
            let parts = *parts;
            jointed::place(&mut self.physics, &parts, pose, linvel, angvel);
        }
    }

    fn place_ball(&mut self, x: f32, y: f32) {
        let ball = &mut self.physics.bodies[self.ball_body];
        ball.set_position(Pose::from_translation(Vector::new(x, y, BALL_RADIUS)), true);
        ball.set_linvel(Vector::ZERO, true);
        ball.set_angvel(Vector::ZERO, true);
    }

    /// The pose and velocity of every body.
    pub fn field_state(&self) -> FieldState {
        let body_state = |h: RigidBodyHandle| BodyState::of(&self.physics.bodies[h]);
        let mut robots = [body_state(self.robot_bodies[0]); N_ROBOTS];
        for (i, r) in robots.iter_mut().enumerate() {
            *r = body_state(self.robot_bodies[i]);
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
        m.act = std::array::from_fn(|i| self.act[swap(i)]);
        m.commands = std::array::from_fn(|i| self.commands[swap(i)]);
        m.last_touch_frame = std::array::from_fn(|i| self.last_touch_frame[swap(i)]);
        m.referee = self.referee.mirrored();
        let (p, v) = self.ball_at_frame_end;
        m.ball_at_frame_end = (Vector::new(-p.x, -p.y, p.z), Vector::new(-v.x, -v.y, v.z));
        Ok(m)
    }

    /// The body of robot `i` (world index).
    pub fn robot_body(&self, i: usize) -> &RigidBody {
        &self.physics.bodies[self.robot_bodies[i]]
    }

    /// The ball's body.
    pub fn ball_body(&self) -> &RigidBody {
        &self.physics.bodies[self.ball_body]
    }

    /// Ball position and velocity at the end of the last frame's play, before a restart
    /// moved it (rewards are paid on this).
    pub fn ball_at_frame_end(&self) -> (Vector, Vector) {
        self.ball_at_frame_end
    }

    /// Game frame at which robot `i` last touched the ball.
    pub fn last_touch_frame(&self, i: usize) -> Option<u32> {
        self.last_touch_frame[i]
    }

    /// Does robot `i` possess the ball (docs/world.md, observations)?
    pub fn possesses(&self, i: usize) -> bool {
        let ball = self.ball_body();
        possesses(self.robot_body(i), ball.translation(), ball.linvel())
    }

    /// Actuator state of robot `i` (kick and jump cooldowns).
    pub fn actuators(&self, i: usize) -> &ActuatorState {
        &self.act[i]
    }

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
        if !bodies_ok || !colliders_ok || !parts_ok {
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

/// docs/world.md, observations: ball within 0.075 + r + 0.13·max(0.5, relative speed) of the robot, within ±45°
/// of its heading, and both on the floor (|Δz| < 0.01).
pub fn possesses(body: &RigidBody, ball_pos: Vector, ball_vel: Vector) -> bool {
    let p = body.translation();
    let d = Vector::new(ball_pos.x - p.x, ball_pos.y - p.y, 0.0);
    let rel = ball_vel - body.linvel();
    let rel_speed = Vector::new(rel.x, rel.y, 0.0).length();
    let reach = robot::HALF_SIZE + BALL_RADIUS + 0.13 * rel_speed.max(0.5);
    if d.length() > reach {
        return false;
    }
    let dz = (ball_pos.z - BALL_RADIUS) - (p.z - robot::HALF_HEIGHT);
    if dz.abs() >= 0.01 {
        return false;
    }
    let bearing = wrap_angle(d.y.atan2(d.x) - robot::heading(body.rotation()));
    bearing.abs() <= std::f32::consts::FRAC_PI_4
}

/// The text of a panic's payload (a `&str` or `String` message, as `panic!` makes).
pub fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}

/// An angle in (-π, π].
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let mut a = a % TAU;
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}
