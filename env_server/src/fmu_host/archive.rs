//! Unpacking an .fmu (a zip archive) into a directory of its own, bounded: at most
//! `MAX_ENTRIES` entries and `MAX_BYTES` unpacked, every name inside the directory (zip's
//! `enclosed_name`), so that a malformed or hostile archive is refused, never followed.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::error::FmuHostError;

pub const MAX_ENTRIES: usize = 10_000;
pub const MAX_BYTES: u64 = 1 << 30;

/// Unpacks `fmu` into `dir` (created); returns modelDescription.xml's text.
pub fn unpack(fmu: &Path, dir: &Path) -> Result<String, FmuHostError> {
    let io = |what: &str, e: std::io::Error| FmuHostError::Io(format!("{what}: {e}"));
    let file =
        std::fs::File::open(fmu).map_err(|e| io(&format!("opening {}", fmu.display()), e))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| {
        FmuHostError::Malformed(format!("{} is not a zip archive: {e}", fmu.display()))
    })?;
    if zip.len() > MAX_ENTRIES {
        return Err(FmuHostError::Malformed(format!(
            "{} entries, at most {MAX_ENTRIES}",
            zip.len()
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| io(&format!("creating {}", dir.display()), e))?;
    let mut total = 0u64;
    let mut description = None;
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| FmuHostError::Malformed(format!("entry {i}: {e}")))?;
        let Some(rel) = entry.enclosed_name() else {
            return Err(FmuHostError::Malformed(format!(
                "entry {:?} names a path outside the archive",
                entry.name()
            )));
        };
        let path: PathBuf = dir.join(&rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&path).map_err(|e| io("unpacking", e))?;
            continue;
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| io("unpacking", e))?;
        }
        let mut bytes = Vec::new();
        let left = MAX_BYTES - total;
        (&mut entry)
            .take(left + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| FmuHostError::Malformed(format!("entry {:?}: {e}", rel.display())))?;
        total += bytes.len() as u64;
        if total > MAX_BYTES {
            return Err(FmuHostError::Malformed(format!(
                "the archive unpacks past {MAX_BYTES} bytes"
            )));
        }
        if rel == Path::new("modelDescription.xml") {
            description = Some(String::from_utf8(bytes.clone()).map_err(|_| {
                FmuHostError::Malformed("modelDescription.xml is not UTF-8".into())
            })?);
        }
        std::fs::write(&path, &bytes).map_err(|e| io("unpacking", e))?;
    }
    description.ok_or_else(|| {
        FmuHostError::Malformed(format!("{} has no modelDescription.xml", fmu.display()))
    })
}
