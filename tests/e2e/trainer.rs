//! The trainer against a real server: the remote back-end gives the same run as in process.

use std::path::PathBuf;

use trainer::{read_metrics, Games, OpponentSpec, Run, TrainConfig, WarmupOpponent};

use crate::support::{stopping_client, TestServer};

fn cfg() -> TrainConfig {
    let mut c = TrainConfig::from_file(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/quick.toml"
    )))
    .expect("quick preset");
    c.windows = 64;
    c.envs = 4;
    c.log_every = 16;
    c.checkpoint_every = 32;
    c.eval.every = 0;
    c.eval.games = 1;
    c.eval.minutes = 0.1;
    c.selfplay.opponent = OpponentSpec::Scripted;
    c
}

fn core(dir: &std::path::Path) -> Vec<String> {
    read_metrics(&dir.join("metrics.jsonl"))
        .expect("metrics")
        .into_iter()
        .map(|mut m| {
            m.retain(|k, _| !k.starts_with("perf/"));
            serde_json_line(&m)
        })
        .collect()
}

fn serde_json_line(m: &serde_json::Map<String, serde_json::Value>) -> String {
    serde_json::to_string(m).expect("json")
}

/// The learner's weights as bits.
fn weight_bits(r: &Run) -> Vec<u32> {
    r.learner()
        .agents()
        .params
        .iter()
        .flat_map(|p| p.iter().map(|v| v.to_bits()))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_training_matches_in_process_training() {
    let server = TestServer::default().await;
    let addr = server.addr.to_string();
    let base = std::env::temp_dir().join(format!("e2e-remote-{}", std::process::id()));
    let (a, b) = (base.join("local"), base.join("remote"));
    let _ = std::fs::remove_dir_all(&base);
    let (wa, wb) = tokio::task::spawn_blocking(move || {
        let mut local = Run::new(cfg(), &a, &candle_core::Device::Cpu)
            .expect("run")
            .quiet();
        local.run().expect("trains in process");
        let mut remote = Run::new_on(
            cfg(),
            &b,
            &candle_core::Device::Cpu,
            &Games::Servers(vec![addr]),
        )
        .expect("run")
        .quiet();
        remote.run().expect("trains over gRPC");
        assert_eq!(core(&a), core(&b), "same metrics");
        (weight_bits(&local), weight_bits(&remote))
    })
    .await
    .expect("join");
    assert_eq!(wa, wb, "same weights, bit for bit");
    server.stop().await;
}

/// Self-play with `warmup` as the warm-up team, a snapshot at 16 windows and `keep_warmup`,
/// for `windows` windows, over a server and in process: the same run, metric for metric,
/// weight for weight. The away team is this client's; on the warm-up team's turns the server
/// plays the scripted (or idle) team for it (`TeamActions.driver`), the random team is drawn
/// by the client from the run's generator.
async fn self_play_over_a_server_matches_in_process(warmup: WarmupOpponent, windows: u64) {
    let server = TestServer::default().await;
    let addr = server.addr.to_string();
    let base = std::env::temp_dir().join(format!(
        "e2e-remote-selfplay-{warmup:?}-{}",
        std::process::id()
    ));
    let (a, b) = (base.join("local"), base.join("remote"));
    let _ = std::fs::remove_dir_all(&base);
    let mut c = cfg();
    c.windows = windows;
    c.selfplay.opponent = OpponentSpec::SelfPlay;
    c.selfplay.warmup_opponent = warmup;
    c.selfplay.keep_warmup = true;
    c.selfplay.snapshot_every = 16;
    c.selfplay.schedule = vec![16];
    c.selfplay.lag = 16;
    c.selfplay.pool = 1;
    let (wa, wb) = tokio::task::spawn_blocking(move || {
        let mut local = Run::new(c.clone(), &a, &candle_core::Device::Cpu)
            .expect("run")
            .quiet();
        local.run().expect("self-play in process");
        let mut remote = Run::new_on(
            c,
            &b,
            &candle_core::Device::Cpu,
            &Games::Servers(vec![addr]),
        )
        .expect("self-play with a built-in warm-up team over --server")
        .quiet();
        remote.run().expect("self-play over gRPC");
        assert_eq!(core(&a), core(&b), "same metrics");
        (weight_bits(&local), weight_bits(&remote))
    })
    .await
    .expect("join");
    assert_eq!(wa, wb, "same weights, bit for bit");
    let _ = std::fs::remove_dir_all(&base);
    server.stop().await;
}

/// 64 windows: the opponent is the scripted team, the scripted team (the turn after the one
/// snapshot), the snapshot, then the scripted team again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_self_play_with_a_scripted_warm_up_matches_in_process() {
    self_play_over_a_server_matches_in_process(WarmupOpponent::Scripted, 64).await;
}

/// 32 windows, all the random team's (shorter: what it checks is the random team's draws).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_self_play_with_a_random_warm_up_matches_in_process() {
    self_play_over_a_server_matches_in_process(WarmupOpponent::Random, 32).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn training_against_a_joined_remote_opponent() {
    let server = TestServer::default().await;
    let addr = server.addr.to_string();
    let base = std::env::temp_dir().join(format!("e2e-joined-{}", std::process::id()));
    let (a, b) = (base.join("idle"), base.join("joined"));
    let _ = std::fs::remove_dir_all(&base);
    tokio::task::spawn_blocking(move || {
        let mut c = cfg();
        c.windows = 32;
        c.selfplay.opponent = OpponentSpec::Idle;
        let mut local = Run::new(c.clone(), &a, &candle_core::Device::Cpu)
            .expect("run")
            .quiet();
        local.run().expect("trains in process against idle");
        c.selfplay.opponent = OpponentSpec::Remote;
        assert!(
            Run::new(c.clone(), &b, &candle_core::Device::Cpu).is_err(),
            "a remote opponent needs --server"
        );
        let mut remote = Run::new_on(
            c,
            &b,
            &candle_core::Device::Cpu,
            &Games::Servers(vec![addr]),
        )
        .expect("run")
        .quiet();
        let seats = remote.seats();
        assert_eq!(seats.len(), 1);
        let client = stopping_client(&seats[0], true);
        remote.run().expect("trains against the joined client");
        drop(remote); // closes the match: the client sees NOT_FOUND and ends
        let decisions = client.join().expect("client thread");
        assert!(
            decisions > 32 * 4,
            "the client played: {decisions} decisions"
        );
        // the client stops every robot, as the idle team does: the same run
        assert_eq!(core(&a), core(&b), "same metrics");
    })
    .await
    .expect("join");
    server.stop().await;
}

/// The remote back-end's decisions go over a Play stream, and a refused decision (orders for a
/// game that is not there) leaves the back-end able to go on (the stream opened again).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_remote_back_end_plays_over_a_stream_and_recovers_from_a_refusal() {
    use rand::SeedableRng;
    use soccer_world::{BuiltIn, Command, WorldConfig, ROBOTS_PER_TEAM};
    // the remote back-end itself (the trainer's inside, as its own tests reach it)
    use trainer::running::backend::{Away, Backend};
    use trainer::running::remote::{Remote, RemoteAway};

    let server = TestServer::default().await;
    let addr = server.addr.to_string();
    tokio::task::spawn_blocking(move || {
        let mut r = Remote::connect(
            &[addr],
            &WorldConfig::default(),
            2,
            3,
            RemoteAway::Server(BuiltIn::Idle),
        )
        .expect("connect");
        assert!(r.streamed(), "the server has Play: the back-end streams");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let stop = [Command::STOP; ROBOTS_PER_TEAM];
        for _ in 0..3 {
            let out = r
                .step(&[stop, stop], Away::BuiltIn(BuiltIn::Idle), &mut rng)
                .expect("a streamed decision");
            assert_eq!(out.len(), 2);
        }
        let mut bad = stop;
        bad[2].left = 7.0;
        assert!(
            r.step(&[bad, stop], Away::BuiltIn(BuiltIn::Idle), &mut rng)
                .is_err(),
            "a wheel fraction of 7 is refused"
        );
        r.step(&[stop, stop], Away::BuiltIn(BuiltIn::Idle), &mut rng)
            .expect("the next decision, on a new stream");
    })
    .await
    .expect("join");
    server.stop().await;
}
