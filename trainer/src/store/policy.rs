//! Policy snapshots: the acting networks of a run alone (no optimizer, replay or mixer), small
//! enough to keep every one of them. A run keeps one every `policy_every` windows under
//! `RUN/policies/<windows>/` and its last at the end of the run; `eval` loads a snapshot
//! wherever it loads a checkpoint (docs/trainer.md, policy snapshots).
//!
//! A snapshot is a directory of two files, `agents.safetensors` and `policy.json` (the algorithm,
//! the agent kind and sizes, the windows trained, the weights' length and FNV-1a hash), written
//! into a temporary sibling directory that is renamed into place: a reader sees a whole
//! snapshot or none.

use std::path::{Path, PathBuf};

use candle_core::Device;
use serde::{Deserialize, Serialize};

use crate::error::IoContext;
use crate::learners::{agents_from, save_agents};
use crate::nets::agents::AgentSet;
use crate::nets::qnet::AgentKind;
use crate::nets::NetConfig;
use crate::store::checkpoint::{fnv1a, write_atomic};
use crate::tensor_dict::TensorDict;

const FORMAT: u32 = 1;
const WEIGHTS: &str = "agents.safetensors";
const META: &str = "policy.json";

/// What `policy.json` says of a snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyMeta {
    pub format: u32,
    pub algo: String,
    pub agent: AgentKind,
    pub net: NetConfig,
    /// Training windows collected when it was taken.
    pub windows: u64,
    pub weights_len: u64,
    pub weights_fnv: u64,
}

/// Is `dir` a policy snapshot (it has a `policy.json`)?
pub fn is_policy(dir: &Path) -> bool {
    dir.join(META).is_file()
}

/// Writes the snapshot of `agents` to `dir` (replacing one there), whole or not at all.
pub fn save(
    dir: &Path,
    algo: &str,
    windows: u64,
    net: &NetConfig,
    agents: &AgentSet,
) -> crate::Result<()> {
    let parent = dir
        .parent()
        .ok_or_else(|| crate::Error::policy(dir, "no parent directory"))?;
    std::fs::create_dir_all(parent).io("creating", parent)?;
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| crate::Error::policy(dir, "not a directory name"))?;
    let tmp = parent.join(format!(".{name}.tmp"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).io("removing", &tmp)?;
    }
    std::fs::create_dir_all(&tmp).io("creating", &tmp)?;
    let mut d = TensorDict::default();
    save_agents(&mut d, "agents", agents)?;
    let w = tmp.join(WEIGHTS);
    candle_core::safetensors::save(&d.0, &w)?;
    let bytes = std::fs::read(&w).io("reading", &w)?;
    std::fs::File::open(&w)
        .and_then(|f| f.sync_all())
        .io("syncing", &w)?;
    let meta = PolicyMeta {
        format: FORMAT,
        algo: algo.into(),
        agent: agents.net.shape.kind,
        net: net.clone(),
        windows,
        weights_len: bytes.len() as u64,
        weights_fnv: fnv1a(&bytes),
    };
    write_atomic(
        &tmp.join(META),
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).io("removing", dir)?;
    }
    std::fs::rename(&tmp, dir).io(format!("renaming {} to", tmp.display()), dir)?;
    if let Ok(f) = std::fs::File::open(parent) {
        let _ = f.sync_all();
    }
    Ok(())
}

/// Reads and verifies the snapshot in `dir`: its networks and what `policy.json` says.
pub fn load(dir: &Path) -> crate::Result<(AgentSet, PolicyMeta)> {
    let refuse = |reason: String| crate::Error::policy(dir, reason);
    let text = std::fs::read_to_string(dir.join(META))
        .map_err(|e| refuse(format!("no readable {META} ({e})")))?;
    let meta: PolicyMeta =
        serde_json::from_str(&text).map_err(|e| refuse(format!("{META} is corrupt ({e})")))?;
    if meta.format != FORMAT {
        return Err(refuse(format!(
            "format {} (this build reads {FORMAT})",
            meta.format
        )));
    }
    let bytes = std::fs::read(dir.join(WEIGHTS)).map_err(|e| refuse(format!("{WEIGHTS}: {e}")))?;
    if bytes.len() as u64 != meta.weights_len || fnv1a(&bytes) != meta.weights_fnv {
        return Err(refuse(format!(
            "{WEIGHTS} does not match {META} (torn or edited)"
        )));
    }
    let tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
        .map_err(|e| refuse(format!("{WEIGHTS}: {e}")))?;
    // the template's weights are overwritten at once: any seed will do
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let template = AgentSet::new(meta.agent, &meta.net, &mut rng);
    let agents = agents_from(&TensorDict(tensors), &template).map_err(|e| refuse(e.to_string()))?;
    Ok((agents, meta))
}

/// Where a run keeps the snapshot taken at `windows`.
pub fn snapshot_dir(run: &Path, windows: u64) -> PathBuf {
    run.join("policies").join(format!("{windows:08}"))
}

/// The snapshots a run kept, by the windows they were taken at (oldest first).
pub fn list(run: &Path) -> crate::Result<Vec<(u64, PathBuf)>> {
    let root = run.join("policies");
    let mut out = Vec::new();
    let entries = match std::fs::read_dir(&root) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(e).io("reading", &root),
    };
    for entry in entries {
        let entry = entry.io("reading", &root)?;
        let path = entry.path();
        let Some(w) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<u64>().ok())
        else {
            continue;
        };
        if is_policy(&path) {
            out.push((w, path));
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn agents() -> (AgentSet, NetConfig) {
        let net = NetConfig {
            hidden: 8,
            rnn: 4,
            head: 4,
            ..NetConfig::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        (AgentSet::new(AgentKind::Drqn, &net, &mut rng), net)
    }

    #[test]
    fn a_snapshot_reads_back_and_a_torn_one_is_refused_with_its_path() {
        let dir = std::env::temp_dir().join(format!("policy_test_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (a, net) = agents();
        let p = snapshot_dir(&dir, 1500);
        save(&p, "tshct", 1500, &net, &a).expect("saved");
        save(&snapshot_dir(&dir, 300), "tshct", 300, &net, &a).expect("saved");
        let (b, meta) = load(&p).expect("loads");
        assert_eq!(b.params, a.params);
        assert_eq!((meta.windows, meta.agent), (1500, AgentKind::Drqn));
        let listed: Vec<u64> = list(&dir).expect("lists").iter().map(|x| x.0).collect();
        assert_eq!(listed, vec![300, 1500]);
        // one flipped byte in the weights: refused, naming the directory
        let w = p.join(WEIGHTS);
        let mut bytes = std::fs::read(&w).expect("read");
        let k = bytes.len() - 3;
        bytes[k] ^= 0x40;
        std::fs::write(&w, &bytes).expect("write");
        let err = load(&p).expect_err("torn").to_string();
        assert!(
            err.contains(&p.display().to_string()) && err.contains("torn"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
