//! Checkpoints: weights and optimizer moments as safetensors, the rest of the run (counters,
//! RNGs, games, replay) as bincode, and a manifest with each file's length and hash written
//! last. Every file goes to a temporary name first and is renamed into place, so a kill leaves
//! the previous checkpoint whole. A corrupt or mismatched checkpoint is refused with its path.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// Named tensors of a checkpoint.
#[derive(Debug, Default)]
pub struct TensorDict(pub HashMap<String, Tensor>);

impl TensorDict {
    pub fn put_vec(&mut self, name: impl Into<String>, v: &[f32]) -> anyhow::Result<()> {
        self.0
            .insert(name.into(), Tensor::from_slice(v, v.len(), &Device::Cpu)?);
        Ok(())
    }

    pub fn put(&mut self, name: impl Into<String>, t: &Tensor) {
        self.0.insert(name.into(), t.clone());
    }

    pub fn get(&self, name: &str) -> anyhow::Result<&Tensor> {
        self.0
            .get(name)
            .with_context(|| format!("tensor `{name}` is missing"))
    }

    /// A flat f32 vector of the expected length.
    pub fn get_vec(&self, name: &str, len: usize) -> anyhow::Result<Vec<f32>> {
        let v: Vec<f32> = self.get(name)?.flatten_all()?.to_vec1()?;
        if v.len() != len {
            bail!(
                "tensor `{name}` has {} values, this network needs {len}",
                v.len()
            );
        }
        Ok(v)
    }
}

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
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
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

/// Writes a checkpoint into `dir`.
pub fn save(
    dir: &Path,
    algo: &str,
    windows: u64,
    weights: &TensorDict,
    state: &[u8],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let wtmp = dir.join("weights.tmp.safetensors");
    candle_core::safetensors::save(&weights.0, &wtmp)
        .with_context(|| format!("writing {}", wtmp.display()))?;
    let wbytes = std::fs::read(&wtmp)?;
    std::fs::rename(&wtmp, dir.join(WEIGHTS))?;
    write_atomic(&dir.join(STATE), state)?;
    let manifest = Manifest {
        format: FORMAT,
        algo: algo.into(),
        windows,
        files: vec![
            (WEIGHTS.into(), wbytes.len() as u64, fnv1a(&wbytes)),
            (STATE.into(), state.len() as u64, fnv1a(state)),
        ],
    };
    write_atomic(
        &dir.join(MANIFEST),
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )
}

/// A checkpoint read back and verified.
#[derive(Debug)]
pub struct Loaded {
    pub manifest: Manifest,
    pub weights: TensorDict,
    pub state: Vec<u8>,
    pub dir: PathBuf,
}

/// Reads and verifies the checkpoint in `dir` (a run directory or its `checkpoint/`).
pub fn load(dir: &Path) -> anyhow::Result<Loaded> {
    let dir = if dir.join(MANIFEST).exists() {
        dir.to_path_buf()
    } else {
        dir.join("checkpoint")
    };
    let refuse = |why: String| anyhow::anyhow!("checkpoint {} refused: {why}", dir.display());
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
