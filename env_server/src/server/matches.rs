//! Matches: their worlds, drivers and tokens, lockstep between two client-driven teams with a
//! deadline, built-in opponents, limits and idle reaping.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tokio::sync::{watch, Mutex};

use soccer_proto::convert::{self, Driver, Order};
use soccer_proto::v1 as pb;
use soccer_world::{
    derive_seed, BuiltIn, Command, EnvStep, RecordedFrame, SoccerEnv, TeamId, WorldConfig,
    ROBOTS_PER_TEAM,
};

use super::error::ServerError;
use super::seal::{SnapshotKey, TAG_BYTES};

/// Server-wide limits.
#[derive(Debug, Clone)]
pub struct Limits {
    pub max_matches: usize,
    pub max_worlds: usize,
    pub idle_timeout: Duration,
    pub default_deadline: Duration,
    /// How long a decision waits for a client team that has not sent its first Step yet.
    pub default_join_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_matches: 64,
            max_worlds: 256,
            idle_timeout: Duration::from_secs(600),
            default_deadline: Duration::from_millis(1000),
            default_join_timeout: Duration::from_secs(60),
        }
    }
}

/// What one client team plays in one world on the next decision, checked: its commands, or a
/// built-in team's, computed from the world when the decision is played (`TeamActions.driver`).
#[derive(Debug, Clone, Copy)]
pub enum Play {
    Commands([Command; ROBOTS_PER_TEAM]),
    BuiltIn(BuiltIn),
}

/// One client team's plays for every world of its match.
pub type TeamPlays = Vec<Play>;

/// One match.
pub struct Match {
    pub id: String,
    tokens: [Option<String>; 2],
    /// The owner credential: what the creator of the match holds (CreateMatch's
    /// `owner_token`); Reset, Snapshot, Restore and CloseMatch need it (docs/server.md,
    /// credentials). A team's token only joins, observes and acts for its own team.
    owner: String,
    pub(super) drivers: [Driver; 2],
    pub envs: Vec<SoccerEnv>,
    pub global_state: bool,
    /// Every world keeps its game's frames for Recording.
    record: bool,
    started: bool,
    pub(super) pending: [Option<TeamPlays>; 2],
    pub(super) generation: u64,
    pub(super) last: Option<Arc<Vec<Option<EnvStep>>>>,
    pub late: [u64; 2],
    /// Milliseconds the other client team waited for each team's orders (`slow_ms`).
    pub slow_ms: [u64; 2],
    pub(super) rng: ChaCha8Rng,
    pub last_used: Instant,
    pub deadline: Duration,
    pub join_timeout: Duration,
    /// Teams that have sent a Step: until then the other team waits up to `join_timeout`.
    pub(super) joined: [bool; 2],
    /// Closed (CloseMatch or reaped): a Step waiting in lockstep returns NOT_FOUND at once.
    pub closed: bool,
    /// Why the match failed (a panic while it ran): every later call says so.
    pub failed: Option<String>,
    /// What a snapshot of this match is bound to: seed, world count and world config.
    binding: Vec<u8>,
    /// Test hook: the first decision panics (`ServerConfig::panic_on_seed`).
    pub(super) panic_on_step: bool,
    pub(super) tx: watch::Sender<u64>,
    /// Created over dm_env_rpc (CreateWorld): a connection joins a team by naming it, without
    /// its token (docs/dm_env_rpc.md); the creating connection holds the owner credential.
    pub open: bool,
    /// Counts the starts of new games (Reset, ResetWorld, Restore): a dm_env_rpc connection
    /// whose sequence began in an older one is told INTERRUPTED.
    pub epoch: u64,
    /// Teams a dm_env_rpc connection has joined (one connection a team).
    seated: [bool; 2],
}

/// How a match is played, besides its worlds.
#[derive(Debug, Clone, Copy)]
pub struct MatchOptions {
    pub seed: u64,
    pub drivers: [Driver; 2],
    pub global_state: bool,
    pub deadline: Option<Duration>,
    pub join_timeout: Option<Duration>,
    /// Created over dm_env_rpc (`Match::open`).
    pub open: bool,
    /// Keep every world's frames for Recording.
    pub record: bool,
}

/// The longest game a recording match may have, in frames (two hours: ~20 MB a world).
pub const MAX_RECORDED_FRAMES: u32 = 144_000;

/// The world configuration a CreateMatch (or a dm_env_rpc CreateWorld) asks for, validated.
pub fn world_config(req: &pb::CreateMatchRequest) -> Result<WorldConfig, ServerError> {
    let bad = |e: &dyn std::fmt::Display| ServerError::InvalidArgument(format!("CreateMatch: {e}"));
    let cfg = convert::world_config(req).map_err(|e| bad(&e))?;
    cfg.validate().map_err(|e| bad(&e))?;
    Ok(cfg)
}

/// The home and away drivers a CreateMatch (or a CreateWorld) names.
pub fn drivers(req: &pb::CreateMatchRequest) -> Result<[Driver; 2], ServerError> {
    Ok([Driver::try_from(req.home)?, Driver::try_from(req.away)?])
}

/// What a Snapshot holds besides the worlds.
#[derive(Serialize, Deserialize)]
struct MatchState {
    worlds: Vec<Vec<u8>>,
    started: bool,
    late: [u64; 2],
    rng: ChaCha8Rng,
}

const SNAPSHOT_MAGIC: &[u8; 8] = b"SOCCERM\0";
/// 2: sealed with a MAC (`seal`).
const SNAPSHOT_VERSION: u32 = 2;

/// "home" or "away".
pub fn team_name(t: TeamId) -> &'static str {
    match t {
        TeamId::Home => "home",
        TeamId::Away => "away",
    }
}

fn new_token(rng: &mut impl Rng) -> String {
    format!("{:016x}{:016x}", rng.random::<u64>(), rng.random::<u64>())
}

impl Match {
    /// Which team a token drives.
    pub fn team_of(&self, token: &str) -> Result<TeamId, ServerError> {
        for t in TeamId::BOTH {
            if let Some(tok) = &self.tokens[t.index()] {
                if !token.is_empty() && tok == token {
                    return Ok(t);
                }
            }
        }
        Err(ServerError::PermissionDenied(format!(
            "match {}: the token does not drive a team of this match",
            self.id
        )))
    }

    /// Refuses a call that changes the match as a whole (Reset, Snapshot, Restore, CloseMatch,
    /// ResetWorld, DestroyWorld) unless it carries the owner credential: PERMISSION_DENIED,
    /// nothing changed. A team's token is refused too (a seated team cannot rewind, void or
    /// read back the match it plays in).
    pub fn check_owner(&self, token: &str, call: &str) -> Result<(), ServerError> {
        if !token.is_empty() && token == self.owner {
            return Ok(());
        }
        let whose = if self.team_of(token).is_ok() {
            "a team's token, which only joins, observes and acts for its own team"
        } else {
            "not this match's owner token"
        };
        Err(ServerError::PermissionDenied(format!(
            "match {}: {call} needs the owner token (what CreateMatch answered the match's \
             creator); the credential sent is {whose}",
            self.id
        )))
    }

    /// Whether `token` is the match's owner credential.
    pub fn is_owner(&self, token: &str) -> bool {
        !token.is_empty() && token == self.owner
    }

    /// Whose view a read-only call (Observe, Recording) answers with: the team of a team
    /// token, or the home team's for the owner's.
    pub fn viewer_of(&self, token: &str) -> Result<TeamId, ServerError> {
        if self.is_owner(token) {
            return Ok(TeamId::Home);
        }
        self.team_of(token)
    }

    /// Refuses every call on a match that failed.
    pub fn check_failed(&self) -> Result<(), ServerError> {
        match &self.failed {
            Some(why) => Err(ServerError::FailedPrecondition(format!(
                "match {} failed ({why}); close it and create a new one",
                self.id
            ))),
            None => Ok(()),
        }
    }

    /// Whether the first Reset has started the match's games.
    pub fn started(&self) -> bool {
        self.started
    }

    /// The token of a client-driven team (what a dm_env_rpc connection of that team plays
    /// with); none for a built-in team.
    pub fn token_of(&self, team: TeamId) -> Option<&str> {
        self.tokens[team.index()].as_deref()
    }

    /// Seats a dm_env_rpc connection on `team`; refused when the team is built-in or another
    /// connection holds it.
    pub fn seat(&mut self, team: TeamId) -> Result<(), ServerError> {
        if self.tokens[team.index()].is_none() {
            return Err(ServerError::FailedPrecondition(format!(
                "match {}: the {} team is driven by the server, not a client",
                self.id,
                team_name(team)
            )));
        }
        if self.seated[team.index()] {
            return Err(ServerError::FailedPrecondition(format!(
                "match {}: another dm_env_rpc connection has joined the {} team",
                self.id,
                team_name(team)
            )));
        }
        self.seated[team.index()] = true;
        Ok(())
    }

    /// Frees `team`'s seat (LeaveWorld, or its connection ended).
    pub fn unseat(&mut self, team: TeamId) {
        self.seated[team.index()] = false;
    }

    fn check_started(&self) -> Result<(), ServerError> {
        if !self.started {
            return Err(ServerError::FailedPrecondition(format!(
                "match {}: call Reset before Step",
                self.id
            )));
        }
        Ok(())
    }

    /// Starts new games in `worlds` (every world when empty); the first Reset starts the games
    /// the match was created with. Each world's next game is seeded as in process. Orders a
    /// team has sent for the next decision stay pending.
    pub fn reset(&mut self, worlds: &[u32]) -> Result<(), ServerError> {
        if let Some(w) = worlds.iter().find(|w| **w as usize >= self.envs.len()) {
            return Err(ServerError::InvalidArgument(format!(
                "match {}: Reset of world {w}, the match has {}",
                self.id,
                self.envs.len()
            )));
        }
        // the first Reset starts every world's first game, made with the match
        let every = worlds.is_empty() || !self.started;
        for (i, e) in self.envs.iter_mut().enumerate() {
            if !every && !worlds.contains(&(i as u32)) {
                continue;
            }
            if self.started {
                e.reset()?;
            }
            // a recording holds one game: from this reset on
            if self.record {
                e.record();
            }
        }
        self.started = true;
        self.epoch += 1;
        // orders already sent stay pending: a team waiting in lockstep while the other resets
        // some worlds plays them in the next decision
        self.last = None;
        self.last_used = Instant::now();
        Ok(())
    }

    /// Every frame of world `world`'s game since its last Reset or Restore.
    pub fn recording(&self, world: u32) -> Result<Vec<RecordedFrame>, ServerError> {
        if !self.record {
            return Err(ServerError::FailedPrecondition(format!(
                "match {}: Recording of a match created without record",
                self.id
            )));
        }
        let e = self.envs.get(world as usize).ok_or_else(|| {
            ServerError::InvalidArgument(format!(
                "match {}: Recording of world {world}, the match has {}",
                self.id,
                self.envs.len()
            ))
        })?;
        Ok(e.recorded().to_vec())
    }

    /// Validates one team's orders for every world.
    pub fn validate(&self, team: TeamId, orders: &[Order]) -> Result<TeamPlays, ServerError> {
        self.check_started()?;
        if orders.len() != self.envs.len() {
            return Err(ServerError::InvalidArgument(format!(
                "match {}: expected actions for {} worlds, got {}",
                self.id,
                self.envs.len(),
                orders.len()
            )));
        }
        orders
            .iter()
            .enumerate()
            .map(|(w, o)| match o {
                Order::Actions(a) => a
                    .to_commands(team)
                    .map(Play::Commands)
                    .map_err(|e| ServerError::InvalidArgument(format!("world {w}: {e}"))),
                Order::BuiltIn(b) => Ok(Play::BuiltIn(*b)),
            })
            .collect()
    }

    /// Marks the match closed and wakes every Step waiting on it.
    pub fn close(&mut self) {
        self.closed = true;
        self.tx.send_replace(u64::MAX);
    }

    /// Opaque, versioned bytes of the match, sealed with `key` for this match's seed, world
    /// count and config.
    pub fn snapshot(&self, key: &SnapshotKey) -> Result<Vec<u8>, ServerError> {
        let st = MatchState {
            worlds: self.envs.iter().map(|e| e.snapshot()).collect(),
            started: self.started,
            late: self.late,
            rng: self.rng.clone(),
        };
        let mut out = SNAPSHOT_MAGIC.to_vec();
        out.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        out.extend(
            bincode::serialize(&st).map_err(|e| ServerError::Internal(format!("snapshot: {e}")))?,
        );
        let tag = key.tag(&self.binding, &out);
        out.extend_from_slice(&tag);
        Ok(out)
    }

    /// Replaces the match's state by a snapshot's. Bytes whose MAC does not verify (made by a
    /// server of another key, for a match of another seed, world count or config, or altered)
    /// are refused before anything is decoded; decoded worlds are validated before use.
    pub fn restore(&mut self, bytes: &[u8], key: &SnapshotKey) -> Result<(), ServerError> {
        let bad = |m: String| ServerError::InvalidArgument(format!("Restore: {m}"));
        if bytes.len() < 12 + TAG_BYTES || &bytes[..8] != SNAPSHOT_MAGIC {
            return Err(bad("not a soccer.v1 match snapshot".into()));
        }
        let v = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if v != SNAPSHOT_VERSION {
            return Err(bad(format!(
                "snapshot version {v}, this server reads {SNAPSHOT_VERSION}"
            )));
        }
        let (body, tag) = bytes.split_at(bytes.len() - TAG_BYTES);
        if !key.verify(&self.binding, body, tag) {
            return Err(bad(
                "the snapshot's MAC does not verify: it was made by a server with another \
                 snapshot key, for a match of another seed, world count or config, or altered"
                    .into(),
            ));
        }
        let st: MatchState =
            bincode::deserialize(&body[12..]).map_err(|e| bad(format!("corrupt snapshot: {e}")))?;
        if st.worlds.len() != self.envs.len() {
            return Err(bad(format!(
                "the snapshot has {} worlds, this match {}",
                st.worlds.len(),
                self.envs.len()
            )));
        }
        let envs = st
            .worlds
            .iter()
            .map(|w| SoccerEnv::restore(w))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| bad(e.to_string()))?;
        self.envs = envs;
        if self.record {
            // the recording goes on from the restored frame
            for e in self.envs.iter_mut() {
                e.record();
            }
        }
        self.started = st.started;
        self.late = st.late;
        self.rng = st.rng;
        self.pending = [None, None];
        self.last = None;
        self.epoch += 1;
        Ok(())
    }
}

/// What creating a match gives its creator.
#[derive(Debug, Clone)]
pub struct Created {
    pub id: String,
    /// The join tokens of the client-driven teams (none for a built-in team).
    pub tokens: [Option<String>; 2],
    /// The owner credential (`Match::check_owner`).
    pub owner: String,
}

/// All matches of a server.
pub struct Registry {
    pub limits: Limits,
    /// What snapshots are sealed with.
    pub key: SnapshotKey,
    /// Test hook: a match created with this seed panics in its first decision.
    pub panic_on_seed: Option<u64>,
    matches: std::sync::Mutex<HashMap<String, Arc<Mutex<Match>>>>,
    counter: std::sync::atomic::AtomicU64,
    /// Set when the server shuts down: open streams (Play, dm_env_rpc's Process) end, so that
    /// a graceful shutdown does not wait on a client that never hangs up.
    stopping: watch::Sender<bool>,
}

impl Registry {
    pub fn new(limits: Limits, key: SnapshotKey) -> Registry {
        Registry {
            limits,
            key,
            panic_on_seed: None,
            matches: std::sync::Mutex::new(HashMap::new()),
            counter: std::sync::atomic::AtomicU64::new(0),
            stopping: watch::channel(false).0,
        }
    }

    /// Ends every open stream (the server is shutting down).
    pub fn stop_streams(&self) {
        self.stopping.send_replace(true);
    }

    /// Resolves once the server is shutting down.
    pub fn stopping(&self) -> impl std::future::Future<Output = ()> + Send + 'static {
        let mut rx = self.stopping.subscribe();
        async move {
            let _ = rx.wait_for(|s| *s).await;
        }
    }

    fn map(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<Mutex<Match>>>> {
        // a panic while holding this lock cannot leave the map inconsistent: take it anyway
        self.matches.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Number of open matches.
    pub fn len(&self) -> usize {
        self.map().len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Creates a match; returns its id, the tokens of its client-driven teams and its owner
    /// credential.
    pub fn create(
        &self,
        cfg: WorldConfig,
        worlds: usize,
        opts: MatchOptions,
    ) -> Result<Created, ServerError> {
        if worlds == 0 || worlds > self.limits.max_worlds {
            return Err(ServerError::ResourceExhausted(format!(
                "CreateMatch: {worlds} worlds asked, this server allows 1..={}",
                self.limits.max_worlds
            )));
        }
        let envs = (0..worlds)
            .map(|i| SoccerEnv::new(cfg.clone(), derive_seed(opts.seed, i as u64)))
            .collect::<Result<Vec<_>, _>>()?;
        let mut os = rand::rng();
        let tokens = opts
            .drivers
            .map(|d| (d == Driver::Client).then(|| new_token(&mut os)));
        let owner = new_token(&mut os);
        let n = self
            .counter
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let id = format!("m{n}-{:08x}", os.random::<u32>());
        let binding = bincode::serialize(&(opts.seed, worlds as u64, &cfg))
            .map_err(|e| ServerError::Internal(format!("CreateMatch: {e}")))?;
        let m = Match {
            id: id.clone(),
            tokens: tokens.clone(),
            owner: owner.clone(),
            drivers: opts.drivers,
            envs,
            global_state: opts.global_state,
            record: opts.record,
            started: false,
            pending: [None, None],
            generation: 0,
            last: None,
            late: [0, 0],
            slow_ms: [0, 0],
            rng: ChaCha8Rng::seed_from_u64(derive_seed(opts.seed, 0xB111)),
            last_used: Instant::now(),
            deadline: opts.deadline.unwrap_or(self.limits.default_deadline),
            join_timeout: opts
                .join_timeout
                .unwrap_or(self.limits.default_join_timeout),
            joined: [false; 2],
            closed: false,
            failed: None,
            binding,
            panic_on_step: self.panic_on_seed == Some(opts.seed),
            tx: watch::channel(0).0,
            open: opts.open,
            epoch: 0,
            seated: [false; 2],
        };
        let mut map = self.map();
        if map.len() >= self.limits.max_matches {
            return Err(ServerError::ResourceExhausted(format!(
                "CreateMatch: {} matches are open, the limit; close or let one idle out",
                map.len()
            )));
        }
        map.insert(id.clone(), Arc::new(Mutex::new(m)));
        Ok(Created { id, tokens, owner })
    }

    pub fn get(&self, id: &str) -> Result<Arc<Mutex<Match>>, ServerError> {
        self.map().get(id).cloned().ok_or_else(|| {
            ServerError::NotFound(format!(
                "no match {id:?} (closed, reaped after idling, or never created)"
            ))
        })
    }

    pub fn remove(&self, id: &str) {
        self.map().remove(id);
    }

    /// Closes matches idle for longer than the limit; returns how many.
    pub fn reap(&self) -> usize {
        let now = Instant::now();
        let mut map = self.map();
        let before = map.len();
        map.retain(|_, m| match m.try_lock() {
            Ok(mut m) => {
                let keep = now.duration_since(m.last_used) < self.limits.idle_timeout;
                if !keep {
                    m.close();
                }
                keep
            }
            Err(_) => true, // in use
        });
        before - map.len()
    }
}
