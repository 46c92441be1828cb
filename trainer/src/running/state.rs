//! A run's state besides the networks, and the record of it a checkpoint holds
//! (`state.bin`): the whole of it is serialisable, so that `--resume` continues bit-identically.

use std::borrow::Cow;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::learners::replay::{Replay, Window};
use crate::nets::agents::Actor;
use crate::running::acting::ActingState;
use crate::running::evaluate::Summary;
use crate::running::metrics::Recent;
use crate::running::opponents::Opponents;
use crate::store::checkpoint;

/// Everything of a run besides the networks. Its checkpoint (`state.bin`) is its `Record`.
pub(super) struct RunState {
    pub(super) config: TrainConfig,
    pub(super) windows: u64,
    pub(super) since_update: u64,
    pub(super) metrics_lines: u64,
    pub(super) next_log: u64,
    pub(super) next_eval: u64,
    pub(super) next_ckpt: u64,
    pub(super) next_snapshot: u64,
    pub(super) next_policy: u64,
    pub(super) rng_sample: ChaCha8Rng,
    pub(super) backend: Vec<u8>,
    /// What the games' decisions touch (`Acting` borrows it).
    pub(super) acting: ActingState,
    pub(super) replay: Replay,
    pub(super) opponents: Opponents,
    pub(super) last_eval: Option<Summary>,
    /// Every training-time evaluation game in order (learner's goals, opponent's).
    pub(super) eval_games: Vec<[u32; 2]>,
    /// The last evaluation is in the metrics file already (each is logged once, at the
    /// window count it was played at).
    pub(super) eval_logged: bool,
}

/// A run's state as its checkpoint holds it: the fields in the order checkpoints have always
/// had them (the acting state's among the rest), so that a checkpoint written before the
/// acting state was one struct resumes as it did. Borrowed when written, owned when read.
#[derive(Serialize, Deserialize)]
struct Record<'a> {
    config: Cow<'a, TrainConfig>,
    windows: u64,
    decisions: u64,
    frames: u64,
    since_update: u64,
    metrics_lines: u64,
    next_log: u64,
    next_eval: u64,
    next_ckpt: u64,
    next_snapshot: u64,
    next_policy: u64,
    rng_act: Cow<'a, ChaCha8Rng>,
    rng_sample: Cow<'a, ChaCha8Rng>,
    backend: Cow<'a, [u8]>,
    actor: Cow<'a, Actor>,
    opp_actor: Cow<'a, Actor>,
    open_windows: Cow<'a, [Window]>,
    replay: Cow<'a, Replay>,
    opponents: Cow<'a, Opponents>,
    recent: Cow<'a, Recent>,
    last_eval: Option<Summary>,
    eval_games: Cow<'a, [[u32; 2]]>,
    eval_logged: bool,
}

impl RunState {
    /// The checkpoint's bytes of this state.
    pub(super) fn to_bytes(&self) -> crate::Result<Vec<u8>> {
        let a = &self.acting;
        Ok(bincode::serialize(&Record {
            config: Cow::Borrowed(&self.config),
            windows: self.windows,
            decisions: a.decisions,
            frames: a.frames,
            since_update: self.since_update,
            metrics_lines: self.metrics_lines,
            next_log: self.next_log,
            next_eval: self.next_eval,
            next_ckpt: self.next_ckpt,
            next_snapshot: self.next_snapshot,
            next_policy: self.next_policy,
            rng_act: Cow::Borrowed(&a.rng),
            rng_sample: Cow::Borrowed(&self.rng_sample),
            backend: Cow::Borrowed(&self.backend),
            actor: Cow::Borrowed(&a.actor),
            opp_actor: Cow::Borrowed(&a.opp_actor),
            open_windows: Cow::Borrowed(&a.open_windows),
            replay: Cow::Borrowed(&self.replay),
            opponents: Cow::Borrowed(&self.opponents),
            recent: Cow::Borrowed(&a.recent),
            last_eval: self.last_eval,
            eval_games: Cow::Borrowed(&self.eval_games),
            eval_logged: self.eval_logged,
        })?)
    }

    /// The state a checkpoint's `state.bin` holds.
    pub(super) fn from_bytes(loaded: &checkpoint::Loaded) -> crate::Result<RunState> {
        let r: Record = bincode::deserialize(&loaded.state).map_err(|e| {
            crate::Error::checkpoint(&loaded.dir, format!("state.bin is corrupt ({e})"))
        })?;
        Ok(RunState {
            config: r.config.into_owned(),
            windows: r.windows,
            since_update: r.since_update,
            metrics_lines: r.metrics_lines,
            next_log: r.next_log,
            next_eval: r.next_eval,
            next_ckpt: r.next_ckpt,
            next_snapshot: r.next_snapshot,
            next_policy: r.next_policy,
            rng_sample: r.rng_sample.into_owned(),
            backend: r.backend.into_owned(),
            acting: ActingState {
                rng: r.rng_act.into_owned(),
                actor: r.actor.into_owned(),
                opp_actor: r.opp_actor.into_owned(),
                open_windows: r.open_windows.into_owned(),
                recent: r.recent.into_owned(),
                decisions: r.decisions,
                frames: r.frames,
            },
            replay: r.replay.into_owned(),
            opponents: r.opponents.into_owned(),
            last_eval: r.last_eval,
            eval_games: r.eval_games.into_owned(),
            eval_logged: r.eval_logged,
        })
    }
}
