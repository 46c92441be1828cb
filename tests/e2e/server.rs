//! The soccer.v1 server over real sockets: trajectories equal to the in-process world, lockstep,
//! deadlines, snapshots, every error status, limits and reaping, tokens, isolation.

use std::time::Duration;

use env_server::server::ServerConfig;
use rand::{Rng, SeedableRng};
use soccer_proto::v1 as pb;
use soccer_world::{derive_seed, Command, SoccerEnv, TeamAction, WorldConfig, N_ROBOTS};
use tonic::Code;

use crate::support::*;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_game_over_grpc_matches_the_in_process_world_bit_for_bit() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let spec = c
        .get_spec(pb::GetSpecRequest {})
        .await
        .expect("spec")
        .into_inner();
    assert_eq!(spec.actions.len(), 20);
    assert_eq!(spec.observation.len() as u32, spec.obs_dim);
    let mut req = create(11, 2, pb::Driver::Client, pb::Driver::Idle);
    req.half_frames = 100;
    let m = c.create_match(req).await.expect("create").into_inner();
    let first = reset_all(&mut c, &m.match_id, &m.home_token).await;
    let mut cfg = WorldConfig::default();
    cfg.timing.half_frames = 100;
    let mut local: Vec<SoccerEnv> = (0..2)
        .map(|i| SoccerEnv::new(cfg.clone(), derive_seed(11, i)).expect("env"))
        .collect();
    for (w, e) in first.worlds.iter().zip(&local) {
        let o: Vec<f32> = e.observe()[0].obs.iter().flatten().copied().collect();
        assert_eq!(bits(&w.obs), bits(&o));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut decisions = 0;
    let last = loop {
        let ids: Vec<[u32; 5]> = (0..2)
            .map(|_| std::array::from_fn(|_| rng.random_range(0..20)))
            .collect();
        let worlds = ids
            .iter()
            .map(|a| pb::TeamActions {
                discrete: a.to_vec(),
                ..Default::default()
            })
            .collect();
        let r = c
            .step(pb::StepRequest {
                match_id: m.match_id.clone(),
                token: m.home_token.clone(),
                worlds,
                ..Default::default()
            })
            .await
            .expect("step")
            .into_inner();
        decisions += 1;
        for (i, env) in local.iter_mut().enumerate() {
            let cmds =
                SoccerEnv::commands(&TeamAction::Discrete(ids[i].to_vec()), &TeamAction::stop())
                    .expect("valid");
            let s = env.step(&cmds).expect("step");
            let w = &r.worlds[i];
            let o: Vec<f32> = s.teams[0].obs.iter().flatten().copied().collect();
            assert_eq!(bits(&w.obs), bits(&o), "decision {decisions} world {i}");
            assert_eq!(bits(&w.state), bits(&s.teams[0].state));
            assert_eq!(w.total_reward.to_bits(), s.teams[0].rewards.total.to_bits());
            assert_eq!((w.terminated, w.truncated), (s.terminated, s.truncated));
        }
        if r.worlds.iter().any(|w| w.game_over) {
            break r.worlds;
        }
    };
    // two halves of 100 frames at frame skip 2; a goal cuts its decision short
    assert!((90..=100).contains(&decisions), "{decisions} decisions");
    // a world whose game is over ignores its orders and stays over until Reset
    let over: Vec<(usize, u32)> = last
        .iter()
        .enumerate()
        .filter(|(_, w)| w.game_over)
        .map(|(i, w)| (i, w.frame))
        .collect();
    assert!(!over.is_empty());
    let after = c
        .step(pb::StepRequest {
            match_id: m.match_id.clone(),
            token: m.home_token.clone(),
            worlds: discrete(2, [0; 5]),
            ..Default::default()
        })
        .await
        .expect("a step after the game")
        .into_inner();
    for (i, frame) in over {
        assert!(after.worlds[i].game_over);
        assert_eq!(after.worlds[i].frame, frame, "world {i} did not move");
        assert_eq!(after.worlds[i].total_reward, 0.0);
    }
    server.stop().await;
}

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
    let m = home.create_match(req).await.expect("create").into_inner();
    reset_all(&mut home, &m.match_id, &m.home_token).await;
    // both send: one decision, both get it
    let (mid, ht, at) = (
        m.match_id.clone(),
        m.home_token.clone(),
        m.away_token.clone(),
    );
    let h = tokio::spawn({
        let mut c = home.clone();
        let (mid, t) = (mid.clone(), ht.clone());
        async move {
            c.step(pb::StepRequest {
                match_id: mid,
                token: t,
                worlds: discrete(1, [0; 5]),
                ..Default::default()
            })
            .await
        }
    });
    tokio::time::sleep(Duration::from_millis(50)).await;
    let a = away
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: at.clone(),
            worlds: discrete(1, [0; 5]),
            ..Default::default()
        })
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
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: ht.clone(),
            worlds: discrete(1, [0; 5]),
            ..Default::default()
        })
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
async fn snapshot_and_restore_over_the_wire_continue_bit_identically() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let m = c
        .create_match(create(7, 2, pb::Driver::Client, pb::Driver::Scripted))
        .await
        .expect("create")
        .into_inner();
    let (mid, t) = (m.match_id.clone(), m.home_token.clone());
    reset_all(&mut c, &mid, &t).await;
    let step = |ids: [u32; 5]| pb::StepRequest {
        match_id: mid.clone(),
        token: t.clone(),
        worlds: discrete(2, ids),
        ..Default::default()
    };
    for k in 0..10 {
        c.step(step([k % 20, 1, 2, 3, 4])).await.expect("step");
    }
    let snap = c
        .snapshot(pb::SnapshotRequest {
            match_id: mid.clone(),
            token: t.clone(),
        })
        .await
        .expect("snapshot")
        .into_inner()
        .data;
    let mut first = Vec::new();
    for k in 0..10 {
        first.push(
            c.step(step([0, k % 20, 17, 3, 16]))
                .await
                .expect("step")
                .into_inner(),
        );
    }
    c.restore(pb::RestoreRequest {
        match_id: mid.clone(),
        token: t.clone(),
        data: snap,
    })
    .await
    .expect("restore");
    for k in 0..10 {
        let again = c
            .step(step([0, k % 20, 17, 3, 16]))
            .await
            .expect("step")
            .into_inner();
        assert_eq!(again, first[k as usize], "decision {k} after restore");
    }
    let err = c
        .restore(pb::RestoreRequest {
            match_id: mid.clone(),
            token: t.clone(),
            data: b"junk".to_vec(),
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_bad_request_gets_its_status() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let m = c
        .create_match(create(1, 1, pb::Driver::Client, pb::Driver::Client))
        .await
        .expect("create")
        .into_inner();
    let (mid, t) = (m.match_id.clone(), m.home_token.clone());
    // step before reset
    let err = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: t.clone(),
            worlds: discrete(1, [0; 5]),
            ..Default::default()
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::FailedPrecondition, "{err}");
    reset_all(&mut c, &mid, &t).await;
    // bad action id: INVALID_ARGUMENT naming the robot and value
    let err = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: t.clone(),
            worlds: discrete(1, [0, 0, 0, 0, 99]),
            ..Default::default()
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(
        err.message().contains("home.F2") && err.message().contains("99"),
        "{}",
        err.message()
    );
    // NaN raw command
    let raw = vec![
        pb::RawCommand {
            left: f32::NAN,
            ..Default::default()
        };
        5
    ];
    let err = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: t.clone(),
            worlds: vec![pb::TeamActions {
                raw,
                ..Default::default()
            }],
            ..Default::default()
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(err.message().contains("left"), "{}", err.message());
    // wrong world count, wrong robot count
    let err = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: t.clone(),
            worlds: discrete(3, [0; 5]),
            ..Default::default()
        })
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    let err = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: t.clone(),
            worlds: vec![pb::TeamActions {
                discrete: vec![1, 2],
                ..Default::default()
            }],
            ..Default::default()
        })
        .await
        .expect_err("refused");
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
    let err = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: m.away_token.clone(),
            other_token: m.away_token.clone(),
            worlds: discrete(1, [0; 5]),
            other_worlds: discrete(1, [0; 5]),
        })
        .await
        .expect_err("refused");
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
    // after all that, the match still plays: one client drives both teams
    let r = c
        .step(pb::StepRequest {
            match_id: mid.clone(),
            token: t.clone(),
            worlds: discrete(1, [0; 5]),
            other_token: m.away_token.clone(),
            other_worlds: discrete(1, [1; 5]),
        })
        .await
        .expect("both teams")
        .into_inner();
    assert_eq!(r.worlds[0].frame, 2);
    assert_eq!(r.other_worlds.len(), 1);
    c.close_match(pb::CloseMatchRequest {
        match_id: mid.clone(),
        token: t.clone(),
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
    let a = c
        .create_match(create(1, 4, pb::Driver::Client, pb::Driver::Idle))
        .await
        .expect("create")
        .into_inner();
    c.create_match(create(2, 1, pb::Driver::Client, pb::Driver::Idle))
        .await
        .expect("create");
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_disconnects_mid_match_leaves_other_matches_alone() {
    let server = TestServer::default().await;
    let mut steady = server.client().await;
    let m2 = steady
        .create_match(create(9, 1, pb::Driver::Client, pb::Driver::Random))
        .await
        .expect("create")
        .into_inner();
    reset_all(&mut steady, &m2.match_id, &m2.home_token).await;
    {
        // a client creates a lockstep match, steps once (it waits on the other team) and vanishes
        let mut gone = server.client().await;
        let mut req = create(8, 1, pb::Driver::Client, pb::Driver::Client);
        req.deadline_ms = 5000;
        let m1 = gone.create_match(req).await.expect("create").into_inner();
        reset_all(&mut gone, &m1.match_id, &m1.home_token).await;
        let pending = tokio::spawn(async move {
            gone.step(pb::StepRequest {
                match_id: m1.match_id,
                token: m1.home_token,
                worlds: discrete(1, [0; 5]),
                ..Default::default()
            })
            .await
        });
        tokio::time::sleep(Duration::from_millis(50)).await;
        pending.abort();
    }
    for k in 0..20 {
        let r = steady
            .step(pb::StepRequest {
                match_id: m2.match_id.clone(),
                token: m2.home_token.clone(),
                worlds: discrete(1, [k % 20, 0, 0, 0, 0]),
                ..Default::default()
            })
            .await
            .expect("steady step")
            .into_inner();
        assert_eq!(r.worlds[0].frame, 2 * (k + 1));
    }
    server.stop().await;
}

#[test]
fn scripted_team_beats_random_over_seeded_games() {
    use soccer_world::scripted::builtin_commands;
    use soccer_world::{world_commands, BuiltIn, TeamId, World};
    let mut cfg = WorldConfig::default();
    cfg.timing.half_frames = 2400; // two 2-minute halves
    let (mut scripted, mut random) = (0, 0);
    for g in 0..4 {
        let mut w = World::new(cfg.clone(), 100 + g).expect("world");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(g);
        let mut cmds = [Command::STOP; N_ROBOTS];
        let mut frame = 0u64;
        while !w.referee().ended() {
            if frame.is_multiple_of(2) {
                let h = builtin_commands(BuiltIn::Scripted, &w, TeamId::Home, &mut rng);
                let a = builtin_commands(BuiltIn::Random, &w, TeamId::Away, &mut rng);
                cmds = world_commands(&h, &a);
            }
            w.step_frame(&cmds).expect("running");
            frame += 1;
        }
        scripted += w.referee().score[0];
        random += w.referee().score[1];
    }
    assert!(
        scripted >= random + 3,
        "scripted {scripted} vs random {random}"
    );
}

/// Health checking answers SERVING for soccer.v1.Soccer.
async fn assert_serving(
    health: &mut tonic_health::pb::health_client::HealthClient<tonic::transport::Channel>,
) {
    let status = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "soccer.v1.Soccer".into(),
        })
        .await
        .expect("health answers")
        .into_inner();
    assert_eq!(
        status.status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_checking_and_reflection_answer() {
    use tonic_health::pb::health_client::HealthClient;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    let server = TestServer::default().await;
    let channel = tonic::transport::Channel::from_shared(format!("http://{}", server.addr))
        .expect("uri")
        .connect()
        .await
        .expect("connect");
    assert_serving(&mut HealthClient::new(channel.clone())).await;
    let mut refl = ServerReflectionClient::new(channel);
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut stream = refl
        .server_reflection_info(tokio_stream::iter(vec![req]))
        .await
        .expect("reflection")
        .into_inner();
    let resp = stream
        .message()
        .await
        .expect("answer")
        .expect("one message");
    match resp.message_response {
        Some(MessageResponse::ListServicesResponse(l)) => {
            assert!(
                l.service.iter().any(|s| s.name == "soccer.v1.Soccer"),
                "{:?}",
                l.service
            );
        }
        other => panic!("unexpected reflection answer {other:?}"),
    }
    // the older v1alpha service too (grpcurl, Python's grpcio-reflection speak it)
    {
        use tonic_reflection::pb::v1alpha::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::v1alpha::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1alpha::server_reflection_response::MessageResponse;
        use tonic_reflection::pb::v1alpha::ServerReflectionRequest;
        let channel = tonic::transport::Channel::from_shared(format!("http://{}", server.addr))
            .expect("uri")
            .connect()
            .await
            .expect("connect");
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        };
        let resp = ServerReflectionClient::new(channel)
            .server_reflection_info(tokio_stream::iter(vec![req]))
            .await
            .expect("v1alpha reflection")
            .into_inner()
            .message()
            .await
            .expect("answer")
            .expect("one message");
        match resp.message_response {
            Some(MessageResponse::ListServicesResponse(l)) => {
                assert!(l.service.iter().any(|s| s.name == "soccer.v1.Soccer"));
            }
            other => panic!("unexpected v1alpha answer {other:?}"),
        }
    }
    server.stop().await;
}

/// A match of `seed` with one client team against the scripted team, reset; its id and token.
async fn client_vs_scripted(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    seed: u64,
) -> (String, String) {
    let m = c
        .create_match(create(seed, 1, pb::Driver::Client, pb::Driver::Scripted))
        .await
        .expect("create")
        .into_inner();
    reset_all(c, &m.match_id, &m.home_token).await;
    (m.match_id, m.home_token)
}

fn step_req(mid: &str, t: &str, ids: [u32; 5]) -> pb::StepRequest {
    pb::StepRequest {
        match_id: mid.into(),
        token: t.into(),
        worlds: discrete(1, ids),
        ..Default::default()
    }
}

async fn snapshot_of(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    mid: &str,
    t: &str,
) -> Vec<u8> {
    c.snapshot(pb::SnapshotRequest {
        match_id: mid.into(),
        token: t.into(),
    })
    .await
    .expect("snapshot")
    .into_inner()
    .data
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn altered_or_foreign_snapshots_are_refused_before_decoding() {
    use tonic_health::pb::health_client::HealthClient;
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let mut health = HealthClient::new(
        tonic::transport::Channel::from_shared(format!("http://{}", server.addr))
            .expect("uri")
            .connect()
            .await
            .expect("connect"),
    );
    let (mid, t) = client_vs_scripted(&mut c, 7).await;
    for k in 0..30 {
        c.step(step_req(&mid, &t, [k % 20, 1, 2, 17, 4]))
            .await
            .expect("step");
    }
    let snap = snapshot_of(&mut c, &mid, &t).await;
    // the same match's own snapshot restores
    c.restore(pb::RestoreRequest {
        match_id: mid.clone(),
        token: t.clone(),
        data: snap.clone(),
    })
    .await
    .expect("its own snapshot");
    // a snapshot of another match of another seed, made by this server
    let (mid2, t2) = client_vs_scripted(&mut c, 8).await;
    let other = snapshot_of(&mut c, &mid2, &t2).await;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for i in 0..1000 {
        let mut b = snap.clone();
        match i % 4 {
            0 => {
                for _ in 0..rng.random_range(1..=4) {
                    let k = rng.random_range(12..b.len());
                    b[k] ^= rng.random_range(1..=255u8);
                }
            }
            1 => b.truncate(rng.random_range(12..b.len())),
            2 => b.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
            _ => b = other.clone(),
        }
        let err = c
            .restore(pb::RestoreRequest {
                match_id: mid.clone(),
                token: t.clone(),
                data: b,
            })
            .await
            .expect_err("refused");
        assert_eq!(err.code(), Code::InvalidArgument, "mutation {i}: {err:?}");
        assert!(
            err.message().contains("MAC") || err.message().contains("not a soccer.v1"),
            "{}",
            err.message()
        );
        // the match plays on from where it was
        c.step(step_req(&mid, &t, [0, 1, 2, 3, 4]))
            .await
            .expect("the match still steps");
        if i % 100 == 0 {
            assert_serving(&mut health).await;
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn servers_given_one_snapshot_key_accept_each_others_snapshots() {
    let key = env_server::server::SnapshotKey::random();
    let keyed = || ServerConfig {
        snapshot_key: Some(key.clone()),
        ..ServerConfig::default()
    };
    let (a, b, other) = (
        TestServer::start(keyed()).await,
        TestServer::start(keyed()).await,
        TestServer::default().await,
    );
    let (mut ca, mut cb, mut co) = (a.client().await, b.client().await, other.client().await);
    let (mid, t) = client_vs_scripted(&mut ca, 3).await;
    for k in 0..10 {
        ca.step(step_req(&mid, &t, [k, 1, 2, 3, 4]))
            .await
            .expect("step");
    }
    let snap = snapshot_of(&mut ca, &mid, &t).await;
    let want = ca
        .step(step_req(&mid, &t, [0, 0, 0, 0, 0]))
        .await
        .expect("step")
        .into_inner();
    // the same match (seed, worlds, config) on a server of the same key continues it
    let (mid_b, t_b) = client_vs_scripted(&mut cb, 3).await;
    cb.restore(pb::RestoreRequest {
        match_id: mid_b.clone(),
        token: t_b.clone(),
        data: snap.clone(),
    })
    .await
    .expect("same key: accepted");
    let got = cb
        .step(step_req(&mid_b, &t_b, [0, 0, 0, 0, 0]))
        .await
        .expect("step")
        .into_inner();
    assert_eq!(got, want, "the restored match continues bit for bit");
    // a server with a key of its own refuses it
    let (mid_o, t_o) = client_vs_scripted(&mut co, 3).await;
    let err = co
        .restore(pb::RestoreRequest {
            match_id: mid_o,
            token: t_o,
            data: snap,
        })
        .await
        .expect_err("another key: refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    a.stop().await;
    b.stop().await;
    other.stop().await;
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
    let (ok_id, ok_t) = client_vs_scripted(&mut c, 1).await;
    let (bad_id, bad_t) = client_vs_scripted(&mut c, DOOMED).await;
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
        token: bad_t,
    })
    .await
    .expect("close");
    server.stop().await;
}

/// A Play stream is Step without a call per decision: the same answers, in order, for the same
/// requests on a match of the same seed; a refused request ends the stream with Step's status.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_play_stream_answers_as_step_calls_do() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let (unary_id, unary_token) = client_vs_scripted(&mut c, 17).await;
    let (play_id, play_token) = client_vs_scripted(&mut c, 17).await;
    let plan: Vec<[u32; 5]> = (0..30u32)
        .map(|k| [k % 20, (k * 7) % 20, 3, 11, 19])
        .collect();
    let mut unary = Vec::new();
    for ids in &plan {
        let r = c
            .step(step_req(&unary_id, &unary_token, *ids))
            .await
            .expect("step")
            .into_inner();
        unary.push(r);
    }
    let reqs: Vec<pb::StepRequest> = plan
        .iter()
        .map(|ids| step_req(&play_id, &play_token, *ids))
        .collect();
    let mut answers = c
        .play(tokio_stream::iter(reqs))
        .await
        .expect("play")
        .into_inner();
    let mut streamed = Vec::new();
    while let Some(r) = answers.message().await.expect("streamed step") {
        streamed.push(r);
    }
    assert_eq!(streamed.len(), plan.len(), "one answer a request");
    assert_eq!(streamed, unary, "the stream answers as Step calls do");
    // a bad action id ends the stream with INVALID_ARGUMENT, after the good request's answer
    let bad = vec![
        step_req(&play_id, &play_token, [0; 5]),
        step_req(&play_id, &play_token, [25, 0, 0, 0, 0]),
        step_req(&play_id, &play_token, [0; 5]),
    ];
    let mut answers = c
        .play(tokio_stream::iter(bad))
        .await
        .expect("play")
        .into_inner();
    assert!(answers.message().await.expect("first").is_some());
    let status = answers.message().await.expect_err("refused");
    assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status:?}");
    server.stop().await;
}

/// A client team's world orders with `TeamActions.driver` set to a built-in team: the server
/// plays that team's commands there, as a match created with that driver for the team does
/// (the random team from the same generator); a driver no team has, or a built-in driver with
/// ids as well, is refused with INVALID_ARGUMENT naming it, and the match goes on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_team_may_have_the_server_play_a_built_in_team() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let with = |home: pb::Driver, away: pb::Driver| {
        let mut req = create(23, 2, home, away);
        // no kickoff: every robot moves from the first decision
        req.rules = Some(pb::Rules::default());
        req
    };
    let plan: Vec<[u32; 5]> = (0..40u32)
        .map(|k| [k % 20, (k * 7) % 20, (k * 3) % 20, 11, (k * 13) % 20])
        .collect();
    let mut games = Vec::new();
    for kind in [pb::Driver::Idle, pb::Driver::Random, pb::Driver::Scripted] {
        let built_in = c
            .create_match(with(pb::Driver::Client, kind))
            .await
            .expect("create")
            .into_inner();
        let asked = c
            .create_match(with(pb::Driver::Client, pb::Driver::Client))
            .await
            .expect("create")
            .into_inner();
        reset_all(&mut c, &built_in.match_id, &built_in.home_token).await;
        reset_all(&mut c, &asked.match_id, &asked.home_token).await;
        let mut game = Vec::new();
        for ids in &plan {
            let want = c
                .step(pb::StepRequest {
                    match_id: built_in.match_id.clone(),
                    token: built_in.home_token.clone(),
                    worlds: discrete(2, *ids),
                    ..Default::default()
                })
                .await
                .expect("step")
                .into_inner();
            let got = c
                .step(pb::StepRequest {
                    match_id: asked.match_id.clone(),
                    token: asked.home_token.clone(),
                    worlds: discrete(2, *ids),
                    other_token: asked.away_token.clone(),
                    other_worlds: vec![
                        pb::TeamActions {
                            driver: kind as i32,
                            ..Default::default()
                        };
                        2
                    ],
                })
                .await
                .expect("step with a built-in away team")
                .into_inner();
            assert_eq!(
                got.worlds, want.worlds,
                "{kind:?}: the built-in team's game"
            );
            assert_eq!(got.other_worlds.len(), 2, "the away team's view comes back");
            game.push(got.worlds);
        }
        games.push(game);
    }
    // the random and scripted teams moved: not the idle team's game
    assert_ne!(games[1], games[0], "random is not idle");
    assert_ne!(games[2], games[0], "scripted is not idle");

    let m = c
        .create_match(create(1, 2, pb::Driver::Client, pb::Driver::Client))
        .await
        .expect("create")
        .into_inner();
    reset_all(&mut c, &m.match_id, &m.home_token).await;
    let step = |worlds: Vec<pb::TeamActions>| pb::StepRequest {
        match_id: m.match_id.clone(),
        token: m.home_token.clone(),
        worlds: discrete(2, [0; 5]),
        other_token: m.away_token.clone(),
        other_worlds: worlds,
    };
    let scripted = pb::TeamActions {
        driver: pb::Driver::Scripted as i32,
        ..Default::default()
    };
    let no_such = pb::TeamActions {
        driver: 9,
        ..Default::default()
    };
    let err = c
        .step(step(vec![scripted.clone(), no_such]))
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument, "{err}");
    assert_eq!(
        err.message(),
        "world 1: TeamActions.driver = 9: no such driver"
    );
    let both = pb::TeamActions {
        discrete: vec![0; 5],
        ..scripted.clone()
    };
    let err = c
        .step(step(vec![both, scripted.clone()]))
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument, "{err}");
    assert!(
        err.message().starts_with("world 0: ") && err.message().contains("built-in driver"),
        "{}",
        err.message()
    );
    // nothing was stored: the next decision is played with both teams' orders
    let r = c
        .step(step(vec![scripted.clone(), scripted]))
        .await
        .expect("a good step after the refusals")
        .into_inner();
    assert_eq!((r.worlds.len(), r.other_worlds.len()), (2, 2));
    server.stop().await;
}
