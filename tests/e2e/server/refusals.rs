//! What the server refuses: every bad request with its status, the limits and idle reaping,
//! and the auth token on every call.

use std::time::Duration;

use env_server::server::ServerConfig;
use soccer_proto::v1 as pb;
use tonic::Code;

use crate::support::*;

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_bad_request_gets_its_status() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let m = new_match(&mut c, create(1, 1, pb::Driver::Client, pb::Driver::Client)).await;
    let (mid, t, owner) = (
        m.match_id.clone(),
        m.home_token.clone(),
        m.owner_token.clone(),
    );
    // step before reset
    let err = step_refused(&mut c, step_req(&mid, &t, [0; 5])).await;
    assert_eq!(err.code(), Code::FailedPrecondition, "{err}");
    // a team's token (either team's) does not reset, snapshot, restore or close the match:
    // the owner's does (docs/server.md, credentials)
    for team in [&t, &m.away_token] {
        let reset = c
            .reset(pb::ResetRequest {
                match_id: mid.clone(),
                token: team.clone(),
                worlds: vec![],
            })
            .await
            .expect_err("a team's token resets nothing");
        assert_eq!(reset.code(), Code::PermissionDenied, "{reset}");
        assert!(reset.message().contains("owner token"), "{reset}");
        let snap = c
            .snapshot(pb::SnapshotRequest {
                match_id: mid.clone(),
                token: team.clone(),
            })
            .await
            .expect_err("a team's token snapshots nothing");
        assert_eq!(snap.code(), Code::PermissionDenied);
        let restore = c
            .restore(restore_req(&mid, team, b"x".to_vec()))
            .await
            .expect_err("a team's token restores nothing");
        assert_eq!(restore.code(), Code::PermissionDenied);
        let close = c
            .close_match(pb::CloseMatchRequest {
                match_id: mid.clone(),
                token: team.clone(),
            })
            .await
            .expect_err("a team's token closes nothing");
        assert_eq!(close.code(), Code::PermissionDenied);
    }
    // refused, nothing changed: the match still waits for its first Reset
    let err = step_refused(&mut c, step_req(&mid, &t, [0; 5])).await;
    assert_eq!(err.code(), Code::FailedPrecondition, "{err}");
    reset_all(&mut c, &mid, &owner).await;
    // bad action id: INVALID_ARGUMENT naming the robot and value
    let err = step_refused(&mut c, step_req(&mid, &t, [0, 0, 0, 0, 99])).await;
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(
        err.message().contains("home.F2") && err.message().contains("99"),
        "{}",
        err.message()
    );
    // NaN raw command
    let nan = pb::TeamActions {
        raw: vec![
            pb::RawCommand {
                left: f32::NAN,
                ..Default::default()
            };
            5
        ],
        ..Default::default()
    };
    let err = step_refused(&mut c, step_worlds(&mid, &t, vec![nan])).await;
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(err.message().contains("left"), "{}", err.message());
    // wrong world count, wrong robot count
    let err = step_refused(&mut c, step_worlds(&mid, &t, discrete(3, [0; 5]))).await;
    assert_eq!(err.code(), Code::InvalidArgument);
    let two_robots = pb::TeamActions {
        discrete: vec![1, 2],
        ..Default::default()
    };
    let err = step_refused(&mut c, step_worlds(&mid, &t, vec![two_robots])).await;
    assert_eq!(err.code(), Code::InvalidArgument);
    // unknown match, wrong token, the away token cannot act for home
    let err = c
        .observe(pb::ObserveRequest {
            match_id: "nope".into(),
            token: t.clone(),
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::NotFound);
    let err = c
        .observe(pb::ObserveRequest {
            match_id: mid.clone(),
            token: "forged".into(),
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::PermissionDenied);
    let err = step_refused(
        &mut c,
        step_both(
            &mid,
            &m.away_token,
            discrete(1, [0; 5]),
            &m.away_token,
            discrete(1, [0; 5]),
        ),
    )
    .await;
    assert_eq!(err.code(), Code::InvalidArgument);
    // bad create: unknown driver, zero frame skip is the default but a broken reward is not
    let mut req = create(1, 1, pb::Driver::Client, pb::Driver::Idle);
    req.home = 42;
    assert_eq!(
        c.create_match(req).await.expect_err("refused").code(),
        Code::InvalidArgument
    );
    let mut req = create(1, 1, pb::Driver::Client, pb::Driver::Idle);
    req.reward = Some(pb::RewardCoefficients {
        target: f32::INFINITY,
        ..Default::default()
    });
    assert_eq!(
        c.create_match(req).await.expect_err("refused").code(),
        Code::InvalidArgument
    );
    // Recording: of a match created without record, with a forged token, of a world the
    // match lacks; record with games too long to keep
    let rec = |token: &str, world: u32| pb::RecordingRequest {
        match_id: mid.clone(),
        token: token.into(),
        world,
    };
    let code = |r: Result<_, tonic::Status>| r.map(|_| ()).expect_err("refused").code();
    assert_eq!(
        code(c.recording(rec(&t, 0)).await),
        Code::FailedPrecondition
    );
    assert_eq!(
        code(c.recording(rec("forged", 0)).await),
        Code::PermissionDenied
    );
    let mut req = create(1, 1, pb::Driver::Client, pb::Driver::Idle);
    req.record = true;
    let rm = new_match(&mut c, req).await;
    reset_all(&mut c, &rm.match_id, &rm.owner_token).await;
    let err = c
        .recording(pb::RecordingRequest {
            match_id: rm.match_id.clone(),
            token: rm.home_token.clone(),
            world: 1,
        })
        .await
        .map(|_| ())
        .expect_err("no world 1");
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(err.message().contains("world 1"), "{}", err.message());
    req.half_frames = 100_000;
    let err = c.create_match(req).await.expect_err("too long to record");
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(err.message().contains("record"), "{}", err.message());
    // after all that, the match still plays: one client drives both teams
    let r = c
        .step(step_both(
            &mid,
            &t,
            discrete(1, [0; 5]),
            &m.away_token,
            discrete(1, [1; 5]),
        ))
        .await
        .expect("both teams")
        .into_inner();
    assert_eq!(r.worlds[0].frame, 2);
    assert_eq!(r.other_worlds.len(), 1);
    c.close_match(pb::CloseMatchRequest {
        match_id: mid.clone(),
        token: owner.clone(),
    })
    .await
    .expect("close");
    assert_eq!(
        c.observe(pb::ObserveRequest {
            match_id: mid,
            token: t
        })
        .await
        .expect_err("closed")
        .code(),
        Code::NotFound
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn limits_and_idle_reaping() {
    let server = TestServer::start(limits(2, 4, Duration::from_millis(300))).await;
    let mut c = server.client().await;
    let err = c
        .create_match(create(1, 5, pb::Driver::Client, pb::Driver::Idle))
        .await
        .expect_err("too many worlds");
    assert_eq!(err.code(), Code::ResourceExhausted);
    let a = new_match(&mut c, create(1, 4, pb::Driver::Client, pb::Driver::Idle)).await;
    new_match(&mut c, create(2, 1, pb::Driver::Client, pb::Driver::Idle)).await;
    let err = c
        .create_match(create(3, 1, pb::Driver::Client, pb::Driver::Idle))
        .await
        .expect_err("too many matches");
    assert_eq!(err.code(), Code::ResourceExhausted);
    tokio::time::sleep(Duration::from_millis(700)).await;
    let err = c
        .observe(pb::ObserveRequest {
            match_id: a.match_id,
            token: a.home_token,
        })
        .await
        .expect_err("reaped");
    assert_eq!(err.code(), Code::NotFound);
    c.create_match(create(3, 1, pb::Driver::Client, pb::Driver::Idle))
        .await
        .expect("room again");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auth_token_is_checked_on_every_call() {
    let server = TestServer::start(ServerConfig {
        auth_token: Some("s3cret".into()),
        ..ServerConfig::default()
    })
    .await;
    let mut c = server.client().await;
    let err = c
        .get_spec(pb::GetSpecRequest {})
        .await
        .expect_err("no token");
    assert_eq!(err.code(), Code::Unauthenticated);
    let mut req = tonic::Request::new(pb::GetSpecRequest {});
    req.metadata_mut()
        .insert("authorization", "Bearer wrong".parse().expect("ascii"));
    assert_eq!(
        c.get_spec(req).await.expect_err("wrong token").code(),
        Code::Unauthenticated
    );
    let mut req = tonic::Request::new(pb::GetSpecRequest {});
    req.metadata_mut()
        .insert("authorization", "Bearer s3cret".parse().expect("ascii"));
    c.get_spec(req).await.expect("right token");
    server.stop().await;
}
