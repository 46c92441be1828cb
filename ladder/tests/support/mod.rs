//! A ladder binary run for a test, and a small HTTP/1.1 client.

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub const ADMIN: &str = "admin-secret-of-the-ladder-tests";

/// The repository's root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A committed policy (trained on the jointed v1 world: docs/replication.md).
pub fn policy(rel: &str) -> String {
    repo()
        .join("results/replication")
        .join(rel)
        .display()
        .to_string()
}

/// The database of a test: a fresh SQLite file in `dir`, or, when LADDER_TEST_POSTGRES names
/// a PostgreSQL server (scripts/test_ladder_postgres.sh), that database emptied.
pub fn fresh_db(dir: &Path) -> String {
    match std::env::var("LADDER_TEST_POSTGRES") {
        Ok(url) => {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .unwrap();
            rt.block_on(async {
                let s = ladder::store::Store::open(&url).await.unwrap();
                for t in ["rating_history", "matches", "entrants", "schema_version"] {
                    sqlx::query(&format!("DROP TABLE IF EXISTS {t} CASCADE"))
                        .execute(s.pool())
                        .await
                        .unwrap();
                }
            });
            url
        }
        Err(_) => dir.join("ladder.sqlite").display().to_string(),
    }
}

pub struct Ladder {
    pub child: Child,
    pub url: String,
    pub env: String,
}

impl Ladder {
    /// Starts `ladder` on free ports with `db` and `data`, plus `args`.
    pub fn start(db: &str, data: &Path, args: &[&str]) -> Ladder {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ladder"))
            .args(["--bind", "127.0.0.1:0", "--db", db, "--data"])
            .arg(data)
            .args(["--admin-token", ADMIN])
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting the ladder");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let (mut url, mut env) = (String::new(), String::new());
        let t0 = Instant::now();
        while url.is_empty() {
            let mut line = String::new();
            if out.read_line(&mut line).unwrap() == 0 {
                panic!("the ladder exited before it listened: {:?}", child.wait());
            }
            if let Some(s) = line.trim().strip_prefix("ladder: ") {
                url = s.to_string();
            }
            if let Some(s) = line.trim().strip_prefix("env server: ") {
                env = s.to_string();
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "the ladder did not start"
            );
        }
        std::thread::spawn(move || {
            let mut sink = String::new();
            let _ = out.read_to_string(&mut sink);
        });
        Ladder { child, url, env }
    }

    pub fn get(&self, path: &str) -> (u16, String) {
        http(&self.url, "GET", path, None, &[])
    }

    pub fn json(&self, path: &str) -> serde_json::Value {
        let (code, body) = self.get(path);
        assert_eq!(code, 200, "GET {path}: {body}");
        serde_json::from_str(&body).unwrap()
    }

    /// Polls `path` until `ok` holds on its JSON, for at most `secs`.
    pub fn wait_for(
        &self,
        path: &str,
        secs: u64,
        ok: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let t0 = Instant::now();
        loop {
            let v = self.json(path);
            if ok(&v) {
                return v;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(secs),
                "waited {secs} s on {path}: {v}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Ladder {
    fn drop(&mut self) {
        self.kill();
    }
}

/// One request; `(status, body)`.
pub fn http(
    base: &str,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    headers: &[(&str, &str)],
) -> (u16, String) {
    try_http(base, method, path, body, headers).expect("connecting to the ladder")
}

/// One request; `None` when the ladder cannot be reached (status 0: no answer).
pub fn try_http(
    base: &str,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    headers: &[(&str, &str)],
) -> Option<(u16, String)> {
    let host = base.trim_start_matches("http://");
    let mut s = TcpStream::connect(host).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let body = body.unwrap_or(&[]);
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).ok()?;
    // a refused upload may be answered before the whole body is read
    let _ = s.write_all(body);
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    let text = String::from_utf8_lossy(&raw).to_string();
    let (head, rest) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let code: u16 = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        dechunk(rest)
    } else {
        rest.to_string()
    };
    Some((code, body))
}

fn dechunk(mut s: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = s.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || rest.len() < n {
            break;
        }
        out.push_str(&rest[..n]);
        s = &rest[n + 2.min(rest.len() - n)..];
    }
    out
}

/// A tar of the policy folder `dir` under `name/`.
pub fn tar_of(dir: &str, name: &str) -> Vec<u8> {
    let mut b = tar::Builder::new(Vec::new());
    b.append_dir_all(name, dir).unwrap();
    b.into_inner().unwrap()
}

/// Registers an entrant; `(id, token)`.
pub fn register(l: &Ladder, name: &str, kind: &str) -> (i64, String) {
    let body = format!("{{\"name\": \"{name}\", \"kind\": \"{kind}\"}}");
    let (code, text) = http(
        &l.url,
        "POST",
        "/api/entrants",
        Some(body.as_bytes()),
        &[("Content-Type", "application/json")],
    );
    assert_eq!(code, 201, "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    (
        v["id"].as_i64().unwrap(),
        v["token"].as_str().unwrap().to_string(),
    )
}
