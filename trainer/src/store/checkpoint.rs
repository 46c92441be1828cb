//! Checkpoints: weights and optimizer moments as safetensors, the rest of the run (counters,
//! RNGs, games, replay) as bincode, and a manifest with each file's length and hash written
//! last. A checkpoint is atomic as a whole: it is written into `RUN/checkpoint.new/` (every
//! file and the directory fsynced), the current `RUN/checkpoint/` is renamed to
//! `checkpoint.old/`, the new one renamed into its place, the run directory fsynced, and only
//! then the old one removed. A kill at any instant leaves `checkpoint/` whole, or (between
//! the two renames) `checkpoint.old/` whole, and `load` finds whichever is there. A corrupt or
//! mismatched checkpoint is refused with its path.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::Device;
use serde::{Deserialize, Serialize};

use crate::error::IoContext;
use crate::tensor_dict::TensorDict;

/// FNV-1a 64 of `bytes`: enough to tell a torn or edited file.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Writes `bytes` to `path` atomically (temporary file, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> crate::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp).io("creating", &tmp)?;
        f.write_all(bytes).io("writing", &tmp)?;
        f.sync_all().io("syncing", &tmp)?;
    }
    std::fs::rename(&tmp, path).io(format!("renaming {} to", tmp.display()), path)?;
    Ok(())
}

/// What a checkpoint directory holds, written last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub algo: String,
    pub windows: u64,
    pub files: Vec<(String, u64, u64)>,
}

const FORMAT: u32 = 1;
const WEIGHTS: &str = "weights.safetensors";
const STATE: &str = "state.bin";
const MANIFEST: &str = "manifest.json";

/// The current checkpoint of run directory `run`, its previous one, and the one being written.
const CURRENT: &str = "checkpoint";
const PREVIOUS: &str = "checkpoint.old";
const PARTIAL: &str = "checkpoint.new";

/// Fsyncs a directory, so that the renames inside it survive a power cut (a no-op where the
/// platform cannot open a directory).
fn sync_dir(dir: &Path) -> crate::Result<()> {
    #[cfg(unix)]
    std::fs::File::open(dir)
        .and_then(|f| f.sync_all())
        .io("syncing", dir)?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// A test hook: with `TRAINER_FAULT_SAVE=k` in the environment the process aborts at the k-th
/// step of its checkpoint saves (counted over the whole process, 1-based), as a kill would.
fn fault_point() {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::OnceLock;
    static AT: OnceLock<Option<u64>> = OnceLock::new();
    static STEP: AtomicU64 = AtomicU64::new(0);
    let at = AT.get_or_init(|| {
        std::env::var("TRAINER_FAULT_SAVE")
            .ok()
            .and_then(|v| v.parse().ok())
    });
    if let Some(at) = at {
        if STEP.fetch_add(1, Ordering::SeqCst) + 1 == *at {
            std::process::abort();
        }
    }
}

/// Steps of one save at which `TRAINER_FAULT_SAVE` can stop it.
pub const SAVE_STEPS: u64 = 8;

/// Writes `bytes` to `path` and fsyncs it.
fn write_synced(path: &Path, bytes: &[u8]) -> crate::Result<()> {
    use std::io::Write;
    let mut f = std::fs::File::create(path).io("creating", path)?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .io("writing", path)
}

/// Writes a checkpoint of the run in `run` (as `run/checkpoint/`), atomically as a whole.
pub fn save(
    run: &Path,
    algo: &str,
    windows: u64,
    weights: &TensorDict,
    state: &[u8],
) -> crate::Result<()> {
    save_fenced(run, algo, windows, weights, state, &|| Ok(()))
}

/// [`save`], with `fence` asked before anything is written and again right before the renames
/// that replace the current checkpoint: an error from it (a lost lease, `store::lease`) stops
/// the save with the run folder as it was.
pub fn save_fenced(
    run: &Path,
    algo: &str,
    windows: u64,
    weights: &TensorDict,
    state: &[u8],
    fence: &dyn Fn() -> crate::Result<()>,
) -> crate::Result<()> {
    fence()?;
    std::fs::create_dir_all(run).io("creating", run)?;
    let (current, previous, partial) = (run.join(CURRENT), run.join(PREVIOUS), run.join(PARTIAL));
    if partial.exists() {
        // a save that was killed: never complete, never read
        std::fs::remove_dir_all(&partial).io("removing", &partial)?;
    }
    std::fs::create_dir(&partial).io("creating", &partial)?;
    let wpath = partial.join(WEIGHTS);
    candle_core::safetensors::save(&weights.0, &wpath)?;
    std::fs::File::open(&wpath)
        .and_then(|f| f.sync_all())
        .io("syncing", &wpath)?;
    let wbytes = std::fs::read(&wpath).io("reading", &wpath)?;
    fault_point();
    write_synced(&partial.join(STATE), state)?;
    fault_point();
    let manifest = Manifest {
        format: FORMAT,
        algo: algo.into(),
        windows,
        files: vec![
            (WEIGHTS.into(), wbytes.len() as u64, fnv1a(&wbytes)),
            (STATE.into(), state.len() as u64, fnv1a(state)),
        ],
    };
    write_synced(
        &partial.join(MANIFEST),
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )?;
    fault_point();
    sync_dir(&partial)?;
    fault_point();
    fence()?;
    if current.exists() {
        if previous.exists() {
            // left by a save killed after its second rename: `current` is newer and whole
            std::fs::remove_dir_all(&previous).io("removing", &previous)?;
        }
        std::fs::rename(&current, &previous)
            .io(format!("renaming {} to", current.display()), &previous)?;
    }
    fault_point();
    std::fs::rename(&partial, &current)
        .io(format!("renaming {} to", partial.display()), &current)?;
    fault_point();
    sync_dir(run)?;
    fault_point();
    if previous.exists() {
        std::fs::remove_dir_all(&previous).io("removing", &previous)?;
    }
    fault_point();
    Ok(())
}

/// The checkpoint directory `load` reads for `path`: `path` itself when it holds a manifest,
/// else the run's `checkpoint/`, else (a save killed between its renames) `checkpoint.old/`;
/// `None` when the run has none yet.
pub fn find(path: &Path) -> Option<PathBuf> {
    [path.to_path_buf(), path.join(CURRENT), path.join(PREVIOUS)]
        .into_iter()
        .find(|d| d.join(MANIFEST).exists() || (d.ends_with(CURRENT) && d.is_dir()))
}

/// Removes every checkpoint of the run in `run` (a fresh run in an old directory).
pub fn clear(run: &Path) -> crate::Result<()> {
    for name in [CURRENT, PREVIOUS, PARTIAL] {
        let d = run.join(name);
        if d.exists() {
            std::fs::remove_dir_all(&d).io("removing", &d)?;
        }
    }
    Ok(())
}

/// A checkpoint read back and verified.
#[derive(Debug)]
pub struct Loaded {
    pub manifest: Manifest,
    pub weights: TensorDict,
    pub state: Vec<u8>,
    pub dir: PathBuf,
}

/// Reads and verifies the checkpoint of `path` (a run directory or a checkpoint directory).
pub fn load(path: &Path) -> crate::Result<Loaded> {
    let dir = find(path).unwrap_or_else(|| path.join(CURRENT));
    let refuse = |reason: String| crate::Error::checkpoint(&dir, reason);
    let text = std::fs::read_to_string(dir.join(MANIFEST))
        .map_err(|e| refuse(format!("no readable {MANIFEST} ({e})")))?;
    let manifest: Manifest =
        serde_json::from_str(&text).map_err(|e| refuse(format!("{MANIFEST} is corrupt ({e})")))?;
    if manifest.format != FORMAT {
        return Err(refuse(format!(
            "format {} (this build reads {FORMAT})",
            manifest.format
        )));
    }
    let mut bytes = HashMap::new();
    for (name, len, hash) in &manifest.files {
        let b = std::fs::read(dir.join(name)).map_err(|e| refuse(format!("{name}: {e}")))?;
        if b.len() as u64 != *len || fnv1a(&b) != *hash {
            return Err(refuse(format!(
                "{name} does not match the manifest (torn or edited)"
            )));
        }
        bytes.insert(name.clone(), b);
    }
    let wbytes = bytes
        .remove(WEIGHTS)
        .ok_or_else(|| refuse(format!("{WEIGHTS} is not listed")))?;
    let tensors = candle_core::safetensors::load_buffer(&wbytes, &Device::Cpu)
        .map_err(|e| refuse(format!("{WEIGHTS}: {e}")))?;
    let state = bytes
        .remove(STATE)
        .ok_or_else(|| refuse(format!("{STATE} is not listed")))?;
    Ok(Loaded {
        manifest,
        weights: TensorDict(tensors),
        state,
        dir,
    })
}
