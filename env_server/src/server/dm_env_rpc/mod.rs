//! dm_env_rpc.v1 beside soccer.v1, on the same port and over the same matches: a world is a
//! one-world match, a joined connection drives one team, two connections (or one connection and
//! a soccer.v1 client) on one world play in lockstep as two soccer.v1 clients do. Settings,
//! specs, sequences and errors: docs/dm_env_rpc.md.

pub mod fmu_world;
pub mod specs;
pub mod tensor;

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use soccer_proto::convert::Order;
use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::google::rpc::Status as RpcStatus;
use soccer_proto::v1 as pb;
use tonic::{Request, Response, Status};

use dm::environment_request::Payload as Req;
use dm::environment_response::Payload as Resp;
use soccer_world::{KickoffGoalRule, RewardConfig, RuleSwitches, TeamId};

use super::error::ServerError;
use super::lockstep::{decide, on_match};
use super::matches::{drivers, team_name, world_config, Match, MatchOptions, Registry};
use specs::{ActionForm, View};

/// The dm_env_rpc.v1 service.
#[derive(Clone)]
pub struct DmEnvService {
    pub registry: Arc<Registry>,
    /// The FMUs this server may serve and their worlds (docs/fmi.md).
    pub fmus: Arc<fmu_world::FmuWorlds>,
}

type MatchArc = Arc<tokio::sync::Mutex<Match>>;

/// A connection's team in the world it joined.
struct Joined {
    world: String,
    arc: MatchArc,
    team: TeamId,
    token: String,
    form: ActionForm,
    /// Within a sequence (the last answer was RUNNING); else the next Step begins one.
    running: bool,
    /// The match's `epoch` the sequence began in.
    epoch: u64,
}

/// One stream: the world it joined, if any, and the owner credentials it holds.
struct Connection {
    registry: Arc<Registry>,
    joined: Option<Joined>,
    /// The owner tokens this connection holds, by world: the worlds it created, and those it
    /// presented the owner token for (JoinWorld's or ResetWorld's setting "owner_token").
    /// ResetWorld, Reset, DestroyWorld and a sequence's start after the game's end need it.
    owned: HashMap<String, String>,
    /// Requests about FMU worlds go there first (docs/fmi.md).
    fmu: fmu_world::FmuConnection,
}

fn status_of(e: ServerError) -> RpcStatus {
    let s: Status = e.into();
    RpcStatus {
        code: s.code() as i32,
        message: s.message().to_string(),
        details: Vec::new(),
    }
}

fn unknown_key(what: &str, key: &str, known: &str) -> ServerError {
    ServerError::InvalidArgument(format!("{what}: unknown setting {key:?} (known: {known})"))
}

const WORLD_SETTINGS: &str = "seed (required), frame_skip, half_frames, window_decisions, \
    deadline_ms, join_timeout_ms, home, away, robot_model, robot_version, rules.<rule>, \
    reward.<coefficient>";

fn driver(key: &str, t: &dm::Tensor) -> Result<i32, ServerError> {
    let d = match tensor::setting_str(key, t)? {
        "client" => pb::Driver::Client,
        "idle" => pb::Driver::Idle,
        "random" => pb::Driver::Random,
        "scripted" => pb::Driver::Scripted,
        "reference" => pb::Driver::Reference,
        other => {
            return Err(ServerError::InvalidArgument(format!(
                "setting {key:?}: {other:?}, one of \"client\", \"idle\", \"random\", \"scripted\", \"reference\" wanted"
            )))
        }
    };
    Ok(d as i32)
}

/// The CreateMatch a CreateWorld's settings ask for (one world; home a client, away the
/// scripted team unless set), so that both protocols validate a world the same way.
fn create_request(
    settings: &HashMap<String, dm::Tensor>,
) -> Result<pb::CreateMatchRequest, ServerError> {
    let mut req = pb::CreateMatchRequest {
        worlds: 1,
        home: pb::Driver::Client as i32,
        away: pb::Driver::Scripted as i32,
        ..Default::default()
    };
    let mut rules = pb::Rules::from(&RuleSwitches::default());
    let mut reward = pb::RewardCoefficients::from(&RewardConfig::default());
    let (mut any_rule, mut any_reward, mut seed) = (false, false, None);
    // sorted: the first bad key named is the same every time
    let mut keys: Vec<&String> = settings.keys().collect();
    keys.sort();
    for key in keys {
        let t = &settings[key];
        let k = key.as_str();
        match k {
            "seed" => seed = Some(tensor::setting_u64(k, t)?),
            "frame_skip" => req.frame_skip = tensor::setting_positive_u32(k, t)?,
            "half_frames" => req.half_frames = tensor::setting_positive_u32(k, t)?,
            "window_decisions" => req.window_decisions = tensor::setting_positive_u32(k, t)?,
            "deadline_ms" => req.deadline_ms = tensor::setting_positive_u32(k, t)?,
            "join_timeout_ms" => req.join_timeout_ms = tensor::setting_positive_u32(k, t)?,
            "home" => req.home = driver(k, t)?,
            "away" => req.away = driver(k, t)?,
            "robot_model" => {
                let name = tensor::setting_str(k, t)?;
                let m = soccer_world::RobotModel::from_name(name).ok_or_else(|| {
                    ServerError::InvalidArgument(format!(
                        "setting {k:?}: {name:?}, one of \"jointed\", \"simple\", \"legged\" wanted"
                    ))
                })?;
                req.robot_model = pb::RobotModel::from(m) as i32;
            }
            "robot_version" => {
                let name = tensor::setting_str(k, t)?;
                let v = soccer_world::RobotVersion::from_name(name).ok_or_else(|| {
                    ServerError::InvalidArgument(format!(
                        "setting {k:?}: {name:?}, one of \"v1\", \"v2\" wanted"
                    ))
                })?;
                req.robot_version = pb::RobotVersion::from(v) as i32;
            }
            "rules.no_goal_from_kickoff" => {
                // a form's name, or a bool (true: indirect, as the rule read before it had forms)
                let form = match tensor::setting_bool(k, t) {
                    Ok(true) => KickoffGoalRule::Indirect,
                    Ok(false) => KickoffGoalRule::Off,
                    Err(_) => {
                        let name = tensor::setting_str(k, t)?;
                        KickoffGoalRule::from_name(name).ok_or_else(|| {
                            ServerError::InvalidArgument(format!(
                                "setting {k:?}: {name:?}, one of \"off\", \"direct\", \"indirect\" wanted"
                            ))
                        })?
                    }
                };
                any_rule = true;
                rules.no_goal_from_kickoff = pb::KickoffGoalRule::from(form) as i32;
            }
            _ => {
                if let Some(rule) = k.strip_prefix("rules.") {
                    let v = tensor::setting_bool(k, t)?;
                    any_rule = true;
                    let slot = match rule {
                        "kickoff" => &mut rules.kickoff,
                        "deadlock" => &mut rules.deadlock,
                        "out_of_play" => &mut rules.out_of_play,
                        "penalty_area_crowding" => &mut rules.penalty_area_crowding,
                        "reposition" => &mut rules.reposition,
                        "foul_zone" => &mut rules.foul_zone,
                        "no_kick_in_opponent_penalty_area" => {
                            &mut rules.no_kick_in_opponent_penalty_area
                        }
                        "halves" => &mut rules.halves,
                        _ => return Err(unknown_key("CreateWorld", k, WORLD_SETTINGS)),
                    };
                    *slot = v;
                } else if let Some(coef) = k.strip_prefix("reward.") {
                    let v = tensor::setting_f32(k, t)?;
                    any_reward = true;
                    let slot = match coef {
                        "target" => &mut reward.target,
                        "bearing" => &mut reward.bearing,
                        "approach" => &mut reward.approach,
                        "bonus" => &mut reward.bonus,
                        "team_ball_goal" => &mut reward.team_ball_goal,
                        "team_ball_speed" => &mut reward.team_ball_speed,
                        "score" => &mut reward.score,
                        "concede" => &mut reward.concede,
                        _ => return Err(unknown_key("CreateWorld", k, WORLD_SETTINGS)),
                    };
                    *slot = v;
                } else {
                    return Err(unknown_key("CreateWorld", k, WORLD_SETTINGS));
                }
            }
        }
    }
    req.seed = seed.ok_or_else(|| {
        ServerError::InvalidArgument(
            "CreateWorld: the setting \"seed\" is required (every world is seeded)".into(),
        )
    })?;
    if any_rule {
        req.rules = Some(rules);
    }
    if any_reward {
        req.reward = Some(reward);
    }
    Ok(req)
}

fn empty_settings(what: &str, settings: &HashMap<String, dm::Tensor>) -> Result<(), ServerError> {
    match settings.keys().min() {
        Some(k) => Err(unknown_key(what, k, "none")),
        None => Ok(()),
    }
}

/// The state a Step answers with after a decision: TERMINATED at the game's end, INTERRUPTED
/// when the window was cut (its decision limit, a goal, half time), else RUNNING.
fn state_after(step: Option<&soccer_world::EnvStep>) -> dm::EnvironmentStateType {
    match step {
        None => dm::EnvironmentStateType::Terminated,
        Some(s) if s.terminated => dm::EnvironmentStateType::Terminated,
        Some(s) if s.truncated => dm::EnvironmentStateType::Interrupted,
        Some(_) => dm::EnvironmentStateType::Running,
    }
}

/// `team`'s observations of the world now, outside a decision.
fn observe_now(m: &Match, team: TeamId, uids: &[u64]) -> HashMap<u64, dm::Tensor> {
    let Some(env) = m.envs.first() else {
        return HashMap::new();
    };
    let teams = env.observe();
    specs::observations(
        uids,
        &View {
            team: &teams[team.index()],
            frame: env.world().referee().frame,
            game_over: env.game_over(),
            late: m.late[team.index()],
        },
    )
}

impl Connection {
    /// The owner token this connection holds for `world` (empty: none, refused by
    /// `Match::check_owner`).
    fn owner_of(&self, world: &str) -> String {
        self.owned.get(world).cloned().unwrap_or_default()
    }

    fn joined(&mut self) -> Result<&mut Joined, ServerError> {
        self.joined.as_mut().ok_or_else(|| {
            ServerError::FailedPrecondition("this connection has not joined a world".into())
        })
    }

    async fn handle(&mut self, req: Req) -> Result<Resp, ServerError> {
        let req = match self.fmu.route(req, self.joined.is_some()).await {
            fmu_world::Routed::Done(r) => return r,
            fmu_world::Routed::Native(req) => req,
        };
        match req {
            Req::CreateWorld(r) => self.create_world(r).await.map(Resp::CreateWorld),
            Req::JoinWorld(r) => self.join_world(r).await.map(Resp::JoinWorld),
            Req::Step(r) => self.step(r).await.map(Resp::Step),
            Req::Reset(r) => self.reset(r).await.map(Resp::Reset),
            Req::ResetWorld(r) => self.reset_world(r).await.map(Resp::ResetWorld),
            Req::LeaveWorld(_) => {
                self.leave().await;
                Ok(Resp::LeaveWorld(dm::LeaveWorldResponse {}))
            }
            Req::DestroyWorld(r) => self.destroy_world(r).await.map(Resp::DestroyWorld),
            Req::Extension(any) => Err(ServerError::Unimplemented(format!(
                "no dm_env_rpc extension is served (asked: {:?})",
                any.type_url
            ))),
        }
    }

    async fn create_world(
        &mut self,
        r: dm::CreateWorldRequest,
    ) -> Result<dm::CreateWorldResponse, ServerError> {
        let req = create_request(&r.settings)?;
        let cfg = world_config(&req)?;
        let drivers = drivers(&req)?;
        let ms = |v: u32| (v > 0).then(|| Duration::from_millis(v as u64));
        let opts = MatchOptions {
            seed: req.seed,
            drivers,
            global_state: true,
            deadline: ms(req.deadline_ms),
            join_timeout: ms(req.join_timeout_ms),
            open: true,
            record: false,
        };
        let registry = self.registry.clone();
        let made = tokio::task::spawn_blocking(move || registry.create(cfg, 1, opts))
            .await
            .map_err(|e| ServerError::Internal(format!("CreateWorld: {e}")))??;
        tracing::info!(match_id = %made.id, ?drivers, "world created over dm_env_rpc");
        // the creating connection holds the world's owner credential
        self.owned.insert(made.id.clone(), made.owner);
        Ok(dm::CreateWorldResponse {
            world_name: made.id,
        })
    }

    async fn join_world(
        &mut self,
        r: dm::JoinWorldRequest,
    ) -> Result<dm::JoinWorldResponse, ServerError> {
        if self.fmu.joined() {
            return Err(ServerError::FailedPrecondition(
                "this connection has joined an FMU world already: one world a connection (leave it first)".into(),
            ));
        }
        if let Some(j) = &self.joined {
            return Err(ServerError::FailedPrecondition(format!(
                "this connection has joined world {:?} already: one world a connection (leave it first)",
                j.world
            )));
        }
        let (mut team, mut token, mut form) = (None, None, ActionForm::Discrete);
        let mut owner: Option<String> = None;
        let mut keys: Vec<&String> = r.settings.keys().collect();
        keys.sort();
        for key in keys {
            let t = &r.settings[key];
            match key.as_str() {
                "team" => {
                    team = Some(match tensor::setting_str(key, t)? {
                        "home" => TeamId::Home,
                        "away" => TeamId::Away,
                        other => {
                            return Err(ServerError::InvalidArgument(format!(
                                "setting \"team\": {other:?}, \"home\" or \"away\" wanted"
                            )))
                        }
                    })
                }
                "token" => token = Some(tensor::setting_str(key, t)?.to_string()),
                "owner_token" => owner = Some(tensor::setting_str(key, t)?.to_string()),
                "actions" => form = ActionForm::parse(tensor::setting_str(key, t)?)?,
                k => {
                    return Err(unknown_key(
                        "JoinWorld",
                        k,
                        "team, token, owner_token, actions",
                    ))
                }
            }
        }
        let arc = self.registry.get(&r.world_name)?;
        let world = r.world_name.clone();
        let presented = owner.clone();
        let (team, token, epoch) = on_match(&arc, move |m| {
            if let Some(o) = &presented {
                m.check_owner(o, "JoinWorld with setting \"owner_token\"")?;
            }
            if m.envs.len() != 1 {
                return Err(ServerError::FailedPrecondition(format!(
                    "match {} has {} worlds; dm_env_rpc joins one-world matches",
                    m.id,
                    m.envs.len()
                )));
            }
            let team = match (&token, team) {
                (Some(tok), want) => {
                    let t = m.team_of(tok)?;
                    if want.is_some_and(|w| w != t) {
                        return Err(ServerError::PermissionDenied(format!(
                            "the token drives the {} team, setting \"team\" says {}: a team's \
                             token joins its own team only",
                            team_name(t),
                            team_name(want.unwrap_or(t))
                        )));
                    }
                    t
                }
                (None, _) if !m.open => {
                    return Err(ServerError::PermissionDenied(format!(
                        "match {} was created over soccer.v1: join it with setting \"token\" \
                         (its team's token from CreateMatch)",
                        m.id
                    )))
                }
                (None, want) => want.unwrap_or(TeamId::Home),
            };
            m.seat(team)?;
            let token = m.token_of(team).unwrap_or_default().to_string();
            Ok((team, token, m.epoch))
        })
        .await?;
        tracing::info!(match_id = %world, team = team_name(team), "dm_env_rpc connection joined");
        if let Some(o) = owner {
            self.owned.insert(world.clone(), o);
        }
        self.joined = Some(Joined {
            world,
            arc,
            team,
            token,
            form,
            running: false,
            epoch,
        });
        Ok(dm::JoinWorldResponse {
            specs: Some(specs::specs(form)),
        })
    }

    async fn step(&mut self, r: dm::StepRequest) -> Result<dm::StepResponse, ServerError> {
        let uids = specs::requested(&r.requested_observations)?;
        let world = self.joined()?.world.clone();
        let owner = self.owner_of(&world);
        let j = self.joined()?;
        let (team, arc) = (j.team, j.arc.clone());
        if !j.running {
            // a new sequence: the actions are not looked at; a game that is over (or a match
            // never started) starts anew when this connection holds the owner credential, one
            // that goes on is joined where it stands
            let (state, observations, epoch) = on_match(&arc, move |m| {
                if !m.started() || m.envs.iter().any(|e| e.game_over()) {
                    if !m.is_owner(&owner) {
                        return Err(ServerError::FailedPrecondition(format!(
                            "match {}: {}; only its owner starts a new one",
                            m.id,
                            if m.started() {
                                "the game is over"
                            } else {
                                "the match waits for its owner's Reset"
                            }
                        )));
                    }
                    m.reset(&[])?;
                }
                let obs = observe_now(m, team, &uids);
                Ok((dm::EnvironmentStateType::Running, obs, m.epoch))
            })
            .await?;
            let j = self.joined()?;
            j.running = state == dm::EnvironmentStateType::Running;
            j.epoch = epoch;
            return Ok(dm::StepResponse {
                state: state as i32,
                observations,
            });
        }
        let order = specs::order(j.form, &r.actions)?;
        let (token, epoch) = (j.token.clone(), j.epoch);
        let observed = uids.clone();
        let submit = move |m: &mut Match| {
            if m.epoch != epoch {
                // the world was reset under this sequence (Reset, ResetWorld, Restore): its
                // end, and these actions are not played
                let obs = observe_now(m, team, &observed);
                return Ok(Err((dm::EnvironmentStateType::Interrupted, obs)));
            }
            let t = m.team_of(&token)?;
            let cmds = m.validate(t, &[Order::Actions(order)])?;
            Ok(Ok((t, m.submit(t, cmds))))
        };
        let answer = move |m: &Match, t: TeamId| {
            let last = m
                .last()
                .ok_or_else(|| ServerError::Internal("no decision result".into()))?;
            let step = last.first().and_then(Option::as_ref);
            let state = state_after(step);
            let observations = match step {
                Some(s) => {
                    let env = &m.envs[0];
                    specs::observations(
                        &uids,
                        &View {
                            team: &s.teams[t.index()],
                            frame: env.world().referee().frame,
                            game_over: env.game_over(),
                            late: m.late[t.index()],
                        },
                    )
                }
                None => observe_now(m, t, &uids),
            };
            Ok((state, observations))
        };
        let (state, observations) = decide(&arc, submit, answer).await?;
        let j = self.joined()?;
        j.running = state == dm::EnvironmentStateType::Running;
        Ok(dm::StepResponse {
            state: state as i32,
            observations,
        })
    }

    async fn reset(&mut self, r: dm::ResetRequest) -> Result<dm::ResetResponse, ServerError> {
        empty_settings("Reset", &r.settings)?;
        let world = self.joined()?.world.clone();
        let owner = self.owner_of(&world);
        let j = self.joined()?;
        let arc = j.arc.clone();
        let epoch = on_match(&arc, move |m| {
            m.check_owner(&owner, "Reset")?;
            m.reset(&[])?;
            Ok(m.epoch)
        })
        .await?;
        let j = self.joined()?;
        j.running = false;
        j.epoch = epoch;
        Ok(dm::ResetResponse {
            specs: Some(specs::specs(j.form)),
        })
    }

    async fn reset_world(
        &mut self,
        r: dm::ResetWorldRequest,
    ) -> Result<dm::ResetWorldResponse, ServerError> {
        // one setting: the owner token of a world this connection did not create
        let presented = match r.settings.get("owner_token") {
            Some(t) => Some(tensor::setting_str("owner_token", t)?.to_string()),
            None => None,
        };
        let rest: HashMap<String, dm::Tensor> = r
            .settings
            .iter()
            .filter(|(k, _)| k.as_str() != "owner_token")
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        empty_settings("ResetWorld", &rest)?;
        let owner = presented
            .clone()
            .unwrap_or_else(|| self.owner_of(&r.world_name));
        let arc = self.registry.get(&r.world_name)?;
        let epoch = on_match(&arc, move |m| {
            m.check_owner(&owner, "ResetWorld")?;
            m.reset(&[])?;
            Ok(m.epoch)
        })
        .await?;
        if let Some(o) = presented {
            self.owned.insert(r.world_name.clone(), o);
        }
        // the caller's own sequence simply begins anew (no INTERRUPTED for it)
        if let Some(j) = self.joined.as_mut().filter(|j| j.world == r.world_name) {
            j.running = false;
            j.epoch = epoch;
        }
        Ok(dm::ResetWorldResponse {})
    }

    async fn destroy_world(
        &mut self,
        r: dm::DestroyWorldRequest,
    ) -> Result<dm::DestroyWorldResponse, ServerError> {
        let arc = self.registry.get(&r.world_name)?;
        {
            let mut m = arc.lock().await;
            // the owner's credential first: a seated guest is refused as any guest is
            m.check_owner(&self.owner_of(&r.world_name), "DestroyWorld")?;
            if self
                .joined
                .as_ref()
                .is_some_and(|j| j.world == r.world_name)
            {
                return Err(ServerError::FailedPrecondition(format!(
                    "this connection has joined world {:?}: leave it before destroying it",
                    r.world_name
                )));
            }
            m.close();
        }
        self.registry.remove(&r.world_name);
        self.owned.remove(&r.world_name);
        tracing::info!(match_id = %r.world_name, "world destroyed over dm_env_rpc");
        Ok(dm::DestroyWorldResponse {})
    }

    /// Leaves the joined world, if any: its team's seat is free again.
    async fn leave(&mut self) {
        if let Some(j) = self.joined.take() {
            j.arc.lock().await.unseat(j.team);
            tracing::info!(match_id = %j.world, team = team_name(j.team), "dm_env_rpc connection left");
        }
    }
}

#[tonic::async_trait]
impl dm::environment_server::Environment for DmEnvService {
    type ProcessStream = std::pin::Pin<
        Box<
            dyn tokio_stream::Stream<Item = Result<dm::EnvironmentResponse, Status>>
                + Send
                + 'static,
        >,
    >;

    async fn process(
        &self,
        req: Request<tonic::Streaming<dm::EnvironmentRequest>>,
    ) -> Result<Response<Self::ProcessStream>, Status> {
        let mut inbound = req.into_inner();
        let mut conn = Connection {
            registry: self.registry.clone(),
            joined: None,
            owned: HashMap::new(),
            fmu: fmu_world::FmuConnection::new(self.fmus.clone()),
        };
        // requests in order, one at a time; the next is read while this one's answer travels.
        // A refused request is answered with its status in the stream, which goes on.
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        let stopping = self.registry.stopping();
        tokio::spawn(async move {
            tokio::pin!(stopping);
            loop {
                let next = tokio::select! {
                    m = inbound.message() => m,
                    // the server shuts down: the stream ends
                    _ = &mut stopping => break,
                };
                let payload = match next {
                    Ok(Some(r)) => match r.payload {
                        Some(p) => conn
                            .handle(p)
                            .await
                            .unwrap_or_else(|e| Resp::Error(status_of(e))),
                        None => Resp::Error(status_of(ServerError::InvalidArgument(
                            "an EnvironmentRequest without a payload".into(),
                        ))),
                    },
                    // the client went away or closed its side: nothing more to answer
                    Ok(None) | Err(_) => break,
                };
                let resp = dm::EnvironmentResponse {
                    payload: Some(payload),
                };
                if tx.send(Ok(resp)).await.is_err() {
                    break;
                }
            }
            conn.leave().await;
        });
        Ok(Response::new(Box::pin(
            tokio_stream::wrappers::ReceiverStream::new(rx),
        )))
    }
}
