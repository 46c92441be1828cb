//! Stalling live agents (docs/ladder.md, bounded matches): one that plays far slower than its
//! game's time, one that takes its seats and never connects, and two that join their seats
//! and never step (so that two of them may face each other, both live, neither playing).
//! Every match with a live side ends within its wall-clock limit (a forfeit, or void when
//! neither side played); each stalling entrant is backed off, visibly on its entrant page;
//! and the built-in teams' matches go on being played all the while.

mod support;

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::v1 as pb;
use support::{http, register, Ladder};
use tonic::transport::Channel;

const MINUTES: f64 = 0.1;
const JOIN_S: u64 = 2;
const WALL_FACTOR: f64 = 3.0;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ladder-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A seat, when one comes within a short poll.
fn poll(url: &str, token: &str) -> Option<serde_json::Value> {
    let (code, body) = http(
        url,
        "GET",
        "/api/live/seat?wait=2",
        None,
        &[("Authorization", &format!("Bearer {token}"))],
    );
    (code == 200).then(|| serde_json::from_str(&body).unwrap())
}

async fn channel(addr: &str) -> Option<Channel> {
    Channel::from_shared(format!("http://{addr}"))
        .ok()?
        .connect()
        .await
        .ok()
}

/// Plays every seat over soccer.v1, `pause` before each decision (6 times slower than the
/// game's own time), until the match ends or is taken away.
async fn slow(url: String, token: String, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::Relaxed) {
        let (u, t) = (url.clone(), token.clone());
        let Some(s) = tokio::task::spawn_blocking(move || poll(&u, &t))
            .await
            .unwrap()
        else {
            continue;
        };
        let Some(ch) = channel(s["server"].as_str().unwrap()).await else {
            continue;
        };
        let mut c = pb::soccer_client::SoccerClient::new(ch);
        let (mid, tok) = (
            s["match_id"].as_str().unwrap(),
            s["token"].as_str().unwrap(),
        );
        while !stop.load(Ordering::Relaxed) {
            tokio::time::sleep(Duration::from_millis(600)).await;
            let r = c
                .step(pb::StepRequest {
                    match_id: mid.into(),
                    token: tok.into(),
                    worlds: vec![pb::TeamActions {
                        discrete: vec![1, 2, 3, 4, 5],
                        ..Default::default()
                    }],
                    ..Default::default()
                })
                .await;
            match r {
                Ok(r) if !r.get_ref().worlds[0].game_over => {}
                _ => break,
            }
        }
    }
}

/// Takes every seat and never connects.
async fn ghost(url: String, token: String, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::Relaxed) {
        let (u, t) = (url.clone(), token.clone());
        let _ = tokio::task::spawn_blocking(move || poll(&u, &t)).await;
    }
}

/// Joins every seat over dm_env_rpc and holds it without ever stepping.
async fn statue(url: String, token: String, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::Relaxed) {
        let (u, t) = (url.clone(), token.clone());
        let Some(s) = tokio::task::spawn_blocking(move || poll(&u, &t))
            .await
            .unwrap()
        else {
            continue;
        };
        let Some(ch) = channel(s["server"].as_str().unwrap()).await else {
            continue;
        };
        let mut client = dm::environment_client::EnvironmentClient::new(ch);
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        let Ok(answers) = client
            .process(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
        else {
            continue;
        };
        let text = |v: &str| dm::Tensor {
            payload: Some(dm::tensor::Payload::Strings(dm::tensor::StringArray {
                array: vec![v.into()],
            })),
            shape: vec![],
        };
        let join = dm::EnvironmentRequest {
            payload: Some(dm::environment_request::Payload::JoinWorld(
                dm::JoinWorldRequest {
                    world_name: s["match_id"].as_str().unwrap().into(),
                    settings: HashMap::from([(
                        "token".to_string(),
                        text(s["token"].as_str().unwrap()),
                    )]),
                },
            )),
        };
        let _ = tx.send(join).await;
        // seated, alive, silent: the connection is held while the next seat is polled for
        tokio::spawn(async move {
            let _keep = (tx, answers);
            tokio::time::sleep(Duration::from_secs(120)).await;
        });
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn stalling_agents_end_within_the_wall_clock_limit_and_the_ladder_plays_on() {
    let dir = tmp("stalling");
    let l = Arc::new(Ladder::start(
        &support::fresh_db(&dir),
        &dir.join("data"),
        &[
            "--minutes",
            &MINUTES.to_string(),
            "--builtins",
            "scripted,random",
            "--workers",
            "5",
            "--join-timeout-s",
            &JOIN_S.to_string(),
            "--deadline-ms",
            "100",
            "--wall-factor",
            &WALL_FACTOR.to_string(),
            "--max-late-share",
            "0.25",
        ],
    ));
    let stop = Arc::new(AtomicBool::new(false));
    let names = ["slow", "ghost", "statue-a", "statue-b"];
    let mut ids = Vec::new();
    let mut agents = Vec::new();
    for n in names {
        let (id, token) = register(&l, n, "live");
        ids.push(id);
        let (url, stop) = (l.url.clone(), stop.clone());
        agents.push(match n {
            "slow" => tokio::spawn(slow(url, token, stop)),
            "ghost" => tokio::spawn(ghost(url, token, stop)),
            _ => tokio::spawn(statue(url, token, stop)),
        });
    }
    // until every stalling entrant has been backed off at least once (its page says so)
    let t0 = Instant::now();
    let lw = l.clone();
    let ids2 = ids.clone();
    tokio::task::spawn_blocking(move || loop {
        let backed: Vec<bool> = ids2
            .iter()
            .map(|id| !lw.json(&format!("/api/entrants/{id}"))["backoff"].is_null())
            .collect();
        if backed.iter().all(|b| *b) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(240),
            "not every stalling entrant was backed off: {backed:?}"
        );
        std::thread::sleep(Duration::from_millis(500));
    })
    .await
    .unwrap();
    stop.store(true, Ordering::Relaxed);
    for a in agents {
        a.abort();
    }
    let lp = l.clone();
    let id0 = ids[0];
    let page = tokio::task::spawn_blocking(move || lp.get(&format!("/entrants/{id0}")).1)
        .await
        .unwrap();
    assert!(
        page.contains("Backed off"),
        "the entrant page shows the back-off"
    );
    let lm = l.clone();
    let all = tokio::task::spawn_blocking(move || lm.json("/api/matches?limit=10000"))
        .await
        .unwrap();
    let live: std::collections::HashSet<i64> = ids.iter().copied().collect();
    let wall = WALL_FACTOR * MINUTES * 60.0 + JOIN_S as f64;
    let (mut live_ended, mut builtin_done, mut voids) = (0, 0, 0);
    let mut first_live_start = i64::MAX;
    let mut last_live_end = 0;
    for m in all.as_array().unwrap() {
        let (h, a) = (m["home"].as_i64().unwrap(), m["away"].as_i64().unwrap());
        let ended = m["state"] == "done" || m["state"] == "void";
        if !ended || m["started_ms"].is_null() {
            continue;
        }
        let took = (m["finished_ms"].as_i64().unwrap() - m["started_ms"].as_i64().unwrap()) as f64
            / 1000.0;
        if live.contains(&h) || live.contains(&a) {
            live_ended += 1;
            voids += (m["state"] == "void") as u32;
            // the limit, and the bounds' own polling (a second) and closing
            assert!(
                took <= wall + 5.0,
                "match {m} took {took} s, the limit is {wall} s"
            );
            if m["state"] == "done" {
                assert!(!m["forfeit"].is_null(), "a stalling side forfeits: {m}");
            }
            first_live_start = first_live_start.min(m["started_ms"].as_i64().unwrap());
            last_live_end = last_live_end.max(m["finished_ms"].as_i64().unwrap());
        }
    }
    for m in all.as_array().unwrap() {
        let (h, a) = (m["home"].as_i64().unwrap(), m["away"].as_i64().unwrap());
        if m["state"] == "done" && !live.contains(&h) && !live.contains(&a) {
            let f = m["finished_ms"].as_i64().unwrap();
            builtin_done += (f > first_live_start && f < last_live_end) as u32;
        }
    }
    eprintln!(
        "{live_ended} matches with a stalling side ended ({voids} void), {builtin_done} built-in \
         matches finished meanwhile, in {:?}",
        t0.elapsed()
    );
    assert!(live_ended >= 3, "{all}");
    assert!(
        builtin_done >= 3,
        "the ladder kept playing other matches: {builtin_done}"
    );
}
