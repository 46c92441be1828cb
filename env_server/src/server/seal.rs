//! Snapshot MACs: a match snapshot carries an HMAC-SHA256 tag over the match it was made for
//! (seed, world count, world config) and its bytes, keyed by the server's snapshot key, so
//! `Restore` takes only bytes a server of the same key made for a match like this one, and
//! refuses anything else before decoding a byte of it (docs/server.md, snapshots).

use std::path::Path;

use hmac::{Hmac, Mac};
use rand::RngCore;
use sha2::Sha256;

use super::error::StartError;

type HmacSha256 = Hmac<Sha256>;

/// Bytes of a tag.
pub const TAG_BYTES: usize = 32;

/// Shortest key a key file may hold.
pub const MIN_KEY_BYTES: usize = 16;

/// The key snapshots are sealed with.
#[derive(Clone)]
pub struct SnapshotKey(Vec<u8>);

impl std::fmt::Debug for SnapshotKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SnapshotKey(..)")
    }
}

impl SnapshotKey {
    /// A key drawn from the operating system's randomness: snapshots only this server accepts.
    pub fn random() -> SnapshotKey {
        let mut k = vec![0u8; 32];
        rand::rng().fill_bytes(&mut k);
        SnapshotKey(k)
    }

    /// The key in `path` (its bytes as they are, at least 16), so that the servers of one
    /// deployment accept each other's snapshots.
    pub fn from_file(path: &Path) -> Result<SnapshotKey, StartError> {
        let refuse = |reason: String| StartError::SnapshotKey {
            path: path.to_path_buf(),
            reason,
        };
        let k = std::fs::read(path).map_err(|e| refuse(format!("unreadable ({e})")))?;
        if k.len() < MIN_KEY_BYTES {
            return Err(refuse(format!(
                "{} bytes, at least {MIN_KEY_BYTES} are needed (e.g. `head -c 32 /dev/urandom > {}`)",
                k.len(),
                path.display()
            )));
        }
        Ok(SnapshotKey(k))
    }

    fn mac(&self, binding: &[u8], body: &[u8]) -> HmacSha256 {
        // a key of any length is valid for HMAC
        let mut m = HmacSha256::new_from_slice(&self.0).unwrap_or_else(|_| unreachable!());
        m.update(b"soccer.v1 match snapshot\0");
        m.update(&(binding.len() as u64).to_le_bytes());
        m.update(binding);
        m.update(body);
        m
    }

    /// The tag of `body` for the match described by `binding`.
    pub fn tag(&self, binding: &[u8], body: &[u8]) -> [u8; TAG_BYTES] {
        self.mac(binding, body).finalize().into_bytes().into()
    }

    /// Whether `tag` is `body`'s for `binding` (in constant time).
    pub fn verify(&self, binding: &[u8], body: &[u8], tag: &[u8]) -> bool {
        self.mac(binding, body).verify_slice(tag).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tag_verifies_only_its_bytes_its_binding_and_its_key() {
        let k = SnapshotKey::random();
        let t = k.tag(b"match a", b"bytes");
        assert!(k.verify(b"match a", b"bytes", &t));
        assert!(!k.verify(b"match b", b"bytes", &t));
        assert!(!k.verify(b"match a", b"byteS", &t));
        assert!(!k.verify(b"match a", b"bytes", &t[..31]));
        assert!(!SnapshotKey::random().verify(b"match a", b"bytes", &t));
    }

    #[test]
    fn a_short_key_file_is_refused_with_its_path() {
        let p = std::env::temp_dir().join(format!("short-key-{}", std::process::id()));
        std::fs::write(&p, b"short").expect("write");
        let e = format!("{:#}", SnapshotKey::from_file(&p).expect_err("refused"));
        assert!(
            e.contains(&p.display().to_string()) && e.contains("at least 16"),
            "{e}"
        );
        std::fs::write(&p, [7u8; 32]).expect("write");
        let a = SnapshotKey::from_file(&p).expect("key");
        let b = SnapshotKey::from_file(&p).expect("key");
        assert!(
            b.verify(b"m", b"x", &a.tag(b"m", b"x")),
            "one key file, one key"
        );
    }
}
