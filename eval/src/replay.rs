//! Replays: every frame of a match's games in a compact binary file (`eval match --record`),
//! and one self-contained HTML page that plays a game top-down (`eval replay --html`).
//!
//! File layout (little-endian): magic `SOCREPL\0`, version u32, header length u32, header
//! JSON, then per game a frame count u32 and its frames of [`FRAME_BYTES`] each, then an FNV-1a
//! 64 hash of everything before it. Positions are millimetres in i16, headings 1e-4 rad in i16.

use std::path::Path;

use serde::{Deserialize, Serialize};
use soccer_world::{field, RecordedFrame, N_ROBOTS, ROBOTS_PER_TEAM};
use trainer::{fnv1a, IoContext};

use crate::Error;

const MAGIC: &[u8; 8] = b"SOCREPL\0";
const VERSION: u32 = 1;
/// frame u32, half u8, score 2 × u8, active bits u16, ball 3 × i16, robots 10 × 3 × i16.
pub const FRAME_BYTES: usize = 4 + 1 + 2 + 2 + 6 + N_ROBOTS * 6;

/// What a replay says about its match.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub home: String,
    pub away: String,
    pub seed: u64,
    pub minutes: f32,
    /// Game frames per second.
    pub fps: f32,
    pub scores: Vec<[u32; 2]>,
    /// The teams change ends at half time (the rule switch `halves`).
    #[serde(default = "yes")]
    pub halves: bool,
}

fn yes() -> bool {
    true
}

/// A match's games, frame by frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    pub header: Header,
    pub games: Vec<Vec<RecordedFrame>>,
}

impl Replay {
    /// The replay of a match of `home` against `away`: games of `minutes` in `world`, seeded
    /// from `seed`, with their scores and frames.
    pub fn of_match(
        home: String,
        away: String,
        seed: u64,
        minutes: f32,
        world: &soccer_world::WorldConfig,
        scores: Vec<[u32; 2]>,
        games: Vec<Vec<RecordedFrame>>,
    ) -> Replay {
        Replay {
            header: Header {
                home,
                away,
                seed,
                minutes,
                fps: 1.0 / soccer_world::TimingConfig::FRAME_S,
                scores,
                halves: world.rules.halves,
            },
            games,
        }
    }
}

fn mm(v: f32) -> i16 {
    (v * 1000.0).round().clamp(i16::MIN as f32, i16::MAX as f32) as i16
}

fn encode_frame(f: &RecordedFrame, out: &mut Vec<u8>) {
    out.extend_from_slice(&f.frame.to_le_bytes());
    out.push(f.half.min(255) as u8);
    out.extend(f.score.iter().map(|s| (*s).min(255) as u8));
    let bits = f
        .active
        .iter()
        .enumerate()
        .fold(0u16, |b, (i, a)| b | ((*a as u16) << i));
    out.extend_from_slice(&bits.to_le_bytes());
    for v in f.ball {
        out.extend_from_slice(&mm(v).to_le_bytes());
    }
    for r in &f.robots {
        out.extend_from_slice(&mm(r[0]).to_le_bytes());
        out.extend_from_slice(&mm(r[1]).to_le_bytes());
        let a = (r[2] * 10_000.0).round().clamp(-31_416.0, 31_416.0) as i16;
        out.extend_from_slice(&a.to_le_bytes());
    }
}

fn decode_frame(b: &[u8]) -> RecordedFrame {
    let i16_at = |k: usize| i16::from_le_bytes([b[k], b[k + 1]]) as f32;
    let bits = u16::from_le_bytes([b[7], b[8]]);
    RecordedFrame {
        frame: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        half: b[4] as u32,
        score: [b[5] as u32, b[6] as u32],
        active: std::array::from_fn(|i| bits & (1 << i) != 0),
        ball: std::array::from_fn(|k| i16_at(9 + 2 * k) / 1000.0),
        robots: std::array::from_fn(|i| {
            let o = 15 + 6 * i;
            [
                i16_at(o) / 1000.0,
                i16_at(o + 2) / 1000.0,
                i16_at(o + 4) / 10_000.0,
            ]
        }),
    }
}

impl Replay {
    /// The file's bytes.
    pub fn to_bytes(&self) -> crate::Result<Vec<u8>> {
        let header = serde_json::to_vec(&self.header)?;
        let mut out = Vec::with_capacity(
            16 + header.len()
                + self
                    .games
                    .iter()
                    .map(|g| 4 + g.len() * FRAME_BYTES)
                    .sum::<usize>(),
        );
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&(self.games.len() as u32).to_le_bytes());
        for g in &self.games {
            out.extend_from_slice(&(g.len() as u32).to_le_bytes());
            for f in g {
                encode_frame(f, &mut out);
            }
        }
        let h = fnv1a(&out);
        out.extend_from_slice(&h.to_le_bytes());
        Ok(out)
    }

    /// Parses a replay file's bytes; anything but an intact file of this version is refused.
    pub fn from_bytes(bytes: &[u8]) -> crate::Result<Replay> {
        if bytes.len() < 28 || &bytes[..8] != MAGIC {
            return Err(Error::replay("not a replay file"));
        }
        let (body, hash) = bytes.split_at(bytes.len() - 8);
        let hash = u64::from_le_bytes(hash.try_into().expect("8 bytes"));
        if fnv1a(body) != hash {
            return Err(Error::replay("the replay is corrupt (hash mismatch)"));
        }
        let truncated = || Error::replay("truncated");
        let u32_at = |k: usize| -> crate::Result<u32> {
            let b = body.get(k..k + 4).ok_or_else(truncated)?;
            Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")))
        };
        let version = u32_at(8)?;
        if version != VERSION {
            return Err(Error::replay(format!(
                "replay version {version}, this evaluator reads {VERSION}"
            )));
        }
        let hlen = u32_at(12)? as usize;
        let header: Header = serde_json::from_slice(body.get(16..16 + hlen).ok_or_else(truncated)?)
            .map_err(|e| Error::replay(format!("the replay header is not valid ({e})")))?;
        let mut at = 16 + hlen;
        let n = u32_at(at)? as usize;
        at += 4;
        let mut games = Vec::with_capacity(n.min(1024));
        for _ in 0..n {
            let frames = u32_at(at)? as usize;
            at += 4;
            let end = at + frames * FRAME_BYTES;
            let data = body.get(at..end).ok_or_else(truncated)?;
            games.push(data.chunks_exact(FRAME_BYTES).map(decode_frame).collect());
            at = end;
        }
        if at != body.len() {
            return Err(Error::replay("trailing bytes after the last game"));
        }
        Ok(Replay { header, games })
    }

    /// Reads a replay file; a bad one is refused with its path and why.
    pub fn read(path: &Path) -> crate::Result<Replay> {
        let bytes = std::fs::read(path).io("reading", path)?;
        Replay::from_bytes(&bytes).map_err(|e| match e {
            Error::Replay { reason, .. } => Error::Replay {
                path: Some(path.to_path_buf()),
                reason,
            },
            other => other,
        })
    }

    /// One self-contained page (no network) that plays game `game` of this replay.
    pub fn html(&self, game: usize) -> crate::Result<String> {
        let frames = self.games.get(game).ok_or_else(|| {
            Error::replay(format!(
                "game {game}: the replay holds {} games (0..{})",
                self.games.len(),
                self.games.len()
            ))
        })?;
        if frames.is_empty() {
            return Err(Error::replay(format!("game {game} has no frames")));
        }
        let mut data = Vec::with_capacity(frames.len() * FRAME_BYTES);
        for f in frames {
            encode_frame(f, &mut data);
        }
        let meta = serde_json::json!({
            "home": self.header.home,
            "away": self.header.away,
            "seed": self.header.seed,
            "game": game,
            "fps": self.header.fps,
            "halves": self.header.halves,
            "frameBytes": FRAME_BYTES,
            "robotsPerTeam": ROBOTS_PER_TEAM,
            "slots": soccer_world::ids::SLOT_NAMES,
            "robotHalf": soccer_world::robot::HALF_SIZE,
            "ballRadius": soccer_world::world::BALL_RADIUS,
            "field": {
                "length": field::LENGTH, "width": field::WIDTH,
                "goalWidth": field::GOAL_WIDTH, "goalDepth": field::GOAL_DEPTH,
                "penaltyDepth": field::PENALTY_DEPTH, "penaltyWidth": field::PENALTY_WIDTH,
                "goalAreaDepth": field::GOAL_AREA_DEPTH, "goalAreaWidth": field::GOAL_AREA_WIDTH,
                "centreCircle": field::CENTRE_CIRCLE,
            },
        });
        let title = format!(
            "{} vs {} — game {game}",
            html_escape(&self.header.home),
            html_escape(&self.header.away)
        );
        Ok(PAGE
            .replace("__TITLE__", &title)
            .replace("__META__", &meta.to_string().replace("</", "<\\/"))
            .replace("__DATA__", &base64(&data)))
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

const PAGE: &str = include_str!("replay.html");

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(k: u32) -> RecordedFrame {
        RecordedFrame {
            frame: k,
            half: 1,
            score: [k, 2],
            ball: [0.123, -1.5, 0.02],
            robots: std::array::from_fn(|i| [i as f32 * 0.3 - 1.5, 0.5, 3.1]),
            active: std::array::from_fn(|i| i != 3),
        }
    }

    #[test]
    fn round_trip_to_the_millimetre_and_corruption_refused() {
        let r = Replay {
            header: Header {
                home: "a".into(),
                away: "b".into(),
                seed: 7,
                minutes: 1.0,
                fps: 20.0,
                scores: vec![[1, 2]],
                halves: true,
            },
            games: vec![vec![frame(0), frame(1)], vec![frame(5)]],
        };
        let bytes = r.to_bytes().expect("encode");
        assert_eq!(
            bytes.len(),
            16 + serde_json::to_vec(&r.header).expect("json").len()
                + 4
                + 4 * 2
                + 3 * FRAME_BYTES
                + 8
        );
        let back = Replay::from_bytes(&bytes).expect("decode");
        assert_eq!(back.header, r.header);
        assert_eq!(back.games.len(), 2);
        let (a, b) = (&r.games[0][1], &back.games[0][1]);
        assert_eq!(
            (a.frame, a.half, a.score, a.active),
            (b.frame, b.half, b.score, b.active)
        );
        for i in 0..N_ROBOTS {
            for k in 0..3 {
                assert!((a.robots[i][k] - b.robots[i][k]).abs() <= 5e-4, "{i} {k}");
            }
        }
        let mut bad = bytes.clone();
        bad[40] ^= 1;
        let e = Replay::from_bytes(&bad).expect_err("corrupt");
        assert!(e.to_string().contains("corrupt"), "{e}");
        assert!(Replay::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        assert!(Replay::from_bytes(b"hello").is_err());
    }

    #[test]
    fn base64_matches_the_standard() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foob"), "Zm9vYg==");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }
}
