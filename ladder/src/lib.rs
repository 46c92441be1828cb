//! An open ladder (docs/ladder.md): entrants (built-in teams, uploaded trainer policies, live
//! agents in any language) play rated full games around the clock; a scheduler pairs them by
//! rating; Glicko-2 rates them; SQLite or PostgreSQL keeps everything; an HTTP API and web
//! pages show the standings, each entrant's record and every match's replay.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod api;
pub mod arena;
pub mod files;
pub mod glicko;
pub mod live;
pub mod page;
pub mod schedule;
pub mod store;
pub mod upload;
pub mod views;

use std::collections::{HashMap, HashSet};
use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};
use soccer_world::{derive_seed, BuiltIn, WorldConfig};

use crate::arena::{Game, Side};
use crate::live::LiveHub;
use crate::schedule::Candidate;
use crate::store::{Entrant, Store};

/// How the ladder runs (the command line's flags).
#[derive(Debug, Clone)]
pub struct Config {
    /// Uploaded policies and replays live here.
    pub data: PathBuf,
    /// Minutes of a game (two halves).
    pub minutes: f32,
    /// Matches played at once.
    pub workers: usize,
    pub seed: u64,
    pub world: WorldConfig,
    pub max_upload_bytes: usize,
    /// Uploads validated at once; another is refused with 503 while they run.
    pub max_validations: usize,
    /// The least time between two accepted uploads of one entrant.
    pub upload_every: Duration,
    pub max_entrants: usize,
    /// Requests a client address may make a minute.
    pub requests_per_minute: u32,
    /// The admin token's hash (removals).
    pub admin_hash: String,
    /// Stop scheduling once every pair of active entrants has met this often.
    pub until_met: Option<u32>,
    /// Stop scheduling after this many finished matches.
    pub max_matches: Option<u64>,
    pub pairing: schedule::Pairing,
    /// What bounds a match with a live side.
    pub limits: arena::MatchLimits,
    /// The env server's address as live agents reach it (their seats name it).
    pub public_addr: String,
}

/// An entrant's back-off after matches it forfeited or voided (docs/ladder.md, bounded
/// matches): `strikes` in a row; not seated before `until`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackOff {
    pub strikes: u32,
    pub until: Instant,
    /// Unix ms of `until` (what the pages show).
    pub until_ms: i64,
}

/// The scheduler as the status shows it: restarted after an error (a database error, say)
/// with a back-off of 1 s doubled up to a minute.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SchedulerState {
    pub running: bool,
    pub restarts: u64,
    pub last_error: Option<String>,
    /// Unix ms of the last error.
    pub last_error_ms: Option<i64>,
}

/// The first back-off; each strike in a row doubles it, up to `MAX_BACKOFF`.
pub const FIRST_BACKOFF: Duration = Duration::from_secs(30);
pub const MAX_BACKOFF: Duration = Duration::from_secs(3600);

/// The running ladder, shared by the scheduler and the HTTP handlers.
#[derive(Debug)]
pub struct Ladder {
    pub store: Store,
    pub cfg: Config,
    pub live: LiveHub,
    /// The env server of live matches (the embedded one by default).
    pub server: Option<String>,
    busy: Mutex<HashSet<i64>>,
    rate: Mutex<HashMap<IpAddr, (Instant, u32)>>,
    /// Uploads being validated now (at most `Config::max_validations`).
    pub validations: Arc<tokio::sync::Semaphore>,
    /// When each entrant's last upload was accepted.
    uploaded: Mutex<HashMap<i64, Instant>>,
    /// Entrants backed off after forfeits or void matches of their doing.
    backoff: Mutex<HashMap<i64, BackOff>>,
    /// The scheduler's state, as `/api/status` shows it.
    pub scheduler: Mutex<SchedulerState>,
    /// Set when the scheduler has met its stopping condition.
    pub done: tokio::sync::watch::Sender<bool>,
}

/// The SHA-256 of a token, as stored.
pub fn hash_token(token: &str) -> String {
    Sha256::digest(token.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A fresh secret token (the operating system's randomness: tokens are secrets, not part of
/// any experiment, so no seed makes them).
pub fn new_token() -> String {
    use rand::RngCore;
    let mut b = [0u8; 24];
    rand::rng().fill_bytes(&mut b);
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

impl Ladder {
    pub fn new(store: Store, cfg: Config, server: Option<String>) -> Ladder {
        let validations = Arc::new(tokio::sync::Semaphore::new(cfg.max_validations.max(1)));
        Ladder {
            store,
            cfg,
            live: LiveHub::default(),
            server,
            busy: Mutex::new(HashSet::new()),
            rate: Mutex::new(HashMap::new()),
            validations,
            uploaded: Mutex::new(HashMap::new()),
            backoff: Mutex::new(HashMap::new()),
            scheduler: Mutex::new(SchedulerState::default()),
            done: tokio::sync::watch::channel(false).0,
        }
    }

    /// The folder of an entrant's policy versions (`<version>/` each, and `current`, the
    /// link to the one it plays).
    pub fn policy_root(&self, entrant: i64) -> PathBuf {
        self.cfg.data.join("policies").join(entrant.to_string())
    }

    /// The policy an entrant plays now.
    pub fn policy_dir(&self, entrant: i64) -> PathBuf {
        self.policy_root(entrant).join("current")
    }

    /// Where uploads are unpacked and checked (emptied at start: nothing a killed upload left
    /// stays).
    pub fn scratch_dir(&self) -> PathBuf {
        self.cfg.data.join("uploads")
    }

    /// A name for a new policy version: its time and a random suffix (sortable, unique).
    pub fn new_version() -> String {
        use rand::RngCore;
        format!("v{}-{:08x}", store::now_ms(), rand::rng().next_u32())
    }

    /// Counts an upload of `entrant`: `Err(wait)` when its last accepted upload is younger
    /// than `Config::upload_every`.
    pub fn upload_allowed(&self, entrant: i64) -> Result<(), Duration> {
        let last = lock(&self.uploaded).get(&entrant).copied();
        match last {
            Some(t) if t.elapsed() < self.cfg.upload_every => {
                Err(self.cfg.upload_every - t.elapsed())
            }
            _ => Ok(()),
        }
    }

    /// A strike against `entrant` (a forfeit, or a void match of its doing): it is not seated
    /// for `FIRST_BACKOFF` doubled for each strike in a row before.
    pub fn strike(&self, entrant: i64) {
        let mut b = lock(&self.backoff);
        let strikes = b.get(&entrant).map_or(0, |x| x.strikes) + 1;
        let wait = FIRST_BACKOFF
            .saturating_mul(1u32 << (strikes - 1).min(16))
            .min(MAX_BACKOFF);
        b.insert(
            entrant,
            BackOff {
                strikes,
                until: Instant::now() + wait,
                until_ms: store::now_ms() + wait.as_millis() as i64,
            },
        );
        tracing::warn!(
            entrant,
            strikes,
            wait_s = wait.as_secs(),
            "entrant backed off"
        );
    }

    /// A match played to its end clears `entrant`'s strikes.
    pub fn cleared(&self, entrant: i64) {
        lock(&self.backoff).remove(&entrant);
    }

    /// `entrant`'s back-off, if it has one.
    pub fn backoff(&self, entrant: i64) -> Option<BackOff> {
        lock(&self.backoff).get(&entrant).copied()
    }

    /// Notes an accepted upload of `entrant`.
    pub fn uploaded(&self, entrant: i64) {
        lock(&self.uploaded).insert(entrant, Instant::now());
    }

    pub fn replays_dir(&self) -> PathBuf {
        self.cfg.data.join("replays")
    }

    /// Counts a request from `ip`; false when it is over the minute's limit.
    pub fn allow(&self, ip: IpAddr) -> bool {
        let mut r = lock(&self.rate);
        let now = Instant::now();
        // addresses whose minute is over are forgotten: the map holds at most the addresses
        // of one minute
        if r.len() >= 1024 {
            r.retain(|_, (t, _)| now.duration_since(*t) < Duration::from_secs(60));
        }
        let e = r.entry(ip).or_insert((now, 0));
        if now.duration_since(e.0) >= Duration::from_secs(60) {
            *e = (now, 0);
        }
        e.1 += 1;
        e.1 <= self.cfg.requests_per_minute
    }

    /// Who plays an entrant's side.
    fn side(&self, e: &Entrant) -> Option<Side> {
        match e.kind.as_str() {
            "builtin" => match e.builtin.as_deref() {
                Some("scripted") => Some(Side::BuiltIn(BuiltIn::Scripted)),
                Some("reference") => Some(Side::BuiltIn(BuiltIn::Reference)),
                Some("random") => Some(Side::BuiltIn(BuiltIn::Random)),
                Some("idle") => Some(Side::BuiltIn(BuiltIn::Idle)),
                _ => None,
            },
            "policy" => Some(Side::Policy(self.policy_dir(e.id))),
            "live" => Some(Side::Live(e.id)),
            _ => None,
        }
    }

    /// Whether `e` can be seated now: active, and a live agent only when it waits on a poll
    /// and plays no other match.
    fn available(&self, e: &Entrant) -> bool {
        if !e.active || e.removed {
            return false;
        }
        if self.backoff(e.id).is_some_and(|b| b.until > Instant::now()) {
            return false;
        }
        e.kind != "live" || (self.live.waiting(e.id) && !lock(&self.busy).contains(&e.id))
    }

    /// Whether the stopping condition holds.
    async fn finished(&self) -> store::Result<bool> {
        if let Some(n) = self.cfg.max_matches {
            if self.store.finished().await?.len() as u64 >= n {
                return Ok(true);
            }
        }
        if let Some(k) = self.cfg.until_met {
            let met = self.store.meetings().await?;
            let act: Vec<i64> = self
                .store
                .entrants()
                .await?
                .into_iter()
                .filter(|e| e.active && !e.removed)
                .map(|e| e.id)
                .collect();
            let all = act.iter().enumerate().all(|(i, a)| {
                act[i + 1..].iter().all(|b| {
                    met.get(&(*a, *b)).unwrap_or(&0) + met.get(&(*b, *a)).unwrap_or(&0) >= k
                })
            });
            if act.len() >= 2 && all {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// The next match to play: a queued one (a void match played again) whose sides can play,
    /// else a new pairing. Returns the started match.
    async fn next_game(&self, rng: &mut ChaCha8Rng) -> store::Result<Option<Game>> {
        let entrants: HashMap<i64, Entrant> = self
            .store
            .entrants()
            .await?
            .into_iter()
            .map(|e| (e.id, e))
            .collect();
        let ok = |id: i64| entrants.get(&id).is_some_and(|e| self.available(e));
        let queued = self.store.next_queued().await?;
        let m = match queued {
            Some(q) if ok(q.home) && ok(q.away) => q,
            _ => {
                let cands: Vec<Candidate> = entrants
                    .values()
                    .filter(|e| self.available(e))
                    .map(|e| Candidate {
                        id: e.id,
                        rating: e.rating,
                        rd: e.rd,
                        games: e.games,
                        home_games: e.home_games,
                    })
                    .collect();
                let mut cands = cands;
                cands.sort_by_key(|c| c.id);
                let met = self.store.meetings().await?;
                let Some((h, a)) = schedule::next(&cands, &met, self.cfg.pairing, rng) else {
                    return Ok(None);
                };
                let n = self
                    .store
                    .matches(None, 1)
                    .await?
                    .first()
                    .map_or(0, |m| m.id)
                    + 1;
                let seed = derive_seed(self.cfg.seed, n as u64);
                let id = self
                    .store
                    .queue(h, a, seed, self.cfg.minutes as f64, None)
                    .await?;
                self.store.get_match(id).await?
            }
        };
        if !self.store.start(m.id).await? {
            return Ok(None);
        }
        let (Some(h), Some(a)) = (entrants.get(&m.home), entrants.get(&m.away)) else {
            self.store.void(m.id, "an entrant is gone").await?;
            return Ok(None);
        };
        let (Some(hs), Some(as_)) = (self.side(h), self.side(a)) else {
            self.store.void(m.id, "an entrant of unknown kind").await?;
            return Ok(None);
        };
        for s in [&hs, &as_] {
            if let Side::Live(e) = s {
                lock(&self.busy).insert(*e);
            }
        }
        Ok(Some(Game {
            id: m.id,
            seed: m.seed as u64,
            minutes: m.minutes as f32,
            home: (h.name.clone(), hs),
            away: (a.name.clone(), as_),
        }))
    }

    /// Runs the scheduler until its stopping condition holds, restarting it after an error
    /// (1 s, doubled up to a minute; reset after a minute without one); the state is in
    /// `scheduler` (`/api/status`).
    pub async fn supervise(self: Arc<Self>) {
        let mut wait = Duration::from_secs(1);
        loop {
            lock(&self.scheduler).running = true;
            let t0 = Instant::now();
            let r = self.clone().schedule().await;
            let Err(e) = r else {
                lock(&self.scheduler).running = false;
                return;
            };
            if t0.elapsed() > Duration::from_secs(60) {
                wait = Duration::from_secs(1);
            }
            tracing::error!(error = %e, wait_s = wait.as_secs(), "the scheduler failed; restarting");
            {
                let mut s = lock(&self.scheduler);
                s.running = false;
                s.restarts += 1;
                s.last_error = Some(e.to_string());
                s.last_error_ms = Some(store::now_ms());
            }
            tokio::time::sleep(wait).await;
            wait = (wait * 2).min(Duration::from_secs(60));
        }
    }

    /// Plays matches until the stopping condition holds (forever without one), `workers` at a
    /// time.
    /// Call `recover` first (matches a killed ladder left running).
    pub async fn schedule(self: Arc<Self>) -> store::Result<()> {
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(self.cfg.seed, u64::MAX));
        let permits = Arc::new(tokio::sync::Semaphore::new(self.cfg.workers.max(1)));
        loop {
            if self.finished().await? {
                // wait for the matches in play, then say so
                let _all = permits.acquire_many(self.cfg.workers.max(1) as u32).await;
                if self.finished().await? {
                    let _ = self.done.send(true);
                    tracing::info!("the ladder's stopping condition holds: no more matches");
                    return Ok(());
                }
                continue;
            }
            let Ok(permit) = permits.clone().acquire_owned().await else {
                return Ok(());
            };
            let Some(game) = self.next_game(&mut rng).await? else {
                drop(permit);
                tokio::time::sleep(Duration::from_millis(200)).await;
                continue;
            };
            let me = self.clone();
            tokio::spawn(async move {
                let _permit = permit;
                me.run(game).await;
            });
        }
    }

    async fn run(self: Arc<Self>, game: Game) {
        let id = game.id;
        tracing::info!(match_id = id, home = %game.home.0, away = %game.away.0, "match starts");
        let me = self.clone();
        let g = game.clone();
        let played = tokio::task::spawn_blocking(move || {
            arena::play(
                &g,
                &me.cfg.world,
                me.server.as_deref(),
                &me.live,
                &me.replays_dir(),
                &me.cfg.limits,
                &me.cfg.public_addr,
            )
        })
        .await;
        for s in [&game.home.1, &game.away.1] {
            if let Side::Live(e) = s {
                lock(&self.busy).remove(e);
            }
        }
        let live_of = |s: &Side| match s {
            Side::Live(e) => Some(*e),
            _ => None,
        };
        let (home_live, away_live) = (live_of(&game.home.1), live_of(&game.away.1));
        let r = match played {
            Ok(Ok(outcome)) => {
                let forfeited = match outcome.forfeit {
                    Some("home") => home_live,
                    Some(_) => away_live,
                    None => None,
                };
                for e in [home_live, away_live].into_iter().flatten() {
                    if Some(e) == forfeited {
                        self.strike(e);
                    } else {
                        self.cleared(e);
                    }
                }
                self.store.finish(id, &outcome).await.map(|m| {
                    tracing::info!(match_id = id, home_goals = ?m.home_goals, away_goals = ?m.away_goals,
                        forfeit = ?m.forfeit, "match finished");
                })
            }
            Ok(Err(void)) => {
                tracing::warn!(match_id = id, reason = %void, "match void");
                for e in &void.blame {
                    self.strike(*e);
                }
                self.store.void(id, &void.why).await
            }
            Err(e) => {
                self.store
                    .void(id, &format!("the match's thread failed: {e}"))
                    .await
            }
        };
        if let Err(e) = r {
            tracing::error!(match_id = id, error = %e, "recording the match failed");
        }
    }

    /// After a start: every match a stopped ladder left running is void and queued again
    /// (before any request is served or match scheduled).
    pub async fn recover(&self) -> store::Result<()> {
        let _ = std::fs::remove_dir_all(self.scratch_dir());
        self.version_old_policies();
        for m in self.store.void_unfinished().await? {
            tracing::info!(
                match_id = m.id,
                "an unfinished match is void and queued again"
            );
        }
        Ok(())
    }

    /// A policy folder of a ladder from before policy versions (`policies/<id>/policy.json`,
    /// no `current`) becomes its entrant's first version.
    fn version_old_policies(&self) {
        let Ok(rd) = std::fs::read_dir(self.cfg.data.join("policies")) else {
            return;
        };
        for root in rd.flatten().map(|e| e.path()) {
            if root.join("current").exists() || !trainer::is_policy(&root) {
                continue;
            }
            let tmp = root.with_extension("versioning");
            let version = Self::new_version();
            let moved = std::fs::rename(&root, &tmp)
                .and_then(|()| std::fs::create_dir_all(&root))
                .and_then(|()| upload::install(&tmp, &root, &version));
            match moved {
                Ok(()) => {
                    tracing::info!(dir = %root.display(), "a policy became its first version")
                }
                Err(e) => {
                    tracing::error!(dir = %root.display(), error = %e, "versioning an old policy")
                }
            }
        }
    }

    /// Registers the built-in team `kind` under its own name when it is not there yet.
    pub async fn ensure_builtin(&self, kind: &str) -> store::Result<()> {
        if self.store.entrant_by_name(kind).await?.is_none() {
            self.store
                .add_entrant(kind, "builtin", Some(kind), &hash_token(&new_token()), true)
                .await?;
        }
        Ok(())
    }
}

impl Ladder {
    /// Enters the policy folder `dir` under `name` (validated as an upload is), unless an
    /// entrant of that name exists.
    pub async fn enter_policy(&self, name: &str, dir: &Path) -> anyhow::Result<()> {
        if self.store.entrant_by_name(name).await?.is_some() {
            return Ok(());
        }
        let world = self.cfg.world.clone();
        let d = dir.to_path_buf();
        tokio::task::spawn_blocking(move || upload::validate(&d, &world)).await??;
        let e = self
            .store
            .add_entrant(name, "policy", None, &hash_token(&new_token()), false)
            .await?;
        let root = self.policy_root(e.id);
        let version = Self::new_version();
        std::fs::create_dir_all(&root)?;
        files::copy_dir(dir, &root.join(&version))?;
        files::point(&root, "current", &version)?;
        self.store.set_active(e.id, true).await?;
        Ok(())
    }
}
