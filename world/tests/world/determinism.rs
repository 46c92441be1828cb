//! Determinism and snapshots (compared with `to_bits`), batches, rewards at the env level, and
//! bad input that must change nothing.

use rand::{Rng, SeedableRng};
use soccer_world::*;

fn state_bits(w: &World) -> Vec<u32> {
    let s = w.field_state();
    let mut out = Vec::new();
    for b in s.robots.iter().chain(std::iter::once(&s.ball)) {
        for v in [b.pos, b.linvel, b.angvel] {
            out.extend([v.x, v.y, v.z].map(f32::to_bits));
        }
        out.extend([b.rot.x, b.rot.y, b.rot.z, b.rot.w].map(f32::to_bits));
    }
    out
}

fn random_cmds(rng: &mut rand_chacha::ChaCha8Rng) -> [Command; N_ROBOTS] {
    std::array::from_fn(|_| {
        let mut c = Command::from_action(rng.random_range(0..20)).expect("id < 20");
        if rng.random_bool(0.05) {
            c.jump = 10.0;
        }
        c
    })
}

fn play(w: &mut World, seed: u64, frames: u32) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..frames {
        w.step_frame(&random_cmds(&mut rng)).expect("running");
    }
}

fn config_of(model: RobotModel) -> WorldConfig {
    let mut cfg = WorldConfig::default();
    cfg.robot_model = model;
    cfg
}

/// Both models, and the jointed one in both builds.
fn every_build() -> Vec<(String, WorldConfig)> {
    let mut all: Vec<_> = RobotModel::ALL
        .into_iter()
        .map(|m| (format!("{m:?}"), config_of(m)))
        .collect();
    let mut v1 = config_of(RobotModel::Jointed);
    v1.robot_version = RobotVersion::V1;
    all.push(("Jointed v1".into(), v1));
    all
}

#[test]
fn same_seed_and_actions_give_bit_identical_states() {
    for (model, cfg) in every_build() {
        let mut a = World::new(cfg.clone(), 9).expect("valid");
        let mut b = World::new(cfg.clone(), 9).expect("valid");
        play(&mut a, 1, 400);
        play(&mut b, 1, 400);
        assert_eq!(state_bits(&a), state_bits(&b), "{model}");
        assert_eq!(a.referee(), b.referee());
        // another seed places robots differently
        let c = World::new(cfg.clone(), 10).expect("valid");
        let d = World::new(cfg, 9).expect("valid");
        assert_ne!(state_bits(&c), state_bits(&d));
    }
}

#[test]
fn snapshot_restore_continues_bit_identically() {
    // the jointed model's wheels, plates and joints (motor targets, warm-start impulses) are in
    // the snapshot too
    for (model, cfg) in every_build() {
        let mut a = World::new(cfg, 3).expect("valid");
        play(&mut a, 2, 150);
        let bytes = a.snapshot();
        let mut b = World::restore(&bytes).expect("restores");
        assert_eq!(state_bits(&a), state_bits(&b), "{model}");
        play(&mut a, 4, 300);
        play(&mut b, 4, 300);
        assert_eq!(state_bits(&a), state_bits(&b), "{model}");
        assert_eq!(a.referee(), b.referee());
    }
}

#[test]
fn corrupt_snapshots_are_refused() {
    let w = World::new(WorldConfig::default(), 3).expect("valid");
    let bytes = w.snapshot();
    assert!(matches!(
        World::restore(b"not a snapshot"),
        Err(WorldError::Snapshot(_))
    ));
    assert!(matches!(
        World::restore(&bytes[..bytes.len() / 2]),
        Err(WorldError::Snapshot(_))
    ));
    let mut wrong_version = bytes.clone();
    wrong_version[8] = 99;
    let err = World::restore(&wrong_version).expect_err("refused");
    assert!(err.to_string().contains("version 99"), "{err}");
}

#[test]
fn env_snapshot_restore_continues_bit_identically() {
    let mut a = SoccerEnv::new(WorldConfig::default(), 5).expect("valid");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    for _ in 0..30 {
        a.step(&random_cmds(&mut rng)).expect("running");
    }
    let mut b = SoccerEnv::restore(&a.snapshot()).expect("restores");
    for _ in 0..60 {
        let c = random_cmds(&mut rng);
        let sa = a.step(&c).expect("running");
        let sb = b.step(&c).expect("running");
        assert_eq!(sa, sb);
    }
}

#[test]
fn batch_matches_single_envs() {
    let cfg = WorldConfig::default();
    let mut batch = EnvBatch::new(&cfg, 3, 77).expect("valid");
    let mut singles: Vec<_> = (0..3)
        .map(|i| SoccerEnv::new(cfg.clone(), derive_seed(77, i)).expect("valid"))
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..40 {
        let cmds: Vec<_> = (0..3).map(|_| random_cmds(&mut rng)).collect();
        let out = batch.step(&cmds).expect("running");
        for (i, env) in singles.iter_mut().enumerate() {
            assert_eq!(out[i], env.step(&cmds[i]).expect("running"));
        }
    }
}

#[test]
fn bad_orders_in_one_world_step_nothing() {
    let cfg = WorldConfig::default();
    let batch = EnvBatch::new(&cfg, 3, 1).expect("valid");
    let before: Vec<_> = batch.envs().iter().map(|e| e.snapshot()).collect();
    let good = TeamAction::Discrete(vec![0; 5]);
    let bad = TeamAction::Discrete(vec![0, 0, 25, 0, 0]);
    let orders = vec![
        (good.clone(), good.clone()),
        (good.clone(), bad),
        (good.clone(), good),
    ];
    let err = batch.commands(&orders).expect_err("refused");
    assert_eq!(
        err.to_string(),
        "world 1: robot away.D2: action id 25 is out of range (0..20)"
    );
    let after: Vec<_> = batch.envs().iter().map(|e| e.snapshot()).collect();
    assert_eq!(before, after);
}

#[test]
fn windows_end_after_forty_decisions_as_truncations() {
    let mut cfg = WorldConfig::default();
    cfg.rules.deadlock = false;
    let mut env = SoccerEnv::new(cfg, 2).expect("valid");
    let cmds = [Command::STOP; N_ROBOTS];
    for d in 1..=40 {
        let s = env.step(&cmds).expect("running");
        assert_eq!(s.truncated, d == 40, "decision {d}");
        assert!(!s.terminated);
        if d == 40 {
            assert_eq!(s.teams[0].reason, ResetReason::EpisodeEnd);
        }
    }
    // the next decision starts a new window of the same game
    env.step(&cmds).expect("running");
    assert_eq!(env.decision_in_window(), 1);
}

#[test]
fn scoring_pays_the_team_reward_and_truncates_the_window() {
    let mut cfg = WorldConfig::default();
    cfg.rules.kickoff = false;
    let mut env = SoccerEnv::new(cfg, 2).expect("valid");
    let mut s = env.world().field_state();
    s.ball.pos = rapier3d::prelude::Vector::new(3.85, 0.0, 0.05);
    s.ball.linvel = rapier3d::prelude::Vector::new(2.0, 0.0, 0.0);
    env.world_mut().set_field_state(&s);
    let out = env.step(&[Command::STOP; N_ROBOTS]).expect("running");
    // a goal restarts play: the window ends as a truncation, the learner bootstraps past it
    assert!(out.truncated && !out.terminated);
    let home = &out.teams[0];
    let away = &out.teams[1];
    assert_eq!(home.reason, ResetReason::ScoreMyTeam);
    assert_eq!(away.reason, ResetReason::ScoreOpponent);
    assert_eq!(home.score, [1, 0]);
    assert_eq!(away.score, [0, 1]);
    assert!(
        home.rewards.team > 100.0 && away.rewards.team < 10.0,
        "{:?} {:?}",
        home.rewards,
        away.rewards
    );
    let sum: f32 = home.rewards.role.iter().sum::<f32>() + home.rewards.team;
    assert!((home.rewards.total - sum).abs() < 1e-4);
    assert!((home.rewards.role[1] - (home.rewards.robot[1] + home.rewards.robot[2])).abs() < 1e-5);
}

/// Past the MAC (the server refuses all of these before decoding, tests/e2e/server.rs): the
/// world's digest refuses damaged bytes, another game's snapshot plays on, and a state that
/// decodes but is wrong (numbers not finite, bodies far off the field) is refused by the
/// checks of `World::restore`. Should a game still break while stepping, the world contains
/// the panic and says so.
#[test]
fn mutated_snapshots_are_refused_or_play_on_without_a_panic() {
    let mut a = World::new(WorldConfig::default(), 3).expect("valid");
    play(&mut a, 2, 150);
    let mut c = World::new(WorldConfig::default(), 8).expect("valid");
    play(&mut c, 5, 90);
    let (bytes, other) = (a.snapshot(), c.snapshot());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut refused, mut played, mut broke) = (0, 0, 0);
    for _ in 0..1000 {
        let b = testing::damaged_snapshot(&bytes, &other, &mut rng);
        match World::restore(&b) {
            Err(WorldError::Snapshot(_) | WorldError::Config(_)) => refused += 1,
            Err(e) => panic!("refused as {e:?}"),
            Ok(mut w) => {
                played += 1;
                for _ in 0..40 {
                    match w.step_frame(&random_cmds(&mut rng)) {
                        Ok(_) => {}
                        Err(WorldError::GameOver { .. }) => break,
                        Err(WorldError::Broken(_)) => {
                            // contained: the game refuses to go on, and says so again
                            assert!(matches!(
                                w.step_frame(&random_cmds(&mut rng)),
                                Err(WorldError::Broken(_))
                            ));
                            broke += 1;
                            break;
                        }
                        Err(e) => panic!("stepping: {e:?}"),
                    }
                }
            }
        }
    }
    eprintln!("{refused} refused, {played} played on, {broke} of them broke and said so");
    assert!(refused > 0 && played > 0);
}

#[test]
fn a_restored_state_that_is_not_finite_or_off_the_field_is_refused() {
    let w = World::new(WorldConfig::default(), 3).expect("valid");
    type Change = fn(&mut FieldState);
    let cases: [(&str, Change); 4] = [
        ("NaN position", |s| s.robots[2].pos.x = f32::NAN),
        ("ball 100 m away", |s| s.ball.pos.y = 100.0),
        ("infinite speed", |s| s.robots[7].linvel.z = f32::INFINITY),
        ("zero rotation", |s| {
            s.robots[0].rot = rapier3d::prelude::Rotation::from_xyzw(0.0, 0.0, 0.0, 0.0)
        }),
    ];
    for (what, change) in cases {
        let mut bad = World::restore(&w.snapshot()).expect("restores");
        let mut s = bad.field_state();
        change(&mut s);
        bad.set_field_state(&s);
        let e = World::restore(&bad.snapshot()).expect_err(what);
        assert!(matches!(e, WorldError::Snapshot(_)), "{what}: {e:?}");
    }
}
