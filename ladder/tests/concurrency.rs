//! Concurrent registrations and uploads (docs/ladder.md, storage): 50 registrations at once,
//! some racing for one name, then 50 uploads at once: never a 500, every name once, every
//! accepted registration there exactly once; and a ladder SIGKILLed during a burst of
//! registrations loses none it answered 201 for. On SQLite in the suite, on PostgreSQL under
//! scripts/test_ladder_postgres.sh (LADDER_TEST_POSTGRES), where the registrations truly run
//! at once.

mod support;

use std::collections::HashMap;
use std::sync::Arc;

use support::{http, policy, tar_of, try_http, Ladder};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ladder-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn post(url: &str, name: &str) -> (u16, String) {
    let body = format!("{{\"name\": \"{name}\", \"kind\": \"policy\"}}");
    try_http(url, "POST", "/api/entrants", Some(body.as_bytes()), &[]).unwrap_or((0, String::new()))
}

/// Registers `names` all at once, one thread each; `(name, status, body)`.
fn burst(url: &str, names: Vec<String>) -> Vec<(String, u16, String)> {
    let hs: Vec<_> = names
        .into_iter()
        .map(|n| {
            let u = url.to_string();
            std::thread::spawn(move || {
                let (c, b) = post(&u, &n);
                (n, c, b)
            })
        })
        .collect();
    hs.into_iter().map(|h| h.join().unwrap()).collect()
}

const ARGS: [&str; 6] = [
    "--builtins",
    "",
    "--max-matches",
    "0",
    "--requests-per-minute",
    "100000",
];

#[test]
fn parallel_registrations_and_uploads_never_fail_and_count_once() {
    let dir = tmp("concurrency");
    let db = support::fresh_db(&dir);
    let l = Ladder::start(&db, &dir.join("data"), &ARGS);
    // 40 distinct names and 10 racing for one
    let mut names: Vec<String> = (0..40).map(|i| format!("team-{i}")).collect();
    names.extend((0..10).map(|_| "contested".to_string()));
    let got = burst(&l.url, names);
    for (n, c, b) in &got {
        assert!(c == &201 || (n == "contested" && c == &409), "{n}: {c} {b}");
    }
    let won = got
        .iter()
        .filter(|(n, c, _)| n == "contested" && *c == 201)
        .count();
    assert_eq!(won, 1, "one registration of the contested name wins");
    let all = l.json("/api/entrants");
    let listed: Vec<&str> = all
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    let mut unique = listed.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(listed.len(), 41, "{listed:?}");
    assert_eq!(unique.len(), 41, "names are unique");
    // 50 uploads at once: each accepted (a 503 while the validations are full is tried again)
    let tokens: Vec<(i64, String)> = got
        .iter()
        .filter(|(_, c, _)| *c == 201)
        .map(|(_, _, b)| {
            let v: serde_json::Value = serde_json::from_str(b).unwrap();
            (
                v["id"].as_i64().unwrap(),
                v["token"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let tar = Arc::new(tar_of(&policy("seed0/tshct/policy"), "policy"));
    let url = l.url.clone();
    let hs: Vec<_> = tokens
        .into_iter()
        .map(|(id, t)| {
            let (u, tar) = (url.clone(), tar.clone());
            std::thread::spawn(move || {
                let mut busy = 0;
                loop {
                    let (c, b) = http(
                        &u,
                        "PUT",
                        &format!("/api/entrants/{id}/policy"),
                        Some(&tar),
                        &[("Authorization", &format!("Bearer {t}"))],
                    );
                    if c == 503 {
                        busy += 1;
                        std::thread::sleep(std::time::Duration::from_millis(50));
                        continue;
                    }
                    return (id, c, b, busy);
                }
            })
        })
        .collect();
    let mut refused_busy = 0;
    for h in hs {
        let (id, c, b, busy) = h.join().unwrap();
        assert_eq!(c, 200, "upload of {id}: {b}");
        refused_busy += busy;
    }
    eprintln!("50 parallel registrations, 41 parallel uploads; {refused_busy} answers 503 (validations full)");
    let standings = l.json("/api/standings");
    assert_eq!(
        standings.as_array().unwrap().len(),
        41,
        "every upload counted once"
    );
}

#[test]
fn a_sigkill_during_a_burst_of_registrations_loses_none_answered() {
    let dir = tmp("burst-kill");
    let db = support::fresh_db(&dir);
    let mut l = Ladder::start(&db, &dir.join("data"), &ARGS);
    let url = l.url.clone();
    let names: Vec<String> = (0..200).map(|i| format!("burst-{i}")).collect();
    let h = std::thread::spawn(move || burst(&url, names));
    std::thread::sleep(std::time::Duration::from_millis(150));
    l.kill();
    let got = h.join().unwrap();
    let answered: Vec<&String> = got
        .iter()
        .filter(|(_, c, _)| *c == 201)
        .map(|(n, _, _)| n)
        .collect();
    let l = Ladder::start(&db, &dir.join("data"), &ARGS);
    let all = l.json("/api/entrants");
    let mut count: HashMap<String, u32> = HashMap::new();
    for e in all.as_array().unwrap() {
        *count
            .entry(e["name"].as_str().unwrap().to_string())
            .or_default() += 1;
    }
    for n in &answered {
        assert_eq!(
            count.get(*n),
            Some(&1),
            "{n} was answered 201 and is kept once"
        );
    }
    assert!(count.values().all(|c| *c == 1));
    eprintln!(
        "{} of 200 registrations answered before the kill, all kept; {} rows",
        answered.len(),
        count.len()
    );
}
