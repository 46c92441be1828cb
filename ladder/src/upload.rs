//! Uploaded policies: a tar (plain or gzip) or zip of the folder `eval match` loads
//! (`policy.json` and `agents.safetensors`, at the archive's top or in its one folder),
//! unpacked with limits, loaded and played for a few frames before it is accepted; then moved
//! into the ladder's data folder whole or not at all.

use std::io::{Cursor, Read};
use std::path::{Component, Path, PathBuf};

use soccer_world::{BuiltIn, WorldConfig};
use trainer::{play_games, Policy};

/// Files an archive may hold, and bytes unpacked in all.
const MAX_FILES: usize = 64;
const MAX_UNPACKED: u64 = 256 << 20;

/// Why an upload was refused (its text is what the uploader reads).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

fn refuse(s: impl Into<String>) -> Refused {
    Refused(s.into())
}

/// A relative path without `..`, root or prefix parts.
fn safe(name: &str) -> Result<PathBuf, Refused> {
    let p = Path::new(name);
    if p.components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(refuse(format!(
            "the archive's entry {name:?} leaves its folder"
        )));
    }
    Ok(p.to_path_buf())
}

/// Unpacks `bytes` into `dir` (which must exist and be empty).
pub fn unpack(bytes: &[u8], dir: &Path) -> Result<(), Refused> {
    let mut total = 0u64;
    let mut files = 0usize;
    let mut put = |name: &str, is_dir: bool, r: &mut dyn Read| -> Result<(), Refused> {
        let rel = safe(name)?;
        let path = dir.join(&rel);
        if is_dir {
            return std::fs::create_dir_all(&path).map_err(|e| refuse(format!("{name}: {e}")));
        }
        files += 1;
        if files > MAX_FILES {
            return Err(refuse(format!(
                "more than {MAX_FILES} files in the archive"
            )));
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| refuse(format!("{name}: {e}")))?;
        }
        let mut out = std::fs::File::create(&path).map_err(|e| refuse(format!("{name}: {e}")))?;
        let left = MAX_UNPACKED - total;
        let n = std::io::copy(&mut r.take(left + 1), &mut out)
            .map_err(|e| refuse(format!("reading {name} from the archive: {e}")))?;
        total += n;
        if total > MAX_UNPACKED {
            return Err(refuse(format!(
                "the archive unpacks to more than {MAX_UNPACKED} bytes"
            )));
        }
        Ok(())
    };
    if bytes.starts_with(b"PK\x03\x04") {
        let mut z = zip::ZipArchive::new(Cursor::new(bytes))
            .map_err(|e| refuse(format!("not a readable zip: {e}")))?;
        for i in 0..z.len() {
            let mut f = z
                .by_index(i)
                .map_err(|e| refuse(format!("zip entry {i}: {e}")))?;
            let name = f
                .name()
                .map_err(|e| refuse(format!("zip entry {i}'s name: {e}")))?
                .to_string();
            let is_dir = f.is_dir();
            put(&name, is_dir, &mut f)?;
        }
        return Ok(());
    }
    let reader: Box<dyn Read> = if bytes.starts_with(&[0x1f, 0x8b]) {
        Box::new(flate2::read::GzDecoder::new(Cursor::new(bytes)))
    } else {
        Box::new(Cursor::new(bytes))
    };
    let mut t = tar::Archive::new(reader);
    let entries = t
        .entries()
        .map_err(|e| refuse(format!("not a tar, tar.gz or zip archive: {e}")))?;
    let mut any = false;
    for e in entries {
        let mut e = e.map_err(|e| refuse(format!("not a tar, tar.gz or zip archive: {e}")))?;
        let kind = e.header().entry_type();
        let name = e
            .path()
            .map_err(|e| refuse(format!("a tar entry's name: {e}")))?
            .to_string_lossy()
            .to_string();
        match kind {
            tar::EntryType::Regular | tar::EntryType::Continuous => put(&name, false, &mut e)?,
            tar::EntryType::Directory => put(&name, true, &mut e)?,
            // pax and GNU headers carry names and times; links and devices are refused
            tar::EntryType::XHeader
            | tar::EntryType::XGlobalHeader
            | tar::EntryType::GNULongName => {}
            other => {
                return Err(refuse(format!(
                    "the archive's entry {name:?} is a {other:?}, not a file"
                )))
            }
        }
        any = true;
    }
    if !any {
        return Err(refuse("not a tar, tar.gz or zip archive (no entries)"));
    }
    Ok(())
}

/// The policy folder inside an unpacked archive: `dir` itself or its one sub-folder.
pub fn policy_dir(dir: &Path) -> Result<PathBuf, Refused> {
    if trainer::is_policy(dir) {
        return Ok(dir.to_path_buf());
    }
    let subs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| refuse(e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    match subs.as_slice() {
        [one] if trainer::is_policy(one) => Ok(one.clone()),
        _ => Err(refuse(
            "no policy.json at the archive's top or in its one folder: upload the folder \
             `eval match` loads (a run's policy/ or policies/<windows>/)",
        )),
    }
}

/// Loads the policy at `dir` and plays it a few frames against the idle team on `world`.
pub fn validate(dir: &Path, world: &WorldConfig) -> Result<(), Refused> {
    let agents =
        eval::load_agents(dir).map_err(|e| refuse(format!("not a loadable policy: {e}")))?;
    play_games(
        &Policy::Agents(Box::new(agents)),
        &Policy::BuiltIn(BuiltIn::Idle),
        1,
        0.0,
        world,
        0,
    )
    .map_err(|e| refuse(format!("the policy does not play: {e}")))?;
    Ok(())
}

/// Unpacks, finds, validates and stores an upload as `dest` (replacing what was there, whole
/// or not at all); `scratch` is an empty folder on the same file system, removed afterwards.
pub fn accept(
    bytes: &[u8],
    scratch: &Path,
    dest: &Path,
    world: &WorldConfig,
) -> Result<(), Refused> {
    let r = (|| {
        std::fs::create_dir_all(scratch).map_err(|e| refuse(e.to_string()))?;
        unpack(bytes, scratch)?;
        let found = policy_dir(scratch)?;
        validate(&found, world)?;
        let old = dest.with_extension("old");
        let _ = std::fs::remove_dir_all(&old);
        if dest.exists() {
            std::fs::rename(dest, &old).map_err(|e| refuse(format!("storing: {e}")))?;
        }
        if let Some(p) = dest.parent() {
            std::fs::create_dir_all(p).map_err(|e| refuse(format!("storing: {e}")))?;
        }
        std::fs::rename(&found, dest).map_err(|e| refuse(format!("storing: {e}")))?;
        let _ = std::fs::remove_dir_all(&old);
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(scratch);
    r
}
