//! The trainer's typed configuration: presets in `configs/*.toml`, every key checked
//! (`deny_unknown_fields`), then the CLI's overrides.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use soccer_world::WorldConfig;

use crate::nets::qnet::AgentKind;
use crate::nets::NetConfig;

/// The learning algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Two-stage heterogeneous centralized training (the paper's method).
    Tshct,
    /// Monotonic mixing over the five agents.
    Qmix,
    /// Sum of the five agents' Q values.
    Vdn,
    /// Counterfactual multi-agent policy gradients.
    Coma,
}

impl Algo {
    pub fn name(self) -> &'static str {
        match self {
            Algo::Tshct => "tshct",
            Algo::Qmix => "qmix",
            Algo::Vdn => "vdn",
            Algo::Coma => "coma",
        }
    }
}

/// How target networks follow the online ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum TargetUpdate {
    /// Copy every `every` collected windows (the same unit for every learner: a value learner
    /// updates every `update_every` windows, COMA every `batch`; docs/trainer.md).
    Hard { every: u64 },
    /// Polyak averaging with rate `tau` after every update.
    Soft { tau: f32 },
}

/// What TSHCT's stage 2 mixes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Stage2 {
    /// The agents' Q values run again after stage 1's step (the stages strictly in series: stage
    /// 2 learns on the networks stage 1 left).
    Fresh,
    /// The Q values stage 1 computed (the paper's words: the mixer "takes the values ...
    /// produced in training stage 1"): stage 2's gradient is taken at the networks before
    /// stage 1's step and applied after it; one forward pass fewer.
    Reuse,
}

/// Learning hyper-parameters (paper defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnConfig {
    pub lr: f32,
    pub gamma: f32,
    pub batch: usize,
    pub replay: usize,
    pub target: TargetUpdate,
    pub grad_clip: f32,
    pub double_q: bool,
    /// c in the role target `r_role + c·r_team` (paper 0, authors' code 0.33).
    pub team_coef: f32,
    /// TSHCT: what stage 2 mixes (`fresh` Q values after stage 1's step, or stage 1's `reuse`d).
    pub stage2: Stage2,
    /// One training update after every this many collected windows.
    pub update_every: u64,
    /// Windows shorter than this are dropped (default 1: every window with a decision is kept,
    /// so a goal just after a window boundary reaches the replay with its reward).
    pub min_window: usize,
    /// Rewards are multiplied by this before learning (1 = as the world pays them).
    pub reward_scale: f32,
    /// COMA: λ of the critic's TD(λ) targets.
    pub td_lambda: f32,
    /// COMA: critic learning rate.
    pub critic_lr: f32,
    /// Off-policy learners: an update runs while the games go on with the policy from before
    /// it (both cores busy); off: collect, then learn, in turn.
    pub overlap: bool,
    /// Value methods under hard target copies: keep the target networks' Q values of each
    /// replay window until the next copy (~16 KB a window with the paper's nets) instead of
    /// running the target networks over every batch. The same numbers either way on AVX-512
    /// (every product sums each row on its own); off saves the memory.
    pub cache_targets: bool,
}

impl Default for LearnConfig {
    fn default() -> Self {
        LearnConfig {
            lr: 4e-5,
            gamma: 0.99,
            batch: 64,
            replay: 5000,
            target: TargetUpdate::Hard { every: 16000 },
            grad_clip: 10.0,
            double_q: true,
            team_coef: 0.33,
            stage2: Stage2::Fresh,
            update_every: 1,
            min_window: 1,
            reward_scale: 1.0,
            td_lambda: 0.8,
            critic_lr: 5e-4,
            overlap: true,
            cache_targets: true,
        }
    }
}

/// ε-greedy exploration: from `start`, minus `decrement` every `every` decisions, down to
/// `floor`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Epsilon {
    pub start: f32,
    pub floor: f32,
    pub decrement: f32,
    pub every: u64,
}

impl Default for Epsilon {
    fn default() -> Self {
        Epsilon {
            start: 1.0,
            floor: 0.05,
            decrement: 0.025,
            every: 10_000,
        }
    }
}

impl Epsilon {
    /// ε after `decisions` learner decisions.
    pub fn at(&self, decisions: u64) -> f32 {
        (self.start - self.decrement * (decisions / self.every.max(1)) as f32).max(self.floor)
    }
}

/// Who plays against the learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OpponentSpec {
    /// Frozen snapshots of the learner, from a pool, on a schedule.
    SelfPlay,
    Scripted,
    Random,
    Idle,
    /// A saved checkpoint of any algorithm.
    Checkpoint(PathBuf),
    /// A client in any language that joins the away team of the matches on the servers
    /// (`--server` only; the trainer prints the seats, `--join-cmd` can start the client).
    Remote,
}

/// Self-play: snapshot and opponent-swap schedule (docs/trainer.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SelfPlayConfig {
    pub opponent: OpponentSpec,
    /// Take a frozen snapshot of the learner every this many windows.
    pub snapshot_every: u64,
    /// Windows at which the opponent is replaced by the snapshot of `lag` windows before.
    pub schedule: Vec<u64>,
    pub lag: u64,
    /// Past snapshots kept; they take turns as the opponent, one game each.
    pub pool: usize,
    /// Until the first swap the opponent is this built-in team.
    pub warmup_opponent: WarmupOpponent,
    /// Keep the warm-up team in the rotation after the first swap: it takes its turn beside
    /// the snapshots (off in the paper's presets: snapshots only).
    pub keep_warmup: bool,
}

/// The opponent before the first self-play snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WarmupOpponent {
    Scripted,
    Random,
    Idle,
}

impl Default for SelfPlayConfig {
    fn default() -> Self {
        let mut schedule = vec![5_000, 10_000];
        schedule.extend((2..=15).map(|k| k * 10_000));
        SelfPlayConfig {
            opponent: OpponentSpec::SelfPlay,
            snapshot_every: 1000,
            schedule,
            lag: 1000,
            pool: 5,
            warmup_opponent: WarmupOpponent::Scripted,
            keep_warmup: false,
        }
    }
}

/// Evaluation against a fixed opponent during training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Evaluate every this many windows (0: only at the end).
    pub every: u64,
    pub games: usize,
    /// Minutes per evaluation game (a full game is 10).
    pub minutes: f32,
    /// After the last window, a match of this many games against the scripted team, half of
    /// them at home (`eval match --both-ways`), printed with its intervals and written to
    /// `RUN/final_match.json`; 0: none.
    pub final_games: usize,
    /// Minutes per game of that match.
    pub final_minutes: f32,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            every: 1000,
            games: 10,
            minutes: 10.0,
            final_games: 0,
            final_minutes: 10.0,
        }
    }
}

/// Everything a training run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub algo: Algo,
    pub agent: AgentKind,
    pub seed: u64,
    /// Training windows to collect (`episodes`, the paper's word for a window, is read too).
    #[serde(alias = "episodes")]
    pub windows: u64,
    /// Games stepped in parallel.
    pub envs: usize,
    /// Write a metrics line every this many windows.
    pub log_every: u64,
    /// Write a checkpoint every this many windows.
    pub checkpoint_every: u64,
    /// Keep a policy snapshot (the acting networks alone, `RUN/policies/<windows>/`) every
    /// this many windows; 0: only the final one.
    pub policy_every: u64,
    pub world: WorldConfig,
    pub net: NetConfig,
    pub learn: LearnConfig,
    pub explore: Epsilon,
    pub selfplay: SelfPlayConfig,
    pub eval: EvalConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            algo: Algo::Tshct,
            agent: AgentKind::Dueling,
            seed: 0,
            windows: 200_000,
            envs: 8,
            log_every: 100,
            checkpoint_every: 1000,
            policy_every: 0,
            world: WorldConfig::default(),
            net: NetConfig::default(),
            learn: LearnConfig::default(),
            explore: Epsilon::default(),
            selfplay: SelfPlayConfig::default(),
            eval: EvalConfig::default(),
        }
    }
}

/// A configuration that cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("config file {path}: {msg}")]
    File { path: PathBuf, msg: String },
    #[error("config `{key}`: {msg}")]
    Invalid { key: &'static str, msg: String },
}

impl TrainConfig {
    /// Reads a TOML preset; an unknown or mistyped key is named with its file.
    /// The quick preset (`configs/quick.toml`, built in): the default of `trainer train`.
    pub fn quick() -> TrainConfig {
        let text = include_str!("../../configs/quick.toml");
        // the preset is parsed by a unit test, so this cannot fail in a released binary
        toml::from_str(text).unwrap_or_else(|e| panic!("configs/quick.toml: {e}"))
    }

    pub fn from_file(path: &Path) -> Result<TrainConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.into(),
            msg: e.to_string(),
        })?;
        let cfg: TrainConfig = toml::from_str(&text).map_err(|e| ConfigError::File {
            path: path.into(),
            msg: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks what serde cannot.
    /// Windows collected between two updates: `batch` for the on-policy COMA, `update_every`
    /// for the value learners.
    pub fn windows_per_update(&self) -> u64 {
        match self.algo {
            Algo::Coma => self.learn.batch as u64,
            _ => self.learn.update_every.max(1),
        }
    }

    /// The target rule as the learners count it, in updates: a hard copy every `every`
    /// windows is one every `every / windows_per_update` updates (at least 1).
    pub fn target_in_updates(&self) -> TargetUpdate {
        match self.learn.target {
            TargetUpdate::Hard { every } => TargetUpdate::Hard {
                every: (every / self.windows_per_update()).max(1),
            },
            soft => soft,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, msg: &str| {
            Err(ConfigError::Invalid {
                key,
                msg: msg.into(),
            })
        };
        if self.envs == 0 {
            return bad("envs", "must be at least 1");
        }
        if self.learn.batch == 0 || self.learn.batch > self.learn.replay {
            return bad("learn.batch", "must be between 1 and learn.replay");
        }
        if !(0.0..=1.0).contains(&self.learn.gamma) {
            return bad("learn.gamma", "must be in 0..=1");
        }
        if !(self.learn.lr > 0.0 && self.learn.lr.is_finite()) {
            return bad("learn.lr", "must be positive");
        }
        if !(0.0..=1.0).contains(&self.learn.td_lambda) {
            return bad("learn.td_lambda", "must be in 0..=1");
        }
        for (key, m) in [
            ("eval.minutes", self.eval.minutes),
            ("eval.final_minutes", self.eval.final_minutes),
        ] {
            if !(m > 0.0 && m <= 120.0) {
                return bad(key, "must be in (0, 120] minutes");
            }
        }
        if self.eval.final_games > 10_000 {
            return bad("eval.final_games", "must be at most 10000");
        }
        if self.net.hidden == 0 || self.net.rnn == 0 {
            return bad("net", "layer sizes must be positive");
        }
        if let TargetUpdate::Hard { every: 0 } = self.learn.target {
            return bad("learn.target", "hard.every must be at least 1");
        }
        self.world.validate().map_err(|e| ConfigError::Invalid {
            key: "world",
            msg: e.to_string(),
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_names_the_key_and_file() {
        let dir = std::env::temp_dir().join(format!("cfgtest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp dir");
        let path = dir.join("bad.toml");
        std::fs::write(&path, "[learn]\nlrr = 0.1\n").expect("write");
        let err = TrainConfig::from_file(&path)
            .expect_err("refused")
            .to_string();
        assert!(err.contains("lrr") && err.contains("bad.toml"), "{err}");
    }

    #[test]
    fn presets_parse() {
        for name in [
            "quick",
            "paper/tshct",
            "paper/qmix",
            "paper/vdn",
            "paper/coma",
        ] {
            let path = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs"))
                .join(format!("{name}.toml"));
            TrainConfig::from_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        TrainConfig::quick()
            .validate()
            .expect("the built-in quick preset");
    }

    #[test]
    fn epsilon_schedule() {
        let e = Epsilon::default();
        assert_eq!(e.at(0), 1.0);
        assert!((e.at(10_000) - 0.975).abs() < 1e-6);
        assert_eq!(e.at(10_000_000), 0.05);
    }
}
