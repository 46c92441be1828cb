//! Uploaded policies: a tar (plain or gzip) or zip of the folder `eval match` loads
//! (`policy.json` and `agents.safetensors`, at the archive's top or in its one folder),
//! unpacked with limits, its declared sizes checked against limits and against its weights
//! before anything is built from them, loaded and played for a few frames before it is
//! accepted; then stored as a new version of the entrant's policy, swapped in by one rename
//! (docs/ladder.md, limits).
//!
//! Every limit is a constant here and listed in docs/ladder.md. An archive is read twice when
//! it is a tar: first raw (no GNU long-name or pax header applied) to check every header's
//! size, kind and count without reading a body, then to unpack.

use std::collections::HashSet;
use std::io::{Cursor, Read};
use std::path::{Component, Path, PathBuf};

use soccer_world::{BuiltIn, WorldConfig, N_ACTIONS, OBS_DIM};
use trainer::{play_games, Policy};

/// Entries an archive may hold, directories and headers included.
pub const MAX_ENTRIES: usize = 64;
/// Bytes unpacked in all.
pub const MAX_UNPACKED: u64 = 64 << 20;
/// Bytes of one GNU long-name / long-link or pax header's body.
pub const MAX_HEADER_EXT: u64 = 4096;
/// Bytes of an entry's path, and its folders.
pub const MAX_PATH: usize = 255;
pub const MAX_DEPTH: usize = 8;
/// Bytes of `policy.json`.
pub const MAX_POLICY_JSON: u64 = 64 << 10;
/// The largest width `policy.json` may declare for a layer (hidden, rnn, head).
pub const MAX_NET_WIDTH: usize = 1024;
/// The parameters the declared sizes build may be at most this many times the floats the
/// weights file holds (plus `PARAM_SLACK`): sizes that do not fit their weights are refused
/// before a network is built from them.
pub const PARAM_FACTOR: u64 = 4;
pub const PARAM_SLACK: u64 = 1 << 16;
/// Decompressed bytes read from a compressed archive (headers and bodies together).
pub const MAX_STREAM: u64 = MAX_UNPACKED + (4 << 20);

/// Why an upload was refused (its text is what the uploader reads).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

fn refuse(s: impl Into<String>) -> Refused {
    Refused(s.into())
}

/// A relative path without `..`, root or prefix parts, of bounded length and depth.
fn safe(name: &str) -> Result<PathBuf, Refused> {
    if name.len() > MAX_PATH {
        return Err(refuse(format!(
            "an entry's path is {} bytes; at most {MAX_PATH}",
            name.len()
        )));
    }
    let p = Path::new(name);
    if p.components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(refuse(format!(
            "the archive's entry {name:?} leaves its folder"
        )));
    }
    let clean: PathBuf = p
        .components()
        .filter(|c| matches!(c, Component::Normal(_)))
        .collect();
    if clean.components().count() > MAX_DEPTH {
        return Err(refuse(format!(
            "the archive's entry {name:?} is more than {MAX_DEPTH} folders deep"
        )));
    }
    Ok(clean)
}

/// Counts entries and unpacked bytes, refuses duplicates, writes files.
struct Unpacker<'a> {
    dir: &'a Path,
    entries: usize,
    total: u64,
    seen: HashSet<PathBuf>,
}

impl Unpacker<'_> {
    fn count(&mut self) -> Result<(), Refused> {
        self.entries += 1;
        if self.entries > MAX_ENTRIES {
            return Err(refuse(format!(
                "more than {MAX_ENTRIES} entries in the archive (directories and headers count)"
            )));
        }
        Ok(())
    }

    /// Checks an entry before its body is read: its path, and its declared size.
    fn check(&mut self, name: &str, is_dir: bool, size: u64) -> Result<PathBuf, Refused> {
        self.count()?;
        let rel = safe(name)?;
        if !is_dir {
            if rel.as_os_str().is_empty() {
                return Err(refuse(format!("the archive's entry {name:?} has no name")));
            }
            if !self.seen.insert(rel.clone()) {
                return Err(refuse(format!("the archive holds {name:?} more than once")));
            }
            if self.total.saturating_add(size) > MAX_UNPACKED {
                return Err(refuse(format!(
                    "the archive unpacks to more than {MAX_UNPACKED} bytes ({name:?} declares {size})"
                )));
            }
        }
        Ok(rel)
    }

    fn put(
        &mut self,
        name: &str,
        is_dir: bool,
        size: u64,
        r: &mut dyn Read,
    ) -> Result<(), Refused> {
        let rel = self.check(name, is_dir, size)?;
        let path = self.dir.join(&rel);
        if is_dir {
            return std::fs::create_dir_all(&path).map_err(|e| refuse(format!("{name}: {e}")));
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| refuse(format!("{name}: {e}")))?;
        }
        let mut out = std::fs::File::create(&path).map_err(|e| refuse(format!("{name}: {e}")))?;
        let left = MAX_UNPACKED - self.total;
        let n = std::io::copy(&mut r.take(left + 1), &mut out)
            .map_err(|e| refuse(format!("reading {name} from the archive: {e}")))?;
        self.total += n;
        if self.total > MAX_UNPACKED {
            return Err(refuse(format!(
                "the archive unpacks to more than {MAX_UNPACKED} bytes"
            )));
        }
        if n != size {
            return Err(refuse(format!(
                "the archive's entry {name:?} is truncated ({n} of {size} bytes)"
            )));
        }
        Ok(())
    }
}

/// A reader of the archive's (decompressed) bytes, at most `MAX_STREAM` of them.
fn stream(bytes: &[u8]) -> Box<dyn Read + '_> {
    if bytes.starts_with(&[0x1f, 0x8b]) {
        Box::new(flate2::read::GzDecoder::new(Cursor::new(bytes)).take(MAX_STREAM))
    } else {
        Box::new(Cursor::new(bytes))
    }
}

fn not_an_archive(e: impl std::fmt::Display) -> Refused {
    refuse(format!("not a tar, tar.gz or zip archive: {e}"))
}

/// The raw pass over a tar: every header's kind, size and count, no body read.
fn check_tar_headers(bytes: &[u8]) -> Result<(), Refused> {
    let mut t = tar::Archive::new(stream(bytes));
    let entries = t.entries().map_err(not_an_archive)?.raw(true);
    let (mut n, mut total) = (0usize, 0u64);
    for e in entries {
        let e = e.map_err(not_an_archive)?;
        let h = e.header();
        let size = h.entry_size().map_err(not_an_archive)?;
        n += 1;
        if n > MAX_ENTRIES {
            return Err(refuse(format!(
                "more than {MAX_ENTRIES} entries in the archive (directories and headers count)"
            )));
        }
        match h.entry_type() {
            tar::EntryType::XHeader
            | tar::EntryType::XGlobalHeader
            | tar::EntryType::GNULongName
            | tar::EntryType::GNULongLink => {
                if size > MAX_HEADER_EXT {
                    return Err(refuse(format!(
                        "a {:?} header of {size} bytes; at most {MAX_HEADER_EXT}",
                        h.entry_type()
                    )));
                }
            }
            tar::EntryType::Regular | tar::EntryType::Continuous => {
                total = total.saturating_add(size);
                if total > MAX_UNPACKED {
                    return Err(refuse(format!(
                        "the archive unpacks to more than {MAX_UNPACKED} bytes (declared)"
                    )));
                }
            }
            tar::EntryType::Directory => {}
            other => {
                return Err(refuse(format!(
                    "the archive holds a {other:?} entry, not a file or folder (links and \
                     devices are refused)"
                )))
            }
        }
    }
    if n == 0 {
        return Err(refuse("not a tar, tar.gz or zip archive (no entries)"));
    }
    Ok(())
}

/// Unpacks `bytes` into `dir` (which must exist and be empty).
pub fn unpack(bytes: &[u8], dir: &Path) -> Result<(), Refused> {
    let mut u = Unpacker {
        dir,
        entries: 0,
        total: 0,
        seen: HashSet::new(),
    };
    if bytes.starts_with(b"PK\x03\x04") || bytes.starts_with(b"PK\x05\x06") {
        let mut z = zip::ZipArchive::new(Cursor::new(bytes))
            .map_err(|e| refuse(format!("not a readable zip: {e}")))?;
        if z.len() > MAX_ENTRIES {
            return Err(refuse(format!(
                "{} entries in the zip; at most {MAX_ENTRIES}",
                z.len()
            )));
        }
        for i in 0..z.len() {
            let mut f = z
                .by_index(i)
                .map_err(|e| refuse(format!("zip entry {i}: {e}")))?;
            let name = f
                .name()
                .map_err(|e| refuse(format!("zip entry {i}'s name: {e}")))?
                .to_string();
            if f.is_symlink() {
                return Err(refuse(format!(
                    "the zip's entry {name:?} is a link, not a file"
                )));
            }
            let (is_dir, size) = (f.is_dir(), f.size());
            u.put(&name, is_dir, if is_dir { 0 } else { size }, &mut f)?;
        }
        if u.entries == 0 {
            return Err(refuse("an empty zip"));
        }
        return Ok(());
    }
    check_tar_headers(bytes)?;
    let mut t = tar::Archive::new(stream(bytes));
    let entries = t.entries().map_err(not_an_archive)?;
    for e in entries {
        let mut e = e.map_err(not_an_archive)?;
        let kind = e.header().entry_type();
        let size = e.header().entry_size().map_err(not_an_archive)?;
        let name = e
            .path()
            .map_err(|e| refuse(format!("a tar entry's name: {e}")))?
            .to_string_lossy()
            .to_string();
        match kind {
            tar::EntryType::Regular | tar::EntryType::Continuous => {
                u.put(&name, false, size, &mut e)?
            }
            tar::EntryType::Directory => u.put(&name, true, 0, &mut e)?,
            // the raw pass refused every other kind; pax and GNU headers were applied
            tar::EntryType::XHeader
            | tar::EntryType::XGlobalHeader
            | tar::EntryType::GNULongName
            | tar::EntryType::GNULongLink => u.count()?,
            other => {
                return Err(refuse(format!(
                    "the archive's entry {name:?} is a {other:?}, not a file"
                )))
            }
        }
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

/// The parameters a network of the declared sizes has, at most (both agent kinds' layers).
fn params_at_most(net: &trainer::NetConfig) -> u64 {
    let (i, h, r, k, a) = (
        (OBS_DIM + N_ACTIONS) as u64,
        net.hidden as u64,
        net.rnn as u64,
        net.head as u64,
        N_ACTIONS as u64,
    );
    let one = i * h + h * h + 3 * r * (h + r) + 2 * r * k + k * (a + 1) + r * a;
    let biases = 2 * h + 6 * r + 2 * k + a + 1;
    // three roles' networks
    3 * (one + biases)
}

/// Checks `policy.json` against the limits and against the weights file's size before
/// anything is built from it (a network of declared sizes that do not fit their weights is
/// never allocated).
pub fn check_sizes(dir: &Path) -> Result<(), Refused> {
    let meta_path = dir.join("policy.json");
    let len = std::fs::metadata(&meta_path)
        .map_err(|e| refuse(format!("policy.json: {e}")))?
        .len();
    if len > MAX_POLICY_JSON {
        return Err(refuse(format!(
            "policy.json is {len} bytes; at most {MAX_POLICY_JSON}"
        )));
    }
    let text = std::fs::read(&meta_path).map_err(|e| refuse(format!("policy.json: {e}")))?;
    let meta: trainer::PolicyMeta = serde_json::from_slice(&text)
        .map_err(|e| refuse(format!("not a loadable policy: policy.json: {e}")))?;
    let n = &meta.net;
    for (what, v) in [("hidden", n.hidden), ("rnn", n.rnn), ("head", n.head)] {
        if v == 0 || v > MAX_NET_WIDTH {
            return Err(refuse(format!(
                "policy.json declares net.{what} = {v}; 1..={MAX_NET_WIDTH} allowed"
            )));
        }
    }
    for (what, v) in [
        ("mixer_embed", n.mixer_embed),
        ("hyper_hidden", n.hyper_hidden),
        ("critic_hidden", n.critic_hidden),
    ] {
        if v > MAX_NET_WIDTH {
            return Err(refuse(format!(
                "policy.json declares net.{what} = {v}; at most {MAX_NET_WIDTH}"
            )));
        }
    }
    let weights = std::fs::metadata(dir.join("agents.safetensors"))
        .map_err(|e| refuse(format!("not a loadable policy: agents.safetensors: {e}")))?
        .len();
    if weights != meta.weights_len {
        return Err(refuse(format!(
            "not a loadable policy: agents.safetensors is {weights} bytes, policy.json says {}",
            meta.weights_len
        )));
    }
    let floats = weights / 4;
    let declared = params_at_most(n);
    if declared > PARAM_FACTOR * floats + PARAM_SLACK {
        return Err(refuse(format!(
            "policy.json declares a network of up to {declared} parameters; its weights hold \
             {floats} floats (sizes that do not fit their weights are refused)"
        )));
    }
    Ok(())
}

/// Loads the policy at `dir` (its sizes checked first) and plays it a few frames against the
/// idle team on `world`.
pub fn validate(dir: &Path, world: &WorldConfig) -> Result<(), Refused> {
    check_sizes(dir)?;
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

/// Unpacks, finds, validates and stores an upload as version `version` of the policy folder
/// `root` (`root/<version>/`), then points `root/current` at it (one rename of a link: a
/// reader sees the old version or the new one, never none); `scratch` is a fresh folder on
/// the same file system, removed afterwards whatever happened.
pub fn accept(
    bytes: &[u8],
    scratch: &Path,
    root: &Path,
    version: &str,
    world: &WorldConfig,
) -> Result<(), Refused> {
    let r = (|| {
        std::fs::create_dir_all(scratch).map_err(|e| refuse(e.to_string()))?;
        unpack(bytes, scratch)?;
        let found = policy_dir(scratch)?;
        validate(&found, world)?;
        install(&found, root, version).map_err(|e| refuse(format!("storing: {e}")))
    })();
    let _ = std::fs::remove_dir_all(scratch);
    r
}

/// Moves the folder `from` to `root/<version>` and points `root/current` at it.
pub fn install(from: &Path, root: &Path, version: &str) -> std::io::Result<()> {
    std::fs::create_dir_all(root)?;
    let dest = root.join(version);
    std::fs::rename(from, &dest)?;
    crate::files::point(root, "current", version)
}
