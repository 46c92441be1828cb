//! The upload fuzz (docs/ladder.md, limits): 1,200 generated hostile archives, seeded, sent to
//! a running ladder: bombs by size (declared and real, plain and gzip) and by header (GNU
//! long names, pax), policies declaring huge networks, path traversal, links, devices,
//! duplicate names, too many entries (directories count), deep paths, truncated archives and
//! files, garbage. Each is refused with its reason within a stated time, the ladder's peak
//! memory stays within a stated bound, it serves throughout, and nothing is left on disk or
//! in the database; then a valid policy is still accepted.

mod support;

use std::io::Write;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::{http, policy, register, Ladder};

/// The slowest refusal allowed (the largest archive is the 1 MiB upload limit).
const MAX_REFUSAL: Duration = Duration::from_secs(3);
/// The ladder's peak resident memory may grow by at most this much over the fuzz.
const MAX_RSS_GROWTH_KB: u64 = 256 << 10;
const ARCHIVES: usize = 1200;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ladder-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One tar header block, written raw (any name, kind and declared size).
fn header(name: &[u8], kind: tar::EntryType, size: u64) -> [u8; 512] {
    let mut h = tar::Header::new_gnu();
    {
        let b = h.as_mut_bytes();
        let n = name.len().min(100);
        b[..n].copy_from_slice(&name[..n]);
    }
    h.set_entry_type(kind);
    h.set_size(size);
    h.set_mode(0o644);
    h.set_mtime(0);
    h.set_cksum();
    *h.as_bytes()
}

/// A tar entry: its header and body (padded), the body possibly shorter than declared.
fn entry(out: &mut Vec<u8>, name: &[u8], kind: tar::EntryType, size: u64, body: &[u8]) {
    out.extend_from_slice(&header(name, kind, size));
    out.extend_from_slice(body);
    let pad = (512 - body.len() % 512) % 512;
    out.extend(std::iter::repeat_n(0u8, pad));
}

fn end(out: &mut Vec<u8>) {
    out.extend(std::iter::repeat_n(0u8, 1024));
}

fn gz(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// A gzip stream of `n` zero bytes (written in pieces: nothing of size `n` is held).
fn gz_zeros(prefix: &[u8], n: u64) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(prefix).unwrap();
    let block = vec![0u8; 1 << 20];
    let mut left = n;
    while left > 0 {
        let k = left.min(block.len() as u64) as usize;
        e.write_all(&block[..k]).unwrap();
        left -= k as u64;
    }
    e.finish().unwrap()
}

/// The committed policy's two files.
fn policy_files() -> (Vec<u8>, serde_json::Value) {
    let dir = policy("seed0/tshct/policy");
    let w = std::fs::read(format!("{dir}/agents.safetensors")).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{dir}/policy.json")).unwrap())
            .unwrap();
    (w, meta)
}

fn policy_tar(weights: &[u8], meta: &serde_json::Value) -> Vec<u8> {
    let m = serde_json::to_vec(meta).unwrap();
    let mut t = Vec::new();
    entry(
        &mut t,
        b"policy.json",
        tar::EntryType::Regular,
        m.len() as u64,
        &m,
    );
    entry(
        &mut t,
        b"agents.safetensors",
        tar::EntryType::Regular,
        weights.len() as u64,
        weights,
    );
    end(&mut t);
    t
}

/// One hostile archive of family `k` and the words its refusal must contain (any of them).
fn archive(
    k: usize,
    rng: &mut ChaCha8Rng,
    w: &[u8],
    meta: &serde_json::Value,
) -> (String, Vec<u8>, Vec<&'static str>) {
    use tar::EntryType as E;
    let mut t = Vec::new();
    match k % 16 {
        0 => {
            // a size bomb by declaration: one file declaring up to 1 TB, its body short
            let size = rng.random_range((65u64 << 20)..(1u64 << 40));
            entry(&mut t, b"policy.json", E::Regular, size, &[b'{'; 512]);
            ("declared size bomb".into(), t, vec!["unpacks to more than"])
        }
        1 => {
            // a real gzip bomb: 70..200 MiB of zeros in one declared file (~0.1-0.2 MiB gz)
            let n = rng.random_range(70u64..200) << 20;
            let h = header(b"agents.safetensors", E::Regular, n);
            (
                "gzip bomb".into(),
                gz_zeros(&h, n),
                vec!["unpacks to more than"],
            )
        }
        2 => {
            // many files under the cap each, over it together (real zeros, gzip)
            let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            let zeros = vec![0u8; 10 << 20];
            for i in 0..rng.random_range(7..10) {
                e.write_all(&header(format!("f{i}").as_bytes(), E::Regular, 10 << 20))
                    .unwrap();
                e.write_all(&zeros).unwrap();
            }
            (
                "sum of sizes".into(),
                e.finish().unwrap(),
                vec!["unpacks to more than"],
            )
        }
        3 => {
            // a header bomb: a GNU long name or pax header declaring megabytes to gigabytes
            let kind = if rng.random::<bool>() {
                E::GNULongName
            } else {
                E::XHeader
            };
            let size = rng.random_range(4097u64..(1 << 32));
            entry(&mut t, b"././@LongLink", kind, size, &[b'a'; 1024]);
            ("header bomb".into(), t, vec!["header of"])
        }
        4 => {
            // a policy declaring a huge network beside real weights
            let mut m = meta.clone();
            let key = ["hidden", "rnn", "head"][rng.random_range(0..3)];
            m["net"][key] = serde_json::json!(rng.random_range(1025u64..10_000_000));
            (
                "huge declared net".into(),
                policy_tar(w, &m),
                vec!["declares net."],
            )
        }
        5 => {
            // sizes under the width cap that do not fit the weights
            let mut m = meta.clone();
            m["net"]["hidden"] = serde_json::json!(rng.random_range(512u64..=1024));
            m["net"]["rnn"] = serde_json::json!(rng.random_range(512u64..=1024));
            (
                "net too big for its weights".into(),
                policy_tar(w, &m),
                vec!["do not fit"],
            )
        }
        6 => {
            // path traversal
            let names: [&[u8]; 5] = [
                b"../escape",
                b"/etc/escape",
                b"a/../../escape",
                b"policy/../../x",
                b"./../y",
            ];
            let n = names[rng.random_range(0..names.len())];
            entry(&mut t, n, E::Regular, 3, b"abc");
            end(&mut t);
            ("traversal".into(), t, vec!["leaves its folder"])
        }
        7 => {
            // links and devices
            let kinds = [E::Symlink, E::Link, E::Char, E::Block, E::Fifo];
            let kind = kinds[rng.random_range(0..kinds.len())];
            entry(&mut t, b"policy.json", kind, 0, &[]);
            end(&mut t);
            ("link or device".into(), t, vec!["not a file or folder"])
        }
        8 => {
            // a duplicate name
            entry(&mut t, b"policy.json", E::Regular, 2, b"{}");
            entry(&mut t, b"policy.json", E::Regular, 2, b"{}");
            end(&mut t);
            ("duplicate".into(), t, vec!["more than once"])
        }
        9 => {
            // too many entries, directories only
            for i in 0..rng.random_range(65..3000) {
                entry(&mut t, format!("d{i}/").as_bytes(), E::Directory, 0, &[]);
            }
            end(&mut t);
            (
                "many directories".into(),
                gz(&t),
                vec!["entries in the archive"],
            )
        }
        10 => {
            // a valid policy's tar cut short (a truncated file or header)
            let full = policy_tar(w, meta);
            let cut = rng.random_range(600..full.len() - 1100);
            (
                "truncated".into(),
                full[..cut].to_vec(),
                vec!["truncated", "not a tar", "failed to", "unexpected"],
            )
        }
        11 => {
            // deep folders
            let depth = rng.random_range(9..40);
            let name = vec!["d"; depth].join("/") + "/f";
            // a long name needs a GNU header
            let mut b = tar::Builder::new(Vec::new());
            let mut h = tar::Header::new_gnu();
            h.set_size(1);
            h.set_mode(0o644);
            b.append_data(&mut h, &name, &b"x"[..]).unwrap();
            (
                "deep".into(),
                b.into_inner().unwrap(),
                vec!["folders deep", "bytes; at most"],
            )
        }
        12 => {
            // a zip of too many entries, or with traversal, or a link
            let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
            let o = zip::write::SimpleFileOptions::default();
            let want: Vec<&'static str> = match rng.random_range(0..3) {
                0 => {
                    for i in 0..rng.random_range(65..300) {
                        z.add_directory(format!("d{i}/"), o).unwrap();
                    }
                    vec!["entries in the zip"]
                }
                1 => {
                    z.start_file("../escape", o).unwrap();
                    z.write_all(b"x").unwrap();
                    vec!["leaves its folder", "zip entry", "name"]
                }
                _ => {
                    z.add_symlink("policy.json", "/etc/passwd", o).unwrap();
                    vec!["is a link"]
                }
            };
            ("zip".into(), z.finish().unwrap().into_inner(), want)
        }
        13 => {
            // garbage
            let n = rng.random_range(0..4096);
            let g: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            (
                "garbage".into(),
                g,
                vec![
                    "not a tar",
                    "not a readable zip",
                    "no entries",
                    "failed",
                    "unexpected",
                    "no policy.json",
                    "checksum",
                    "entries",
                    "header",
                    "leaves",
                    "not a file",
                ],
            )
        }
        14 => {
            // a gzip stream cut short
            let full = gz(&policy_tar(w, meta));
            let cut = rng.random_range(10..full.len() - 10);
            (
                "truncated gzip".into(),
                full[..cut].to_vec(),
                vec![
                    "truncated",
                    "not a tar",
                    "failed",
                    "unexpected",
                    "corrupt",
                    "end of file",
                ],
            )
        }
        _ => {
            // weights that do not match policy.json (length or hash)
            let mut m = meta.clone();
            m["weights_len"] = serde_json::json!(rng.random_range(1u64..10_000_000));
            (
                "weights of another length".into(),
                policy_tar(w, &m),
                vec!["not a loadable policy"],
            )
        }
    }
}

/// The peak resident memory of process `pid`, kB.
fn peak_rss_kb(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap()
}

fn files_under(d: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(d) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(files_under(&p));
            }
            out.push(p);
        }
    }
    out
}

#[test]
fn hostile_archives_are_refused_with_their_reason_in_bounded_time_and_memory() {
    let dir = tmp("fuzz");
    let data = dir.join("data");
    let l = Ladder::start(
        &support::fresh_db(&dir),
        &data,
        &[
            "--builtins",
            "",
            "--max-upload-mib",
            "1",
            "--max-matches",
            "0",
            "--requests-per-minute",
            "100000",
        ],
    );
    let (id, token) = register(&l, "fuzzed", "policy");
    let auth = format!("Bearer {token}");
    let (w, meta) = policy_files();
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let pid = l.child.id();
    // the ladder's own peak after start and one refused upload (its buffers warmed)
    let _ = http(
        &l.url,
        "PUT",
        &format!("/api/entrants/{id}/policy"),
        Some(b"x"),
        &[("Authorization", &auth)],
    );
    let rss0 = peak_rss_kb(pid);
    let mut slowest = Duration::ZERO;
    let mut counts = std::collections::BTreeMap::new();
    for i in 0..ARCHIVES {
        let (what, bytes, want) = archive(i, &mut rng, &w, &meta);
        let t0 = Instant::now();
        let (code, text) = http(
            &l.url,
            "PUT",
            &format!("/api/entrants/{id}/policy"),
            Some(&bytes),
            &[("Authorization", &auth)],
        );
        let took = t0.elapsed();
        slowest = slowest.max(took);
        let body: serde_json::Value = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("archive {i} ({what}): not JSON ({e}): {text}"));
        let why = body["error"].as_str().unwrap_or_default().to_string();
        if bytes.len() > 1 << 20 {
            assert_eq!(code, 413, "archive {i} ({what}): {text}");
        } else {
            assert_eq!(
                code,
                422,
                "archive {i} ({what}, {} bytes): {text}",
                bytes.len()
            );
            assert!(
                want.iter().any(|w| why.contains(w)),
                "archive {i} ({what}): {why:?} names none of {want:?}"
            );
        }
        assert!(took < MAX_REFUSAL, "archive {i} ({what}) took {took:?}");
        *counts.entry(what).or_insert(0u32) += 1;
        if i % 100 == 0 {
            assert_eq!(l.get("/api/status").0, 200, "the ladder serves");
        }
    }
    let rss1 = peak_rss_kb(pid);
    eprintln!(
        "{ARCHIVES} archives refused, slowest {slowest:?}; ladder peak RSS {rss0} kB -> {rss1} kB; {counts:?}"
    );
    assert!(
        rss1 - rss0 < MAX_RSS_GROWTH_KB,
        "peak RSS grew {} kB",
        rss1 - rss0
    );
    // nothing left: no scratch, no policy version, the entrant still inactive, no match
    let left: Vec<_> = files_under(&data.join("uploads"));
    assert!(left.is_empty(), "scratch left: {left:?}");
    assert!(files_under(&data.join("policies")).is_empty());
    let e = l.json(&format!("/api/entrants/{id}"));
    assert_eq!(e["entrant"]["active"], false, "{e}");
    assert_eq!(l.json("/api/entrants").as_array().unwrap().len(), 1);
    assert!(l.json("/api/matches").as_array().unwrap().is_empty());
    // a valid policy is still accepted; a second upload at once is refused (per entrant)
    let good = gz(&policy_tar(&w, &meta));
    let put = || {
        http(
            &l.url,
            "PUT",
            &format!("/api/entrants/{id}/policy"),
            Some(&good),
            &[("Authorization", &auth)],
        )
    };
    let (code, text) = put();
    assert_eq!(code, 200, "{text}");
    let (code, text) = put();
    assert_eq!(code, 429, "{text}");
    assert!(text.contains("\"error\""), "{text}");
    assert!(files_under(&data.join("uploads")).is_empty());
}
