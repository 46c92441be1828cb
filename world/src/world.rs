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
use super::legged;
use super::referee::{Call, FrameView, Placement, Referee, SetPiece};
use super::robot::{self, ActuatorState, RoleParams};

pub mod field_state;
mod snapshot;

/// Ball radius and mass (docs/world.md, field and robots).
pub const BALL_RADIUS: f32 = 0.05;
pub const BALL_MASS: f32 = 0.0184;
/// Linear damping of a jointed robot's chassis that is not upright (1/s).
pub const TOPPLED_DAMPING: f32 = 3.0;
/// Rolling resistance of the ball, as linear and angular damping.
const BALL_DAMPING: f32 = 0.4;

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
    /// The legged model's legs and gait, one entry a robot (empty for the wheeled models).
    #[serde(default)]
    legs: Vec<legged::Legs>,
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
        let mut legs = Vec::new();
        for i in 0..N_ROBOTS {
            let role = RobotId::from_index(i).role();
            let params = RoleParams::of(role);
            let z = robot::HALF_HEIGHT + reference_drop(cfg.robot_model);
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, z))
                .can_sleep(false);
            let collider = match cfg.robot_model {
                RobotModel::Simple => {
                    ColliderBuilder::cuboid(robot::HALF_SIZE, robot::HALF_SIZE, robot::HALF_HEIGHT)
                        .mass_properties(robot::mass_properties(&params))
                        .friction(0.0)
                        .friction_combine_rule(CoefficientCombineRule::Min)
                        .restitution(0.1)
                }
                RobotModel::Jointed => jointed::chassis_collider(&params, cfg.robot_version),
                RobotModel::Legged => legged::torso_collider(&legged::LegParams::of(role)),
            };
            let (b, c) = physics.insert(body, collider);
            robot_bodies[i] = b;
            robot_colliders[i] = c;
            if cfg.robot_model == RobotModel::Jointed {
                parts.push(jointed::build(&mut physics, b, cfg.robot_version));
            }
            if cfg.robot_model == RobotModel::Legged {
                legs.push(legged::build(&mut physics, b, role));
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
            legs,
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
        if let Some(legs) = self.legs.get(i) {
            legged::set_enabled(&mut self.physics, legs, enabled);
        }
    }

    /// One physics step; `touch_step[i]` becomes `step` for every robot touching the ball.
    fn physics_step(&mut self, touch_step: &mut [u32; N_ROBOTS], step: u32) {
        let dt = self.cfg.timing.physics_dt();
        let extend_steps = ((robot::KICK_EXTEND_S / dt).round() as u32).max(1);
        let ball_pos = self.physics.bodies[self.ball_body].translation();
        for i in 0..N_ROBOTS {
            if !self.physics.bodies[self.robot_bodies[i]].is_enabled() {
                continue;
            }
            let role = RobotId::from_index(i).role();
            let params = RoleParams::of(role);
            if let Some(legs) = self.legs.get_mut(i) {
                let torso = self.robot_bodies[i];
                if self.act[i].kick_extending == legged::kick_steps(dt) {
                    legged::start_kick(&self.physics, torso, legs, ball_pos);
                }
                let (cmd, act) = (&self.commands[i], &self.act[i]);
                legged::drive(&mut self.physics, torso, legs, role, cmd, act, dt);
                continue;
            }
            match self.parts.get(i) {
                None => {
                    let body = &mut self.physics.bodies[self.robot_bodies[i]];
                    robot::apply_drive(body, &self.commands[i], &params, &mut self.act[i], dt);
                }
                Some(parts) => {
                    let parts = *parts;
                    // touched only when it changes (a body borrowed mutably is re-examined by
                    // rapier's next step)
                    let body = &self.physics.bodies[self.robot_bodies[i]];
                    let damping = if robot::upright(body.rotation()) {
                        0.0
                    } else {
                        TOPPLED_DAMPING
                    };
                    if body.linear_damping() != damping {
                        self.physics.bodies[self.robot_bodies[i]].set_linear_damping(damping);
                    }
                    jointed::drive(
                        &mut self.physics,
                        self.robot_bodies[i],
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
        let simple = self.cfg.robot_model == RobotModel::Simple;
        let (drop, reach) = (
            reference_drop(self.cfg.robot_model),
            self.possession_reach(),
        );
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
                && possesses(body, bpos, bvel, drop, reach)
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
                .or_else(|| {
                    self.parts.iter().position(|p| {
                        p.kick_collider == other || p.proxies.is_some_and(|x| x.contains(&other))
                    })
                })
                .or_else(|| self.legs.iter().position(|l| l.colliders.contains(&other)));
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
    /// `pose` is the robot's reference point (a legged robot's torso stands `REFERENCE_DROP`
    /// above it, its legs in the standing pose).
    fn set_robot_pose(&mut self, i: usize, pose: Pose, linvel: Vector, angvel: Vector) {
        let drop = reference_drop(self.cfg.robot_model);
        let pose = Pose::from_parts(pose.translation + Vector::Z * drop, pose.rotation);
        if let Some(legs) = self.legs.get_mut(i) {
            let role = RobotId::from_index(i).role();
            legged::place(&mut self.physics, legs, role, pose, linvel, angvel);
        }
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

    /// The body of robot `i` (world index).
    pub fn robot_body(&self, i: usize) -> &RigidBody {
        &self.physics.bodies[self.robot_bodies[i]]
    }

    /// How far robot `i`'s kick and jump plates are out from their end stops (m); the jointed
    /// model only.
    pub fn plate_travel(&self, i: usize) -> Option<[f32; 2]> {
        let parts = self.parts.get(i)?;
        Some(jointed::plate_travel(
            &self.physics,
            parts,
            self.robot_bodies[i],
        ))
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
        let drop = reference_drop(self.cfg.robot_model);
        let (p, v) = (ball.translation(), ball.linvel());
        possesses(self.robot_body(i), p, v, drop, self.possession_reach())
    }

    /// How far in front of its centre a robot's body ends for possession (m): the wheeled
    /// chassis' half size; a legged robot's forwards' torso (the reach is the same for every
    /// robot of a world, so no role is favoured by the rule's geometry).
    fn possession_reach(&self) -> f32 {
        match self.cfg.robot_model {
            RobotModel::Legged => legged::LegParams::of(super::ids::Role::Forward).half_length,
            _ => robot::HALF_SIZE,
        }
    }

    /// The legged model's legs of robot `i`.
    pub fn legs(&self, i: usize) -> Option<&legged::Legs> {
        self.legs.get(i)
    }

    /// Robot `i`'s joint angles, joint speeds and feet on the floor (the legged model only).
    pub fn joint_state(
        &self,
        i: usize,
    ) -> Option<(
        [f32; legged::N_JOINTS],
        [f32; legged::N_JOINTS],
        [bool; legged::N_LEGS],
    )> {
        let legs = self.legs.get(i)?;
        let torso = self.robot_bodies[i];
        Some((
            legged::joint_angles(&self.physics, torso, legs),
            legged::joint_speeds(&self.physics, torso, legs),
            legged::foot_contacts(&self.physics, legs),
        ))
    }

    /// Actuator state of robot `i` (kick and jump cooldowns).
    pub fn actuators(&self, i: usize) -> &ActuatorState {
        &self.act[i]
    }
}

/// How far a model's robot body stands above its reference point (m): 0 for the wheeled
/// chassis, `legged::REFERENCE_DROP` for a legged torso.
pub fn reference_drop(model: RobotModel) -> f32 {
    match model {
        RobotModel::Legged => legged::REFERENCE_DROP,
        _ => 0.0,
    }
}

/// docs/world.md, observations: ball within 0.075 + r + 0.13·max(0.5, relative speed) of the robot, within ±45°
/// of its heading, and both on the floor (|Δz| < 0.01). `drop` is the body's height over its
/// reference point and `half` its front's distance from its centre (0 and 0.075 for the
/// wheeled models, `reference_drop`).
pub fn possesses(
    body: &RigidBody,
    ball_pos: Vector,
    ball_vel: Vector,
    drop: f32,
    half: f32,
) -> bool {
    let p = body.translation() - Vector::Z * drop;
    let d = Vector::new(ball_pos.x - p.x, ball_pos.y - p.y, 0.0);
    let rel = ball_vel - body.linvel();
    let rel_speed = Vector::new(rel.x, rel.y, 0.0).length();
    let reach = half + BALL_RADIUS + 0.13 * rel_speed.max(0.5);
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

pub use super::robot::wrap_angle;
