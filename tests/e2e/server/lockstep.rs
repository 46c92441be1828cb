//! Lockstep between two client teams: the deadline and a late client playing stop, a client
//! that disconnects mid-match, and a panic that fails its match alone.

use std::time::Duration;

use env_server::server::ServerConfig;
use soccer_proto::v1 as pb;
use soccer_world::{derive_seed, SoccerEnv, TeamAction, WorldConfig};
use tonic::Code;

use crate::support::*;

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_clients_in_lockstep_and_a_late_client_plays_stop() {
    let server = TestServer::default().await;
    let mut home = server.client().await;
    let mut away = server.client().await;
    let mut req = create(3, 1, pb::Driver::Client, pb::Driver::Client);
    req.deadline_ms = 300;
    req.rules = Some(pb::Rules {
        kickoff: false,
        ..Default::default()
    });
    let m = started_match(&mut home, req).await;
    // both send: one decision, both get it
    let (mid, ht, at) = (
        m.match_id.clone(),
        m.home_token.clone(),
        m.away_token.clone(),
    );
    let h = tokio::spawn({
        let mut c = home.clone();
        let (mid, t) = (mid.clone(), ht.clone());
        async move { c.step(step_req(&mid, &t, [0; 5])).await }
    });
    tokio::time::sleep(Duration::from_millis(50)).await;
    let a = away
        .step(step_req(&mid, &at, [0; 5]))
        .await
        .expect("away step")
        .into_inner();
    let h = h.await.expect("join").expect("home step").into_inner();
    assert_eq!(h.worlds[0].frame, 2);
    assert_eq!(a.worlds[0].frame, 2, "one decision for both");
    assert_eq!((h.late_decisions, a.late_decisions), (0, 0));
    // only home sends: after the deadline the away team plays stop and is counted late
    let before = std::time::Instant::now();
    let h = home
        .step(step_req(&mid, &ht, [0; 5]))
        .await
        .expect("home step")
        .into_inner();
    assert!(before.elapsed() >= Duration::from_millis(250));
    assert_eq!(h.worlds[0].frame, 4);
    let a = away
        .observe(pb::ObserveRequest {
            match_id: mid.clone(),
            token: at.clone(),
        })
        .await
        .expect("observe")
        .into_inner();
    assert_eq!(a.late_decisions, 1);
    // the same two decisions in process, the second with the away team stopped, give the
    // same observation bit for bit
    let mut cfg = WorldConfig::default();
    cfg.rules.kickoff = false;
    let mut env = SoccerEnv::new(cfg, derive_seed(3, 0)).expect("env");
    let fwd = TeamAction::Discrete(vec![0; 5]);
    env.step(&SoccerEnv::commands(&fwd, &fwd).expect("valid"))
        .expect("step");
    let s = env
        .step(&SoccerEnv::commands(&fwd, &TeamAction::stop()).expect("valid"))
        .expect("step");
    let o: Vec<f32> = s.teams[1].obs.iter().flatten().copied().collect();
    assert_eq!(bits(&a.worlds[0].obs), bits(&o));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_disconnects_mid_match_leaves_other_matches_alone() {
    let server = TestServer::default().await;
    let mut steady = server.client().await;
    let m2 = started_match(
        &mut steady,
        create(9, 1, pb::Driver::Client, pb::Driver::Random),
    )
    .await;
    {
        // a client creates a lockstep match, steps once (it waits on the other team) and vanishes
        let mut gone = server.client().await;
        let mut req = create(8, 1, pb::Driver::Client, pb::Driver::Client);
        req.deadline_ms = 5000;
        let m1 = started_match(&mut gone, req).await;
        let pending = tokio::spawn(async move {
            gone.step(step_req(&m1.match_id, &m1.home_token, [0; 5]))
                .await
        });
        tokio::time::sleep(Duration::from_millis(50)).await;
        pending.abort();
    }
    for k in 0..20 {
        let r = steady
            .step(step_req(&m2.match_id, &m2.home_token, [k % 20, 0, 0, 0, 0]))
            .await
            .expect("steady step")
            .into_inner();
        assert_eq!(r.worlds[0].frame, 2 * (k + 1));
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panic_fails_its_match_alone() {
    const DOOMED: u64 = 0xD00D;
    let server = TestServer::start(ServerConfig {
        panic_on_seed: Some(DOOMED),
        ..ServerConfig::default()
    })
    .await;
    let mut c = server.client().await;
    let (ok_id, ok_t, _) = client_vs_scripted(&mut c, 1).await;
    let (bad_id, bad_t, bad_owner) = client_vs_scripted(&mut c, DOOMED).await;
    // the healthy match steps all along, on another connection, while the doomed one panics
    let addr = server.addr;
    let (ok_id2, ok_t2) = (ok_id.clone(), ok_t.clone());
    let healthy = tokio::spawn(async move {
        let mut c =
            soccer_proto::v1::soccer_client::SoccerClient::connect(format!("http://{addr}"))
                .await
                .expect("connect");
        for k in 0..200 {
            c.step(step_req(&ok_id2, &ok_t2, [k % 20, 1, 2, 3, 4]))
                .await
                .expect("the other match steps");
        }
    });
    let err = c
        .step(step_req(&bad_id, &bad_t, [0, 1, 2, 3, 4]))
        .await
        .expect_err("the panic comes back as a status");
    assert_eq!(err.code(), Code::Internal, "{err:?}");
    assert!(
        err.message().contains(&bad_id) && err.message().contains("panicked"),
        "{}",
        err.message()
    );
    for _ in 0..3 {
        let err = c
            .step(step_req(&bad_id, &bad_t, [0, 1, 2, 3, 4]))
            .await
            .expect_err("failed");
        assert_eq!(err.code(), Code::FailedPrecondition, "{err:?}");
        assert!(err.message().contains("failed"), "{}", err.message());
    }
    let err = c
        .observe(pb::ObserveRequest {
            match_id: bad_id.clone(),
            token: bad_t.clone(),
        })
        .await
        .expect_err("failed");
    assert_eq!(err.code(), Code::FailedPrecondition);
    healthy.await.expect("the other match was untouched");
    c.step(step_req(&ok_id, &ok_t, [0, 1, 2, 3, 4]))
        .await
        .expect("still stepping");
    // a failed match can still be closed
    c.close_match(pb::CloseMatchRequest {
        match_id: bad_id,
        token: bad_owner,
    })
    .await
    .expect("close");
    server.stop().await;
}
