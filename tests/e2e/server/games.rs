//! Games over soccer.v1: a full game equal to the in-process world bit for bit, the scripted
//! team against the random one, a Play stream answering as Step calls do, and a client team
//! that has the server play a built-in team.

use rand::{Rng, SeedableRng};
use soccer_proto::v1 as pb;
use soccer_world::{derive_seed, Command, SoccerEnv, TeamAction, WorldConfig, N_ROBOTS};
use tonic::Code;

use crate::support::*;

use super::*;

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
    let m = new_match(&mut c, req).await;
    let first = reset_all(&mut c, &m.match_id, &m.owner_token).await;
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
            .step(step_worlds(&m.match_id, &m.home_token, worlds))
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
        .step(step_worlds(&m.match_id, &m.home_token, discrete(2, [0; 5])))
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

/// A Play stream is Step without a call per decision: the same answers, in order, for the same
/// requests on a match of the same seed; a refused request ends the stream with Step's status.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_play_stream_answers_as_step_calls_do() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let (unary_id, unary_token, _) = client_vs_scripted(&mut c, 17).await;
    let (play_id, play_token, _) = client_vs_scripted(&mut c, 17).await;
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
        let built_in = new_match(&mut c, with(pb::Driver::Client, kind)).await;
        let asked = new_match(&mut c, with(pb::Driver::Client, pb::Driver::Client)).await;
        reset_all(&mut c, &built_in.match_id, &built_in.owner_token).await;
        reset_all(&mut c, &asked.match_id, &asked.owner_token).await;
        let mut game = Vec::new();
        for ids in &plan {
            let want = c
                .step(step_worlds(
                    &built_in.match_id,
                    &built_in.home_token,
                    discrete(2, *ids),
                ))
                .await
                .expect("step")
                .into_inner();
            let got = c
                .step(step_both(
                    &asked.match_id,
                    &asked.home_token,
                    discrete(2, *ids),
                    &asked.away_token,
                    vec![
                        pb::TeamActions {
                            driver: kind as i32,
                            ..Default::default()
                        };
                        2
                    ],
                ))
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

    let m = started_match(&mut c, create(1, 2, pb::Driver::Client, pb::Driver::Client)).await;
    let step = |worlds: Vec<pb::TeamActions>| {
        step_both(
            &m.match_id,
            &m.home_token,
            discrete(2, [0; 5]),
            &m.away_token,
            worlds,
        )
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
