//! Helpers for the tests of code that takes the world's bytes from outside.

use rand::Rng;

/// Bytes of a snapshot header (magic and format version) that [`damaged_snapshot`] leaves
/// alone: the world's snapshots and the server's sealed ones both begin with 12.
const HEADER_BYTES: usize = 12;

/// A snapshot altered one of four ways a client could send it, for tests of code that
/// restores snapshots: one to four bytes flipped past the header, truncated past the header,
/// extended by up to 63 random bytes, or replaced by `other` (another game's snapshot). `rng`
/// picks the way and its details, so a seeded `rng` gives the same damage each run.
///
/// # Panics
///
/// If `bytes` is not longer than the 12-byte header.
pub fn damaged_snapshot(bytes: &[u8], other: &[u8], rng: &mut impl Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    match rng.random_range(0..4) {
        0 => {
            for _ in 0..rng.random_range(1..=4) {
                let k = rng.random_range(HEADER_BYTES..b.len());
                b[k] ^= rng.random_range(1..=255u8);
            }
        }
        1 => b.truncate(rng.random_range(HEADER_BYTES..b.len())),
        2 => b.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
        _ => b = other.to_vec(),
    }
    b
}
