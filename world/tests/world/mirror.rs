//! Mirroring: mirror twice is the identity; the away team's view of a world is the home team's
//! view of the mirrored world.

use proptest::prelude::*;
use rapier3d::prelude::{Rotation, Vector};
use soccer_world::observation::{global_state, observe};
use soccer_world::referee::Phase;
use soccer_world::*;

use crate::support::*;

fn arb_body() -> impl Strategy<Value = BodyState> {
    (
        -3.8f32..3.8,
        -2.2f32..2.2,
        -std::f32::consts::PI..std::f32::consts::PI,
        -2.0f32..2.0,
        -2.0f32..2.0,
        -5.0f32..5.0,
    )
        .prop_map(|(x, y, h, vx, vy, w)| {
            let q = Rotation::from_rotation_z(h);
            BodyState {
                pos: Vector::new(x, y, 0.045),
                rot: if q.w < 0.0 { -q } else { q },
                linvel: Vector::new(vx, vy, 0.0),
                angvel: Vector::new(0.0, 0.0, w),
            }
        })
}

fn arb_field() -> impl Strategy<Value = FieldState> {
    (prop::array::uniform10(arb_body()), arb_body()).prop_map(|(robots, mut ball)| {
        ball.pos.z = 0.05;
        FieldState { robots, ball }
    })
}

fn bits(s: &FieldState) -> Vec<u32> {
    let mut out = Vec::new();
    for b in s.robots.iter().chain(std::iter::once(&s.ball)) {
        for v in [b.pos, b.linvel, b.angvel] {
            out.extend([v.x, v.y, v.z].map(f32::to_bits));
        }
        out.extend([b.rot.x, b.rot.y, b.rot.z, b.rot.w].map(f32::to_bits));
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn mirror_twice_is_identity(s in arb_field()) {
        prop_assert_eq!(bits(&s.mirrored().mirrored()), bits(&s));
    }

    #[test]
    fn away_view_equals_home_view_of_mirrored_world(s in arb_field()) {
        let mut w1 = world_with(no_rules());
        let mut w2 = world_with(no_rules());
        w1.set_field_state(&s);
        w2.set_field_state(&s.mirrored());
        for slot in 0..ROBOTS_PER_TEAM {
            let mut a = [0.0; OBS_DIM];
            let mut b = [0.0; OBS_DIM];
            observe(&w1, RobotId { team: TeamId::Away, slot }, &mut a);
            observe(&w2, RobotId { team: TeamId::Home, slot }, &mut b);
            for k in 0..OBS_DIM {
                prop_assert!((a[k] - b[k]).abs() < 1e-4, "slot {} index {}: {} vs {}", slot, k, a[k], b[k]);
            }
        }
        let mut a = [0.0; STATE_DIM];
        let mut b = [0.0; STATE_DIM];
        global_state(&w1, TeamId::Away, &mut a);
        global_state(&w2, TeamId::Home, &mut b);
        for k in 0..STATE_DIM {
            prop_assert!((a[k] - b[k]).abs() < 1e-4, "state index {}: {} vs {}", k, a[k], b[k]);
        }
    }
}

#[test]
fn observation_sees_only_within_two_metres() {
    let mut w = world_with(no_rules());
    // home F1 at the centre, away D1 1.5 m ahead, away F2 3 m ahead
    scene(
        &mut w,
        &[(3, 0.0, 0.0, 0.0), (6, 1.5, 0.0, 0.0), (9, 3.0, 0.0, 0.0)],
        (0.5, 0.0),
    );
    let layout = observation::observation_layout();
    let idx = |name: &str| {
        layout
            .iter()
            .position(|f| f.name == name)
            .expect("field exists")
    };
    let mut o = [0.0; OBS_DIM];
    observe(
        &w,
        RobotId {
            team: TeamId::Home,
            slot: 3,
        },
        &mut o,
    );
    assert_eq!(o[idx("opp.D1.visible")], 1.0);
    assert!((o[idx("opp.D1.distance")] - 1.5 / field::DIAGONAL).abs() < 1e-3);
    assert!(o[idx("opp.D1.bearing")].abs() < 1e-3);
    assert_eq!(o[idx("opp.F2.visible")], 0.0);
    assert_eq!(o[idx("opp.F2.distance")], 0.0);
}

#[test]
fn layout_doc_is_current() {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/observation_layout.md"
    ))
    .expect("docs/observation_layout.md exists");
    assert_eq!(
        doc,
        observation::layout_markdown(),
        "regenerate: cargo run -p soccer-world --bin layout_doc"
    );
}

/// The call a frame made, as the other side sees it.
fn mirrored_call(c: Call) -> Call {
    match c {
        Call::Goal { scorer } => Call::Goal {
            scorer: scorer.other(),
        },
        Call::GoalKick { team } => Call::GoalKick { team: team.other() },
        Call::CornerKick { team } => Call::CornerKick { team: team.other() },
        Call::PenaltyKick { team } => Call::PenaltyKick { team: team.other() },
        c => c,
    }
}

/// Every value of `team`'s observations, global state and active flags in `w`.
fn team_view(w: &World, team: TeamId) -> Vec<f32> {
    let mut out = Vec::new();
    for slot in 0..ROBOTS_PER_TEAM {
        let mut o = [0.0; OBS_DIM];
        let id = RobotId { team, slot };
        observe(w, id, &mut o);
        out.extend(o);
        out.push(if w.referee().active(id) { 1.0 } else { 0.0 });
    }
    let mut s = [0.0; STATE_DIM];
    global_state(w, team, &mut s);
    out.extend(s);
    out
}

fn assert_close(a: &[f32], b: &[f32], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}: value {k}: {x} vs {y}");
    }
}

/// A phase as a label with the team it concerns named from the home side's seat.
fn phase_label(w: &World) -> String {
    format!("half {} {:?}", w.referee().half, w.referee().phase)
}

#[test]
fn the_away_view_is_the_home_view_of_the_mirrored_game_in_every_phase() {
    use rand::{Rng, SeedableRng};
    use std::collections::BTreeSet;
    for model in RobotModel::ALL {
        let mut cfg = WorldConfig::default();
        cfg.robot_model = model;
        cfg.timing.half_frames = 1200;
        let mut w = World::new(cfg, 7).expect("valid");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut seen = BTreeSet::new();
        for frame in 0..2400u32 {
            // provoke restarts: the ball into either goal, over either end line, into a penalty
            // area crowded by its defenders
            if frame % 100 == 50 && w.referee().phase == Phase::Playing {
                let mut s = w.field_state();
                let event = (frame / 100) % 6;
                let (x, y, vx) = match event {
                    0 => (field::HALF_LENGTH - 0.2, 0.3, 3.0),
                    1 => (-field::HALF_LENGTH + 0.2, 0.3, -3.0),
                    2 => (field::HALF_LENGTH - 0.2, 1.5, 3.0),
                    3 => (-field::HALF_LENGTH + 0.2, -1.5, -3.0),
                    // at rest in a corner: a deadlock there is a corner kick
                    4 => (field::HALF_LENGTH - 0.2, field::HALF_WIDTH - 0.2, 0.0),
                    _ => (-field::HALF_LENGTH + 0.5, 0.0, 0.0),
                };
                if event == 5 {
                    // four home robots in their own penalty area with the ball
                    for (k, slot) in [0usize, 1, 2, 3].iter().enumerate() {
                        let sign = w.referee().attack_sign(TeamId::Home);
                        s.robots[*slot] = body(
                            -sign * (field::HALF_LENGTH - 0.3),
                            -0.6 + 0.4 * k as f32,
                            0.045,
                            0.0,
                        );
                    }
                }
                s.ball = body(x, y, 0.05, 0.0);
                s.ball.linvel = Vector::new(vx, 0.0, 0.0);
                w.set_field_state(&s);
            }
            let m = w.mirrored().expect("a world mirrors");
            let label = phase_label(&w);
            assert_close(
                &team_view(&w, TeamId::Away),
                &team_view(&m, TeamId::Home),
                1e-4,
                &format!("{model:?} frame {frame}, {label}: away vs mirrored home"),
            );
            assert_close(
                &team_view(&w, TeamId::Home),
                &team_view(&m, TeamId::Away),
                1e-4,
                &format!("{model:?} frame {frame}, {label}: home vs mirrored away"),
            );
            seen.insert(label.clone());
            let cmds: [Command; N_ROBOTS] = std::array::from_fn(|_| {
                Command::from_action(rng.random_range(0..N_ACTIONS as u32)).expect("id < 20")
            });
            // the mirrored game plays the same commands with the teams swapped
            let swapped: [Command; N_ROBOTS] =
                std::array::from_fn(|i| cmds[(i + ROBOTS_PER_TEAM) % N_ROBOTS]);
            let mut m = m;
            let call = w.step_frame(&cmds).expect("running");
            let mcall = m.step_frame(&swapped).expect("running");
            if w.referee().ended() {
                break;
            }
            // (the mirrored copy's contact caches belong to the bodies before the swap, so a
            // frame later its values are only close: the play itself is compared from fresh
            // worlds in the next test)
            assert_eq!(
                mirrored_call(call),
                mcall,
                "{model:?} frame {frame}, {label}: the calls mirror"
            );
        }
        let kinds = [
            "half 1 Playing",
            "half 2 Playing",
            "Kickoff, team: Home",
            "Kickoff, team: Away",
            "GoalKick, team: Home",
            "GoalKick, team: Away",
            "CornerKick",
            "PenaltyKick",
            "Paused",
        ];
        for k in kinds {
            assert!(
                seen.iter().any(|s| s.contains(k)),
                "{model:?}: no frame in {k:?}; seen {seen:?}"
            );
        }
    }
}

#[test]
fn mirrored_games_play_alike() {
    use rand::{Rng, SeedableRng};
    // robots on a grid (apart), random headings and commands, the ball among them: a fresh
    // world and a fresh world of the mirrored state, played with the teams' commands swapped,
    // agree for a second (collisions later amplify rounding). The simple model only: the
    // jointed model's mirrored copies differ by 1e-2 rad/s in the first frame already; the
    // same game turned by π without swapping the labels differs from it alike, and swapping
    // them changes nothing (`the_solver_takes_no_side_first`): rounding in a turned frame,
    // not a side (docs/world.md, home and away).
    for model in [RobotModel::Simple] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for trial in 0..4 {
            let mut s = robots_on_grid(model, &mut rng, (1.2, 2.0), 0.2);
            s.ball = body(
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.5..0.5),
                0.05,
                0.0,
            );
            let mut a = model_world(model, no_rules());
            let mut b = model_world(model, no_rules());
            a.set_field_state(&s);
            b.set_field_state(&s.mirrored());
            for frame in 0..20 {
                let cmds: [Command; N_ROBOTS] = std::array::from_fn(|_| {
                    Command::from_action(rng.random_range(0..N_ACTIONS as u32)).expect("id < 20")
                });
                let swapped: [Command; N_ROBOTS] =
                    std::array::from_fn(|i| cmds[(i + ROBOTS_PER_TEAM) % N_ROBOTS]);
                a.step_frame(&cmds).expect("running");
                b.step_frame(&swapped).expect("running");
                let what = format!("{model:?} trial {trial} frame {frame}");
                assert_close(
                    &team_view(&a, TeamId::Away),
                    &team_view(&b, TeamId::Home),
                    2e-3,
                    &what,
                );
            }
        }
    }
}

#[test]
fn the_solver_takes_no_side_first() {
    use rand::{Rng, SeedableRng};
    // Robots apart on a grid with random headings and commands. A game turned by π with the
    // teams' labels swapped (what `FieldState::mirrored` gives) and the same game turned by π
    // with every robot keeping its index play bit for bit alike: the world's index order (home
    // first) decides nothing. What still differs between a game and its mirrored copy (the
    // jointed model, `mirrored_games_play_alike`) is rounding in the turned poses.
    for model in RobotModel::ALL {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for trial in 0..3 {
            let mut s = robots_on_grid(model, &mut rng, (1.5, 2.4), 0.1);
            s.ball = body(0.7, 0.0, 0.05, 0.0);
            let mut turned = s.clone();
            for r in turned.robots.iter_mut() {
                *r = r.mirrored();
            }
            turned.ball = s.ball.mirrored();
            let mut swapped = model_world(model, no_rules());
            let mut kept = model_world(model, no_rules());
            swapped.set_field_state(&s.mirrored());
            kept.set_field_state(&turned);
            for frame in 0..10 {
                let cmds: [Command; N_ROBOTS] = std::array::from_fn(|_| {
                    Command::from_action(rng.random_range(0..N_ACTIONS as u32)).expect("id < 20")
                });
                let relabelled: [Command; N_ROBOTS] =
                    std::array::from_fn(|i| cmds[(i + ROBOTS_PER_TEAM) % N_ROBOTS]);
                swapped.step_frame(&relabelled).expect("running");
                kept.step_frame(&cmds).expect("running");
                let (a, b) = (swapped.field_state(), kept.field_state());
                for i in 0..N_ROBOTS {
                    let j = (i + ROBOTS_PER_TEAM) % N_ROBOTS;
                    assert_eq!(
                        bits_of(&a.robots[j]),
                        bits_of(&b.robots[i]),
                        "{model:?} trial {trial} frame {frame}: robot {i}"
                    );
                }
                assert_eq!(bits_of(&a.ball), bits_of(&b.ball), "{model:?} ball");
            }
        }
    }
}

/// A fresh field with the robots standing on a grid (columns `spacing.0` apart, the two rows
/// `spacing.1`), each moved by up to `jitter` and turned at random.
fn robots_on_grid(
    model: RobotModel,
    rng: &mut impl rand::Rng,
    spacing: (f32, f32),
    jitter: f32,
) -> FieldState {
    let mut s = model_world(model, no_rules()).field_state();
    for i in 0..N_ROBOTS {
        let (gx, gy) = ((i % 5) as f32 - 2.0, (i / 5) as f32 - 0.5);
        s.robots[i] = body(
            spacing.0 * gx + rng.random_range(-jitter..jitter),
            spacing.1 * gy + rng.random_range(-jitter..jitter),
            0.045,
            rng.random_range(-3.1..3.1),
        );
    }
    s
}

fn bits_of(b: &BodyState) -> Vec<u32> {
    let r = b.rot;
    [b.pos, b.linvel, b.angvel]
        .iter()
        .flat_map(|v| [v.x, v.y, v.z])
        .chain([r.x, r.y, r.z, r.w])
        .map(f32::to_bits)
        .collect()
}
