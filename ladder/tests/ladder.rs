//! The ladder binary end to end: registration and uploads with their refusals, rated matches
//! with replays and pages, and a SIGKILL mid-match that loses nothing and counts nothing twice.

mod support;

use std::collections::HashMap;

use support::{http, policy, register, tar_of, Ladder, ADMIN};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ladder-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn db_of(dir: &std::path::Path) -> String {
    support::fresh_db(dir)
}

#[test]
fn uploads_are_validated_and_bad_input_is_refused_with_a_clear_status() {
    let dir = tmp("upload");
    let l = Ladder::start(
        &db_of(&dir),
        &dir.join("data"),
        &[
            "--builtins",
            "",
            "--max-upload-mib",
            "1",
            "--max-entrants",
            "3",
            "--max-matches",
            "0",
        ],
    );
    let (id, token) = register(&l, "mine", "policy");
    let auth = format!("Bearer {token}");
    let put = |body: &[u8], auth: &str| {
        http(
            &l.url,
            "PUT",
            &format!("/api/entrants/{id}/policy"),
            Some(body),
            &[("Authorization", auth)],
        )
    };
    // not an archive, an archive without a policy, a corrupt policy: 422 with the reason
    let (code, text) = put(b"hello, not a tar", &auth);
    assert_eq!(code, 422, "{text}");
    assert!(text.contains("upload refused"), "{text}");
    let empty = {
        let mut b = tar::Builder::new(Vec::new());
        let mut h = tar::Header::new_gnu();
        h.set_size(3);
        h.set_cksum();
        b.append_data(&mut h, "notes.txt", &b"abc"[..]).unwrap();
        b.into_inner().unwrap()
    };
    let (code, text) = put(&empty, &auth);
    assert_eq!(code, 422, "{text}");
    assert!(text.contains("no policy.json"), "{text}");
    let bad = tmp("badpolicy");
    std::fs::copy(
        format!("{}/policy.json", policy("seed0/tshct/policy")),
        bad.join("policy.json"),
    )
    .unwrap();
    std::fs::write(bad.join("agents.safetensors"), b"garbage").unwrap();
    let (code, text) = put(&tar_of(bad.to_str().unwrap(), "policy"), &auth);
    assert_eq!(code, 422, "{text}");
    assert!(text.contains("not a loadable policy"), "{text}");
    // an upload over --max-upload-mib: 413
    let (code, _) = put(&vec![0u8; 2 << 20], &auth);
    assert_eq!(code, 413);
    // someone else's token, no token: 403, 401
    let (code, _) = put(b"x", "Bearer nope");
    assert_eq!(code, 403);
    let (code, _) = http(
        &l.url,
        "PUT",
        &format!("/api/entrants/{id}/policy"),
        Some(b"x"),
        &[],
    );
    assert_eq!(code, 401);
    // nothing was entered by the refusals
    let e = l.json(&format!("/api/entrants/{id}"));
    assert_eq!(e["entrant"]["active"], false, "{e}");
    // a valid policy (tar.gz) is accepted and the entrant becomes active
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &tar_of(&policy("seed0/tshct/policy"), "policy")).unwrap();
    let (code, text) = put(&gz.finish().unwrap(), &auth);
    assert_eq!(code, 200, "{text}");
    assert_eq!(
        l.json(&format!("/api/entrants/{id}"))["entrant"]["active"],
        true
    );
    // registration refusals: bad JSON 400, bad name 400, bad kind 400, taken name 409, full 507
    let post = |b: &str| http(&l.url, "POST", "/api/entrants", Some(b.as_bytes()), &[]);
    assert_eq!(post("{").0, 400);
    assert_eq!(post(r#"{"name": "a b", "kind": "live"}"#).0, 400);
    assert_eq!(post(r#"{"name": "x", "kind": "robot"}"#).0, 400);
    assert_eq!(post(r#"{"name": "mine", "kind": "live"}"#).0, 409);
    register(&l, "two", "live");
    register(&l, "three", "live");
    let (code, text) = post(r#"{"name": "four", "kind": "live"}"#);
    assert_eq!(code, 507, "{text}");
    // removal needs the admin token
    let (code, _) = http(
        &l.url,
        "DELETE",
        "/api/entrants/2",
        None,
        &[("Authorization", &auth)],
    );
    assert_eq!(code, 403);
    let (code, _) = http(
        &l.url,
        "DELETE",
        "/api/entrants/2",
        None,
        &[("Authorization", &format!("Bearer {ADMIN}"))],
    );
    assert_eq!(code, 204);
    assert_eq!(l.json("/api/entrants/2")["entrant"]["removed"], true);
    // unknown ids: 404
    assert_eq!(l.get("/api/entrants/99").0, 404);
    assert_eq!(l.get("/api/matches/99").0, 404);
    // a live seat for a policy entrant: 400
    let (code, _) = http(
        &l.url,
        "GET",
        "/api/live/seat?wait=0",
        None,
        &[("Authorization", &auth)],
    );
    assert_eq!(code, 400);
    // a rotated token: the new one works, the old one is refused from then on
    let rotate = |auth: &str| {
        http(
            &l.url,
            "POST",
            &format!("/api/entrants/{id}/token"),
            None,
            &[("Authorization", auth)],
        )
    };
    let (code, text) = rotate(&auth);
    assert_eq!(code, 200, "{text}");
    let fresh: serde_json::Value = serde_json::from_str(&text).unwrap();
    let fresh = format!("Bearer {}", fresh["token"].as_str().unwrap());
    assert_eq!(rotate(&auth).0, 403, "the old token is refused");
    assert_eq!(rotate(&fresh).0, 200, "the new one works");
}

#[test]
fn too_many_requests_are_refused_with_429() {
    let dir = tmp("rate");
    let l = Ladder::start(
        &db_of(&dir),
        &dir.join("data"),
        &["--requests-per-minute", "5", "--max-matches", "0"],
    );
    let codes: Vec<u16> = (0..8).map(|_| l.get("/api/standings").0).collect();
    assert_eq!(&codes[..5], &[200; 5]);
    assert_eq!(codes[7], 429, "{codes:?}");
}

/// Finished matches, by id.
fn done(l: &Ladder) -> HashMap<i64, serde_json::Value> {
    l.json("/api/matches?limit=10000")
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["state"] == "done")
        .map(|m| (m["id"].as_i64().unwrap(), m.clone()))
        .collect()
}

#[test]
fn matches_are_rated_recorded_with_replays_and_shown_and_a_sigkill_loses_nothing() {
    let dir = tmp("kill");
    let db = db_of(&dir);
    let data = dir.join("data");
    let tshct = format!("tshct={}", policy("seed0/tshct/policy"));
    let args = [
        "--minutes",
        "2",
        "--builtins",
        "scripted,random",
        "--policy",
        &tshct,
        "--seed",
        "5",
    ];
    let mut l = Ladder::start(&db, &data, &args);
    // three matches finished and a fourth under way: then SIGKILL
    l.wait_for("/api/matches?limit=10000", 600, |v| {
        let ms = v.as_array().unwrap();
        ms.iter().filter(|m| m["state"] == "done").count() >= 3
            && ms.iter().any(|m| m["state"] == "running")
    });
    l.kill();
    let mut l = Ladder::start(&db, &data, &args);
    let before = done(&l);
    let all = l.json("/api/matches?limit=10000");
    let void: Vec<&serde_json::Value> = all
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["state"] == "void")
        .collect();
    assert_eq!(
        void.len(),
        1,
        "the match in play when killed is void: {all}"
    );
    let void_id = void[0]["id"].as_i64().unwrap();
    // it is played again (same sides, same seed) before anything else
    let replay = l.wait_for("/api/matches?limit=10000", 600, |v| {
        v.as_array()
            .unwrap()
            .iter()
            .any(|m| m["replaces"] == void_id && m["state"] == "done")
    });
    let again = replay
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["replaces"] == void_id)
        .unwrap()
        .clone();
    assert_eq!(
        (&again["home"], &again["away"], &again["seed"]),
        (&void[0]["home"], &void[0]["away"], &void[0]["seed"])
    );
    l.kill();
    let l = Ladder::start(&db, &data, &args);
    let after = done(&l);
    // every result finished before the kill is there unchanged
    for (id, m) in &before {
        assert_eq!(after.get(id), Some(m), "match {id} changed");
    }
    // no game counted twice: each entrant's record is the sum of its finished matches, and its
    // rating the Glicko-2 replay of them in order
    let standings = l.json("/api/standings");
    let mut ids: Vec<i64> = after.keys().copied().collect();
    ids.sort();
    let mut r: HashMap<i64, ladder::glicko::Rating> = HashMap::new();
    let mut games: HashMap<i64, i64> = HashMap::new();
    for id in &ids {
        let m = &after[id];
        let (h, a) = (m["home"].as_i64().unwrap(), m["away"].as_i64().unwrap());
        let (hg, ag) = (
            m["home_goals"].as_i64().unwrap(),
            m["away_goals"].as_i64().unwrap(),
        );
        let s = if hg > ag {
            1.0
        } else if hg == ag {
            0.5
        } else {
            0.0
        };
        let (rh, ra) = ladder::glicko::after_game(
            r.get(&h).unwrap_or(&ladder::glicko::START),
            r.get(&a).unwrap_or(&ladder::glicko::START),
            s,
        );
        r.insert(h, rh);
        r.insert(a, ra);
        *games.entry(h).or_default() += 1;
        *games.entry(a).or_default() += 1;
    }
    for e in standings.as_array().unwrap() {
        let id = e["id"].as_i64().unwrap();
        assert_eq!(
            e["games"].as_i64().unwrap(),
            games.get(&id).copied().unwrap_or(0),
            "{e}"
        );
        if let Some(x) = r.get(&id) {
            assert!(
                (e["rating"].as_f64().unwrap() - x.rating).abs() < 1e-6,
                "{e} vs {x:?}"
            );
        }
    }
    // both sides at home equally often in every pairing (within one)
    let mut home: HashMap<(i64, i64), i64> = HashMap::new();
    for m in after.values() {
        *home
            .entry((m["home"].as_i64().unwrap(), m["away"].as_i64().unwrap()))
            .or_default() += 1;
    }
    for (&(h, a), n) in &home {
        assert!(
            (n - home.get(&(a, h)).copied().unwrap_or(0)).abs() <= 1,
            "{home:?}"
        );
    }
    // the replay of every in-process match, in the viewer; the pages
    let first = ids[0];
    let (code, page) = l.get(&format!("/matches/{first}/replay.html"));
    assert_eq!(code, 200);
    assert!(
        page.contains("<canvas") || page.contains("<svg"),
        "{}",
        &page[..page.len().min(300)]
    );
    let (code, bytes) = l.get(&format!("/api/matches/{first}/replay"));
    assert_eq!(code, 200);
    assert!(bytes.starts_with("SOCREPL"));
    let (code, board) = l.get("/");
    assert_eq!(code, 200);
    for name in ["tshct", "scripted", "random"] {
        assert!(board.contains(name), "{name} missing from the leaderboard");
    }
    let (code, ep) = l.get("/entrants/1");
    assert_eq!(code, 200);
    assert!(ep.contains("<svg") && ep.contains("Head to head"));
}
