//! The one loop that owns a run: collect windows from a batch of games → store → sample →
//! update → log, evaluate, snapshot opponents, checkpoint. Its whole state is serialisable, so
//! `--resume` continues a killed run bit-identically.

use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use soccer_world::{derive_seed, BuiltIn, TeamId};

use crate::config::{OpponentSpec, TrainConfig};
use crate::error::IoContext;
use crate::learners::replay::{Replay, Window};
use crate::learners::{agents_from, Learner};
use crate::nets::agents::{Actor, AgentSet};
use crate::running::acting::{Acting, ActingState};
use crate::running::backend::{Backend, InProcess};
use crate::running::evaluate::{play_games, Intervals, Policy, Summary};
use crate::running::metrics::{self, EvalPoint, LinePoint, Recent};
use crate::running::opponents::Opponents;
use crate::running::remote::{Remote, RemoteAway};
use crate::running::state::RunState;
use crate::store::checkpoint;
use crate::store::lease::{self, Lease};
use crate::tensor_dict::TensorDict;

/// A training run in `dir`.
pub struct Run {
    pub(super) st: RunState,
    pub(super) learner: Learner,
    pub(super) backend: Box<dyn Backend>,
    pub(super) fixed_opponent: Option<AgentSet>,
    pub(super) dir: PathBuf,
    pub(super) started: Instant,
    pub(super) frames_at_start: u64,
    pub(super) updates_at_start: u64,
    pub(super) quiet: bool,
    /// This attempt's lease on `dir`: checked before every write into it.
    pub(super) lease: Lease,
}

impl std::fmt::Debug for Run {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Run")
            .field("dir", &self.dir)
            .field("windows", &self.st.windows)
            .finish_non_exhaustive()
    }
}

/// Where the games run.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Games {
    /// In this process (the default).
    #[default]
    InProcess,
    /// On soccer.v1 servers (`host:port` each).
    Servers(Vec<String>),
}

/// Who drives the remote away team for this configuration.
fn remote_away(cfg: &TrainConfig) -> RemoteAway {
    match &cfg.selfplay.opponent {
        OpponentSpec::Scripted => RemoteAway::Server(BuiltIn::Scripted),
        OpponentSpec::Random => RemoteAway::Server(BuiltIn::Random),
        OpponentSpec::Idle => RemoteAway::Server(BuiltIn::Idle),
        // the warm-up team's turns: the server plays it for this client's team (`Remote::step`)
        OpponentSpec::Checkpoint(_) | OpponentSpec::SelfPlay => RemoteAway::Client,
        OpponentSpec::Remote => RemoteAway::Joined,
    }
}

fn make_backend(cfg: &TrainConfig, games: &Games) -> crate::Result<Box<dyn Backend>> {
    let seed = derive_seed(cfg.seed, 1);
    Ok(match games {
        Games::InProcess => {
            if cfg.selfplay.opponent == OpponentSpec::Remote {
                return Err(crate::Error::Unsupported(
                    "selfplay.opponent = \"remote\" needs the games on a server: train with --server ADDR".into(),
                ));
            }
            Box::new(InProcess::new(&cfg.world, cfg.envs, seed)?)
        }
        Games::Servers(s) => Box::new(Remote::connect(
            s,
            &cfg.world,
            cfg.envs,
            seed,
            remote_away(cfg),
        )?),
    })
}

/// The run's config, written when it starts (`RUN/config.json`).
pub const CONFIG_FILE: &str = "config.json";

/// The marker a finished run leaves (`RUN/done`), written last: the final evaluation, metrics
/// line, policy, checkpoint and plot are all in place before it.
pub const DONE_FILE: &str = "done";

/// What a run folder holds, as `trainer train --resume` judges it: the one judge of a run
/// folder, which the cluster's sweep and fleet and scripts/replicate.sh leave it to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FolderState {
    /// Finished (its `done` marker): nothing to train.
    Done,
    /// A checkpoint to continue from: `checkpoint/`, or `checkpoint.old/` when a save was
    /// stopped between its two renames.
    Resume(PathBuf),
    /// No checkpoint (a new folder, or a run stopped before its first): start the run.
    Fresh,
}

/// How `dir` stands (nothing is read but the names of its files).
pub fn folder_state(dir: &Path) -> FolderState {
    if dir.join(DONE_FILE).is_file() {
        return FolderState::Done;
    }
    match checkpoint::find(dir) {
        Some(d) => FolderState::Resume(d),
        None => FolderState::Fresh,
    }
}

impl Run {
    /// A fresh run of `cfg` writing into `dir`.
    pub fn new(cfg: TrainConfig, dir: &Path, device: &Device) -> crate::Result<Run> {
        Self::new_on(cfg, dir, device, &Games::InProcess)
    }

    /// A fresh run whose games run on `games`.
    pub fn new_on(
        cfg: TrainConfig,
        dir: &Path,
        device: &Device,
        games: &Games,
    ) -> crate::Result<Run> {
        cfg.validate()?;
        std::fs::create_dir_all(dir).io("creating", dir)?;
        // the lease first: an older attempt at this folder writes nothing from here on
        let lease = Lease::take(dir, &lease::attempt_id()?)?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let learner = Learner::new(&cfg, device, &mut rng)?;
        let backend = make_backend(&cfg, games)?;
        let rnn = cfg.net.rnn;
        let windows = (0..cfg.envs).map(|i| {
            let (o, s, a) = backend.observe(i, TeamId::Home);
            Window::start(&o, &s, &a)
        });
        let st = RunState {
            windows: 0,
            since_update: 0,
            metrics_lines: 0,
            next_log: cfg.log_every,
            next_eval: if cfg.eval.every > 0 {
                cfg.eval.every
            } else {
                u64::MAX
            },
            next_ckpt: cfg.checkpoint_every,
            next_snapshot: cfg.selfplay.snapshot_every,
            next_policy: if cfg.policy_every > 0 {
                cfg.policy_every
            } else {
                u64::MAX
            },
            rng_sample: ChaCha8Rng::seed_from_u64(derive_seed(cfg.seed, 3)),
            backend: Vec::new(),
            acting: ActingState {
                rng: ChaCha8Rng::seed_from_u64(derive_seed(cfg.seed, 2)),
                actor: Actor::new(cfg.envs, rnn),
                opp_actor: Actor::new(cfg.envs, rnn),
                open_windows: windows.collect(),
                recent: Recent::default(),
                decisions: 0,
                frames: 0,
            },
            replay: Replay::new(if cfg.algo == crate::config::Algo::Coma {
                cfg.learn.batch
            } else {
                cfg.learn.replay
            }),
            opponents: Opponents::default(),
            last_eval: None,
            eval_games: Vec::new(),
            eval_logged: false,
            config: cfg,
        };
        let fixed_opponent = Self::load_fixed_opponent(&st.config, learner.agents())?;
        // a fresh run starts a fresh metrics file and keeps its config, so that `--resume`
        // can start it over when it is killed before its first checkpoint
        lease.check()?;
        let _ = std::fs::remove_file(dir.join("metrics.jsonl"));
        let _ = std::fs::remove_file(dir.join(DONE_FILE));
        checkpoint::clear(dir)?;
        checkpoint::write_atomic(
            &dir.join(CONFIG_FILE),
            serde_json::to_string_pretty(&st.config)?.as_bytes(),
        )?;
        Ok(Run::assemble(
            st,
            learner,
            backend,
            fixed_opponent,
            dir,
            lease,
        ))
    }

    /// Continues the run whose last checkpoint is in `dir`; `windows` may extend it.
    pub fn resume(dir: &Path, windows: Option<u64>, device: &Device) -> crate::Result<Run> {
        Self::resume_on(dir, windows, device, &Games::InProcess)
    }

    /// Continues a run with its games on `games` (the same kind as when it was saved).
    pub fn resume_on(
        dir: &Path,
        windows: Option<u64>,
        device: &Device,
        games: &Games,
    ) -> crate::Result<Run> {
        if checkpoint::find(dir).is_none() && dir.join(CONFIG_FILE).exists() {
            let path = dir.join(CONFIG_FILE);
            let text = std::fs::read_to_string(&path).io("reading", &path)?;
            let mut cfg: TrainConfig = serde_json::from_str(&text)
                .map_err(|e| crate::Error::corrupt(path.display().to_string(), e))?;
            if let Some(n) = windows {
                cfg.windows = n;
            }
            eprintln!(
                "no checkpoint in {} yet: starting the run from the beginning",
                dir.display()
            );
            return Self::new_on(cfg, dir, device, games);
        }
        let lease = Lease::take(dir, &lease::attempt_id()?)?;
        let loaded = checkpoint::load(dir)?;
        eprintln!(
            "resuming {} from its checkpoint at {} windows ({})",
            dir.display(),
            loaded.manifest.windows,
            loaded.dir.display()
        );
        let mut st = RunState::from_bytes(&loaded)?;
        if let Some(n) = windows {
            st.config.windows = n;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(st.config.seed);
        let mut learner = Learner::new(&st.config, device, &mut rng)?;
        learner
            .load(&loaded.weights)
            .map_err(|e| crate::Error::checkpoint(&loaded.dir, e))?;
        let backend: Box<dyn Backend> =
            match games {
                Games::InProcess => Box::new(InProcess::restore(&st.backend).map_err(|e| {
                    crate::Error::checkpoint(&loaded.dir, format!("its games: {e}"))
                })?),
                Games::Servers(s) => {
                    let mut r = Remote::connect(
                        s,
                        &st.config.world,
                        st.config.envs,
                        derive_seed(st.config.seed, 1),
                        remote_away(&st.config),
                    )?;
                    // a server's refusal (its status says why) or a lost server stays what it is
                    r.restore(&st.backend)?;
                    Box::new(r)
                }
            };
        st.backend.clear();
        // drop metrics lines written after the checkpoint: the run writes them again
        let metrics = dir.join("metrics.jsonl");
        if let Ok(text) = std::fs::read_to_string(&metrics) {
            let kept: String = text
                .lines()
                .take(st.metrics_lines as usize)
                .map(|l| format!("{l}\n"))
                .collect();
            lease.check()?;
            checkpoint::write_atomic(&metrics, kept.as_bytes())?;
        }
        let fixed_opponent = Self::load_fixed_opponent(&st.config, learner.agents())?;
        Ok(Run::assemble(
            st,
            learner,
            backend,
            fixed_opponent,
            dir,
            lease,
        ))
    }

    /// A run around its parts; rates count from here (a resumed run's from its checkpoint).
    fn assemble(
        st: RunState,
        learner: Learner,
        backend: Box<dyn Backend>,
        fixed_opponent: Option<AgentSet>,
        dir: &Path,
        lease: Lease,
    ) -> Run {
        let (frames_at_start, updates_at_start) = (st.acting.frames, learner.updates());
        Run {
            st,
            learner,
            backend,
            fixed_opponent,
            dir: dir.to_path_buf(),
            started: Instant::now(),
            frames_at_start,
            updates_at_start,
            quiet: false,
            lease,
        }
    }

    fn load_fixed_opponent(
        cfg: &TrainConfig,
        template: &AgentSet,
    ) -> crate::Result<Option<AgentSet>> {
        match &cfg.selfplay.opponent {
            OpponentSpec::Checkpoint(path) if crate::store::policy::is_policy(path) => {
                let (a, meta) = crate::store::policy::load(path)?;
                if a.net.shape != template.net.shape {
                    return Err(crate::Error::policy(
                        path,
                        format!(
                            "as an opponent: its networks ({:?}, {:?}) are not this run's",
                            meta.agent, meta.net
                        ),
                    ));
                }
                Ok(Some(a))
            }
            OpponentSpec::Checkpoint(path) => {
                let loaded = checkpoint::load(path)?;
                Ok(Some(agents_from(&loaded.weights, template).map_err(
                    |e| crate::Error::checkpoint(path, format!("as an opponent: {e}")),
                )?))
            }
            _ => Ok(None),
        }
    }

    /// Silences the progress bar (tests).
    pub fn quiet(mut self) -> Run {
        self.quiet = true;
        self
    }

    /// The learner (tests, benchmarks).
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// The seats a remote opponent joins (`selfplay.opponent = "remote"`), one per server.
    pub fn seats(&self) -> Vec<crate::running::backend::Seat> {
        self.backend.seats()
    }

    /// Windows collected so far.
    pub fn windows(&self) -> u64 {
        self.st.windows
    }

    /// Runs until the configured number of windows, then evaluates, logs, checkpoints and
    /// plots; returns the final evaluation.
    pub fn run(&mut self) -> crate::Result<Option<Summary>> {
        self.run_until(self.st.config.windows)?;
        let summary = self.evaluate()?;
        self.st.last_eval = Some(summary);
        self.st.eval_logged = false;
        self.log_line()?;
        self.save_policy()?;
        self.checkpoint()?;
        self.plot()?;
        Ok(Some(summary))
    }

    /// Leaves the `done` marker (after [`Run::run`]): `--resume` finds the run finished.
    pub fn mark_done(&self) -> crate::Result<()> {
        self.lease.check()?;
        checkpoint::write_atomic(&self.dir.join(DONE_FILE), b"")
    }

    /// The lease this attempt holds on the run folder.
    pub fn lease(&self) -> &Lease {
        &self.lease
    }

    /// Keeps the acting networks as they are now in `RUN/policies/<windows>/`.
    pub fn save_policy(&self) -> crate::Result<()> {
        self.lease.check()?;
        crate::store::policy::save(
            &crate::store::policy::snapshot_dir(&self.dir, self.st.windows),
            self.st.config.algo.name(),
            self.st.windows,
            &self.st.config.net,
            self.learner.agents(),
        )
    }

    /// Collects and trains until `total` windows (no final evaluation: a run stopped here is
    /// what a kill leaves, plus its last checkpoint).
    pub fn run_until(&mut self, total: u64) -> crate::Result<()> {
        let bar = if self.quiet {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new(total)
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} windows {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_position(self.st.windows);
        let mut opponent = self.opponent();
        while self.st.windows < total {
            let changed = self.step(&opponent, total)?;
            if changed {
                opponent = self.opponent();
                self.st.acting.opp_actor.reset_all(self.st.config.net.rnn);
            }
            bar.set_position(self.st.windows.min(total));
            if let Some(s) = &self.st.last_eval {
                bar.set_message(format!(
                    "ε {:.2} | {:.0} frames/s | scr {:.2}",
                    self.st.config.explore.at(self.st.acting.decisions),
                    self.frames_per_s(),
                    s.score_concede_rate
                ));
            }
        }
        bar.finish_and_clear();
        Ok(())
    }

    /// The opponent now: a built-in team or a set of networks.
    fn opponent(&self) -> Policy {
        self.st.opponents.current(
            &self.st.config.selfplay,
            self.fixed_opponent.as_ref(),
            self.learner.agents(),
        )
    }

    /// Appends a metrics line: the sums since the last one, the last evaluation if no line
    /// has it yet, the rates.
    fn log_line(&mut self) -> crate::Result<()> {
        let recent = std::mem::take(&mut self.st.acting.recent);
        let st = &self.st;
        let frames_per_s = self.frames_per_s();
        let el = self.started.elapsed().as_secs_f64().max(1e-9);
        let point = LinePoint {
            windows: st.windows,
            decisions: st.acting.decisions,
            frames: st.acting.frames,
            updates: self.learner.updates(),
            epsilon: st.config.explore.at(st.acting.decisions),
            eval: st
                .last_eval
                .as_ref()
                .filter(|_| !st.eval_logged)
                .map(|last| EvalPoint {
                    last,
                    games: &st.eval_games,
                    round: st.config.eval.games,
                }),
            frames_per_s,
            updates_per_s: (self.learner.updates() - self.updates_at_start) as f64 / el,
        };
        let line = recent.line(&point);
        self.st.eval_logged = true;
        self.lease.check()?;
        metrics::append_line(&self.dir.join("metrics.jsonl"), &line)?;
        self.st.metrics_lines += 1;
        Ok(())
    }

    /// metrics.png (and .svg) of this run's curves.
    pub fn plot(&self) -> crate::Result<()> {
        self.lease.check()?;
        metrics::plot_run(&self.dir, self.st.config.algo.name())
    }

    fn frames_per_s(&self) -> f64 {
        (self.st.acting.frames - self.frames_at_start) as f64
            / self.started.elapsed().as_secs_f64().max(1e-9)
    }

    /// Decisions in every game and the updates that fall due, then whatever else falls due
    /// (snapshots, evaluation, metrics, checkpoints). Returns true when the opponent changed.
    ///
    /// With `learn.overlap` (off-policy learners), an update runs while the games go on, on a
    /// thread of their own, with the policy from before it: the games play decisions until the
    /// next update is due (or `total` windows), and their finished windows join the replay
    /// after the update. Both sides are deterministic, so the run is too.
    fn step(&mut self, opponent: &Policy, total: u64) -> crate::Result<bool> {
        let cfg = self.st.config.clone();
        let every = if self.learner.on_policy() {
            cfg.learn.batch as u64
        } else {
            cfg.learn.update_every.max(1)
        };
        let on_policy = self.learner.on_policy();
        let due = |st: &RunState| st.since_update >= every && st.replay.len() >= cfg.learn.batch;
        if cfg.learn.overlap && !on_policy && due(&self.st) {
            let agents = self.learner.agents().clone();
            let st = &mut self.st;
            let (replay, rng_sample) = (&st.replay, &mut st.rng_sample);
            let mut acting = Acting::new(&cfg, self.backend.as_mut(), &mut st.acting);
            let learner = &mut self.learner;
            let windows = st.windows;
            let since_update = st.since_update;
            // the games on a thread of their own, not a rayon worker: a remote back-end blocks
            // there on the network, and a server in this process needs the rayon workers to
            // answer (tests run one so)
            let (stats, acted) = std::thread::scope(|scope| {
                let games = scope.spawn(|| -> crate::Result<()> {
                    let mut since = since_update - every;
                    while since < every && windows + (acting.finished.len() as u64) < total {
                        let before = acting.finished.len();
                        acting.decide(&agents, opponent, on_policy)?;
                        since += (acting.finished.len() - before) as u64;
                    }
                    Ok(())
                });
                let stats =
                    learner.update(replay, cfg.learn.batch, cfg.learn.reward_scale, rng_sample);
                let acted = games
                    .join()
                    .unwrap_or_else(|_| Err(crate::Error::Panicked("the games' thread")));
                (stats, acted)
            });
            let stats = stats?;
            acted?;
            let finished = std::mem::take(&mut acting.finished);
            self.st.acting.recent.add_update(&stats);
            self.st.since_update -= every;
            self.finish_windows(finished);
        } else {
            let mut acting = Acting::new(&cfg, self.backend.as_mut(), &mut self.st.acting);
            acting.decide(self.learner.agents(), opponent, on_policy)?;
            let finished = std::mem::take(&mut acting.finished);
            self.finish_windows(finished);
            // overlapped, a due update waits for the next step, which runs it beside the games
            while (on_policy || !cfg.learn.overlap) && due(&self.st) {
                let stats = self.learner.update(
                    &self.st.replay,
                    cfg.learn.batch,
                    cfg.learn.reward_scale,
                    &mut self.st.rng_sample,
                )?;
                self.st.acting.recent.add_update(&stats);
                self.st.since_update -= every;
            }
        }
        let mut changed = false;
        if self.st.windows >= self.st.next_snapshot {
            self.st.next_snapshot += cfg.selfplay.snapshot_every;
            changed |=
                self.st
                    .opponents
                    .snapshot(&cfg.selfplay, self.st.windows, self.learner.agents());
        }
        if self.st.windows >= self.st.next_policy {
            self.st.next_policy += cfg.policy_every;
            self.save_policy()?;
        }
        if self.st.windows >= self.st.next_eval {
            self.st.next_eval += cfg.eval.every;
            self.st.last_eval = Some(self.evaluate()?);
            self.st.eval_logged = false;
        }
        if self.st.windows >= self.st.next_log {
            self.st.next_log += cfg.log_every;
            self.log_line()?;
        }
        if self.st.windows >= self.st.next_ckpt {
            self.st.next_ckpt += cfg.checkpoint_every;
            self.checkpoint()?;
        }
        Ok(changed)
    }

    /// Counts finished windows and keeps those long enough for the replay.
    fn finish_windows(&mut self, finished: Vec<Window>) {
        let n = finished.len() as u64;
        for ep in finished {
            if ep.len >= self.st.config.learn.min_window {
                self.st.replay.push(ep);
            }
        }
        self.st.windows += n;
        self.st.since_update += n;
    }

    /// The learner's greedy return per window against `away` over `windows` windows of the
    /// run's world (`evaluate::window_return`).
    pub fn window_return(&self, away: &Policy, windows: usize, seed: u64) -> crate::Result<f64> {
        let me = Policy::Agents(Box::new(self.learner.agents().clone()));
        crate::running::evaluate::window_return(&me, away, windows, &self.st.config.world, seed)
    }

    /// Greedy games against the scripted team (the fixed evaluation opponent); the games join
    /// the run's record of evaluation games.
    fn evaluate(&mut self) -> crate::Result<Summary> {
        let cfg = &self.st.config;
        let me = Policy::Agents(Box::new(self.learner.agents().clone()));
        let results = play_games(
            &me,
            &Policy::BuiltIn(BuiltIn::Scripted),
            cfg.eval.games,
            cfg.eval.minutes,
            &cfg.world,
            derive_seed(cfg.seed, 1000 + self.st.windows),
        )?;
        self.st.eval_games.extend_from_slice(&results);
        Ok(Summary::of(&results))
    }

    /// The final match: `eval.final_games` games of `eval.final_minutes` against the scripted
    /// team, the first half with the learner at home, the rest away (as `eval match
    /// --both-ways` plays them), read from the learner's side; written to
    /// `RUN/final_match.json` with its summary and 95% intervals. `None` when `final_games` is
    /// 0. Its games stay out of the evaluation record (`metrics.jsonl`).
    pub fn final_match(&self) -> crate::Result<Option<FinalMatch>> {
        let cfg = &self.st.config;
        let n = cfg.eval.final_games;
        if n == 0 {
            return Ok(None);
        }
        let me = Policy::Agents(Box::new(self.learner.agents().clone()));
        let them = Policy::BuiltIn(BuiltIn::Scripted);
        let seed = derive_seed(cfg.seed, FINAL_MATCH_SEED);
        let minutes = cfg.eval.final_minutes;
        let first = n.div_ceil(2);
        let mut results = play_games(&me, &them, first, minutes, &cfg.world, seed)?;
        let away = play_games(&them, &me, n - first, minutes, &cfg.world, seed)?;
        results.extend(away.into_iter().map(|[x, y]| [y, x]));
        let m = FinalMatch {
            windows: self.st.windows,
            minutes,
            seed,
            summary: Summary::of(&results),
            intervals: Intervals::of(&results, seed),
            results,
        };
        let path = self.dir.join("final_match.json");
        let json = serde_json::to_string_pretty(&m).map_err(|e| crate::Error::Io {
            what: "writing".into(),
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        checkpoint::write_atomic(&path, json.as_bytes())?;
        Ok(Some(m))
    }

    /// Writes the checkpoint (weights, optimizer moments and the whole run state).
    pub fn checkpoint(&mut self) -> crate::Result<()> {
        let mut d = TensorDict::default();
        self.learner.save(&mut d)?;
        self.st.backend = self.backend.snapshot()?;
        let state = self.st.to_bytes()?;
        self.st.backend.clear();
        checkpoint::save_fenced(
            &self.dir,
            self.st.config.algo.name(),
            self.st.windows,
            &d,
            &state,
            &|| self.lease.check(),
        )
    }
}

/// Stream of `derive_seed` the final match's games come from (evaluation rounds use
/// 1000 + windows).
const FINAL_MATCH_SEED: u64 = 7;

/// What [`Run::final_match`] played: `[learner, scripted]` goals per game, first half at home.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FinalMatch {
    pub windows: u64,
    pub minutes: f32,
    pub seed: u64,
    pub summary: Summary,
    pub intervals: Intervals,
    pub results: Vec<[u32; 2]>,
}

impl FinalMatch {
    /// The lines `trainer train` ends with.
    pub fn lines(&self) -> String {
        let (s, i) = (&self.summary, &self.intervals);
        format!(
            "final match vs scripted ({} games of {} min, half at home, seed {}):\n  \
             score {:.2} [{:.2}, {:.2}], concede {:.2} [{:.2}, {:.2}] a game\n  \
             score-concede rate {:.3} [{:.3}, {:.3}]\n  \
             wins {} of {} (rate {:.2} [{:.2}, {:.2}]), draws {}",
            s.games,
            self.minutes,
            self.seed,
            s.score_mean,
            i.score.0,
            i.score.1,
            s.concede_mean,
            i.concede.0,
            i.concede.1,
            s.score_concede_rate,
            i.rate.0,
            i.rate.1,
            i.wins,
            s.games,
            s.win_rate,
            i.win_rate.0,
            i.win_rate.1,
            (s.draw_rate * s.games as f64).round() as usize,
        )
    }
}

/// The configuration a checkpoint was trained with.
pub fn config_of(loaded: &checkpoint::Loaded) -> crate::Result<TrainConfig> {
    Ok(RunState::from_bytes(loaded)?.config)
}

/// Env frames/s of a short training run with `cfg`'s world and batch (train_bench).
pub fn bench_frames_per_s(cfg: &TrainConfig, seconds: f64) -> crate::Result<f64> {
    let dir = std::env::temp_dir().join(format!("train_bench_{}", std::process::id()));
    let mut cfg = cfg.clone();
    cfg.windows = u64::MAX;
    cfg.eval.every = 0;
    cfg.checkpoint_every = u64::MAX;
    cfg.log_every = u64::MAX;
    let mut run = Run::new(cfg, &dir, &Device::Cpu)?.quiet();
    let opponent = run.opponent();
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        run.step(&opponent, u64::MAX)?;
    }
    let fps = run.st.acting.frames as f64 / t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    Ok(fps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use soccer_world::{ROBOTS_PER_TEAM, STOP_ACTION};

    /// A robot the rules hold plays "stop" whatever it is told: that is the action stored for
    /// it, and the window records who was held (kickoffs hold all but one robot).
    /// A window cut short by a goal just after a window boundary keeps its decisions (and the
    /// goal's reward) for the replay, however short it is.
    #[test]
    fn a_short_window_reaches_the_replay() {
        let mut cfg = TrainConfig::quick();
        cfg.envs = 1;
        cfg.eval.every = 0;
        let dir = std::env::temp_dir().join(format!("runner-short-{}", std::process::id()));
        let mut run = Run::new(cfg, &dir, &Device::Cpu).expect("run").quiet();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut w = Window::random(&mut rng, 2);
        w.team_reward[1] = 100.0;
        run.finish_windows(vec![w.clone(), Window::random(&mut rng, 1)]);
        assert_eq!(run.st.replay.len(), 2, "both short windows kept");
        assert!(run.st.replay.windows().iter().any(|(_, ep)| **ep == w));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_frozen_robots_stored_action_is_the_stop_it_played() {
        let mut cfg = TrainConfig::quick();
        cfg.envs = 2;
        cfg.eval.every = 0;
        cfg.selfplay.opponent = OpponentSpec::Scripted;
        let dir = std::env::temp_dir().join(format!("runner-frozen-{}", std::process::id()));
        let mut run = Run::new(cfg, &dir, &Device::Cpu).expect("run").quiet();
        let opp = run.opponent();
        while run.st.replay.len() < 4 {
            run.step(&opp, u64::MAX).expect("steps");
        }
        let (mut held, mut free_moves) = (0, 0);
        for (_, ep) in run.st.replay.windows() {
            assert_eq!(ep.active.len(), (ep.len + 1) * ROBOTS_PER_TEAM);
            for s in 0..ep.len {
                for slot in 0..ROBOTS_PER_TEAM {
                    let a = ep.actions[s * ROBOTS_PER_TEAM + slot];
                    if !ep.is_active(s, slot) {
                        assert_eq!(a as u32, STOP_ACTION, "held robot {slot} at {s}");
                        held += 1;
                    } else if a as u32 != STOP_ACTION {
                        free_moves += 1;
                    }
                }
            }
        }
        // the first window starts at a kickoff; ε = 1 at the start: free robots move at random
        assert!(
            held > 0 && free_moves > 0,
            "held {held}, free moves {free_moves}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
