//! One scripted scenario per rule of docs/world.md, rules, each showing its restart, on both
//! wheeled robot models (the scenarios are timed for wheeled robots); the fall rule on every
//! model, the legged one too.

use soccer_world::field::{self, HALF_LENGTH};
use soccer_world::referee::Phase;
use soccer_world::*;

use crate::support::*;

fn only(rule: impl FnOnce(&mut RuleSwitches)) -> RuleSwitches {
    let mut r = no_rules();
    rule(&mut r);
    r
}

fn active_ids(w: &World) -> Vec<String> {
    (0..N_ROBOTS)
        .map(RobotId::from_index)
        .filter(|id| w.referee().active(*id))
        .map(|id| id.name())
        .collect()
}

#[test]
fn kickoff_only_f2_moves_until_three_seconds() {
    for model in RobotModel::WHEELED {
        kickoff_only_f2_moves_until_three_seconds_on(model);
    }
}

fn kickoff_only_f2_moves_until_three_seconds_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, RuleSwitches::default());
    assert_eq!(active_ids(&w), vec!["home.F2"]);
    // everybody is told to drive; only F2 may
    let cmds = [Command::from_action(1).expect("backward"); N_ROBOTS];
    let gk0 = w.robot_body(0).translation();
    run(&mut w, &cmds, 20);
    // (on the floor: a jointed robot settles on its wheels by a fraction of a millimetre)
    let moved = w.robot_body(0).translation() - gk0;
    assert!(moved.x.hypot(moved.y) < 1e-3, "the GK is frozen: {moved:?}");
    assert!(w.robot_body(4).linvel().length() > 0.5, "F2 drives");
    run(&mut w, &stop(), 41);
    assert_eq!(w.referee().phase, Phase::Playing);
    assert_eq!(active_ids(&w).len(), N_ROBOTS);
}

#[test]
fn kickoff_ends_when_f2_touches_the_ball() {
    for model in RobotModel::WHEELED {
        kickoff_ends_when_f2_touches_the_ball_on(model);
    }
}

fn kickoff_ends_when_f2_touches_the_ball_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, RuleSwitches::default());
    let mut cmds = stop();
    cmds[4] = Command::from_action(0).expect("forward");
    let calls = run(&mut w, &cmds, 10);
    assert!(calls.iter().all(|c| *c == Call::None));
    assert_eq!(
        w.referee().phase,
        Phase::Playing,
        "F2 reached the ball within 0.5 s"
    );
}

#[test]
fn goal_scores_pauses_and_gives_kickoff_to_the_conceding_team() {
    for model in RobotModel::WHEELED {
        goal_scores_pauses_and_gives_kickoff_to_the_conceding_team_on(model);
    }
}

fn goal_scores_pauses_and_gives_kickoff_to_the_conceding_team_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, only(|r| r.kickoff = true));
    run(&mut w, &stop(), 61); // past the first kickoff
    let mut s = w.field_state();
    s.ball = body(HALF_LENGTH - 0.1, 0.0, 0.05, 0.0);
    s.ball.linvel = rapier3d::prelude::Vector::new(2.0, 0.0, 0.0);
    w.set_field_state(&s);
    let calls = run(&mut w, &stop(), 5);
    assert!(
        calls.contains(&Call::Goal {
            scorer: TeamId::Home
        }),
        "{calls:?}"
    );
    assert_eq!(w.referee().score, [1, 0]);
    assert_eq!(
        Call::Goal {
            scorer: TeamId::Home
        }
        .reason_for(TeamId::Home),
        ResetReason::ScoreMyTeam
    );
    assert_eq!(
        Call::Goal {
            scorer: TeamId::Home
        }
        .reason_for(TeamId::Away),
        ResetReason::ScoreOpponent
    );
    let b = w.ball_body().translation();
    assert!(
        b.x.abs() < 1e-3 && b.y.abs() < 1e-3,
        "ball back on the centre spot"
    );
    assert!(active_ids(&w).is_empty(), "play pauses");
    run(&mut w, &stop(), 60);
    assert_eq!(
        active_ids(&w),
        vec!["away.F2"],
        "the conceding team kicks off"
    );
}

/// Rolls the ball at 2 m/s into the goal the home team attacks in the first half, from 0.1 m out,
/// past the goalkeeper.
fn shoot_into_away_goal(w: &mut World) -> Vec<Call> {
    let mut s = w.field_state();
    // beside the goalkeeper, who stands on the goal's centre line
    s.ball = body(HALF_LENGTH - 0.1, 0.35, 0.05, 0.0);
    s.ball.linvel = rapier3d::prelude::Vector::new(2.0, 0.0, 0.0);
    w.set_field_state(&s);
    run(w, &stop(), 5)
}

/// A kickoff world under `form` in which `toucher` (a world index) has touched the ball once
/// after the kickoff (none: only the kicking F2 has).
fn kickoff_touched_by(model: RobotModel, form: KickoffGoalRule, toucher: Option<usize>) -> World {
    let rules = only(|r| {
        r.kickoff = true;
        r.no_goal_from_kickoff = form;
    });
    let mut w = model_world(model, rules);
    if let Some(i) = toucher {
        // the ball rolled into the toucher from 0.3 m behind it (toward -x)
        let p = w.robot_body(i).translation();
        let mut s = w.field_state();
        let dir = if p.x > 0.0 { -1.0 } else { 1.0 };
        s.ball = body(p.x + dir * 0.3, p.y, 0.05, 0.0);
        s.ball.linvel = rapier3d::prelude::Vector::new(-dir * 2.0, 0.0, 0.0);
        w.set_field_state(&s);
        run(&mut w, &stop(), 10);
        assert!(
            w.last_touch_frame(i).is_some(),
            "robot {i} touched the ball"
        );
    }
    w
}

#[test]
fn no_goal_straight_from_a_kickoff_in_each_form() {
    for model in RobotModel::WHEELED {
        no_goal_straight_from_a_kickoff_in_each_form_on(model);
    }
}

fn no_goal_straight_from_a_kickoff_in_each_form_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    use KickoffGoalRule::*;
    // home kicks off; away F1 (world index 8) is a defender, home F1 (index 3) a team-mate of
    // the kicker; (form, toucher, a goal counts?)
    let cases = [
        (Off, None, true),
        (Direct, None, false),
        (Direct, Some(8), true),
        (Direct, Some(3), true),
        (Indirect, None, false),
        (Indirect, Some(8), false),
        (Indirect, Some(3), true),
    ];
    for (form, toucher, counts) in cases {
        let mut w = kickoff_touched_by(model, form, toucher);
        let calls = shoot_into_away_goal(&mut w);
        let what = format!("{form:?}, touched by {toucher:?}: {calls:?}");
        if counts {
            assert!(
                calls.contains(&Call::Goal {
                    scorer: TeamId::Home
                }),
                "{what}"
            );
            assert_eq!(w.referee().score, [1, 0], "{what}");
        } else {
            assert!(
                calls.contains(&Call::GoalKick { team: TeamId::Away }),
                "{what}"
            );
            assert_eq!(w.referee().score, [0, 0], "{what}");
        }
    }
    // with kickoffs switched off no form applies
    for form in KickoffGoalRule::ALL {
        let mut w = model_world(model, only(|r| r.no_goal_from_kickoff = form));
        shoot_into_away_goal(&mut w);
        assert_eq!(w.referee().score, [1, 0], "{form:?}");
    }
}

#[test]
fn halves_swap_sides_and_the_game_ends() {
    for model in RobotModel::WHEELED {
        halves_swap_sides_and_the_game_ends_on(model);
    }
}

fn halves_swap_sides_and_the_game_ends_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut cfg = WorldConfig::default();
    cfg.rules = only(|r| r.halves = true);
    cfg.timing.half_frames = 100;
    let mut w = World::new(cfg, 1).expect("valid");
    assert_eq!(w.referee().attack_sign(TeamId::Home), 1.0);
    let calls = run(&mut w, &stop(), 100);
    assert_eq!(calls[99], Call::HalfTime);
    assert_eq!(w.referee().attack_sign(TeamId::Home), -1.0);
    // the home GK now stands at +x
    assert!(w.robot_body(0).translation().x > 3.0);
    let calls = run(&mut w, &stop(), 100);
    assert_eq!(calls[99], Call::GameEnd);
    assert!(matches!(
        w.step_frame(&stop()),
        Err(WorldError::GameOver { .. })
    ));
}

#[test]
fn deadlock_relocates_the_ball_by_quadrant() {
    for model in RobotModel::WHEELED {
        deadlock_relocates_the_ball_by_quadrant_on(model);
    }
}

fn deadlock_relocates_the_ball_by_quadrant_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, only(|r| r.deadlock = true));
    scene(&mut w, &[], (-0.5, -0.3));
    let calls = run(&mut w, &stop(), 80);
    assert_eq!(calls[79], Call::Deadlock);
    assert!(calls[..79].iter().all(|c| *c == Call::None));
    let b = w.ball_body().translation();
    assert!(
        (b.x + 1.5).abs() < 1e-3 && (b.y + 1.0).abs() < 1e-3,
        "{b:?}"
    );
}

#[test]
fn deadlock_in_a_penalty_area_gives_a_goal_kick_and_in_a_corner_a_corner_kick() {
    for model in RobotModel::WHEELED {
        deadlock_in_a_penalty_area_gives_a_goal_kick_and_in_a_corner_a_corner_kick_on(model);
    }
}

fn deadlock_in_a_penalty_area_gives_a_goal_kick_and_in_a_corner_a_corner_kick_on(
    model: RobotModel,
) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, only(|r| r.deadlock = true));
    // the away goal is at +x in the first half
    scene(
        &mut w,
        &[(5, HALF_LENGTH - 0.3, 0.3, 0.0)],
        (HALF_LENGTH - 0.5, 0.0),
    );
    let calls = run(&mut w, &stop(), 80);
    assert_eq!(calls[79], Call::GoalKick { team: TeamId::Away });
    assert_eq!(active_ids(&w), vec!["away.GK"]);

    let mut w = model_world(model, only(|r| r.deadlock = true));
    scene(&mut w, &[], (HALF_LENGTH - 0.3, 1.6));
    let calls = run(&mut w, &stop(), 80);
    assert_eq!(calls[79], Call::CornerKick { team: TeamId::Home });
    assert_eq!(active_ids(&w), vec!["home.F2"]);
}

#[test]
fn ball_out_of_play_gives_a_goal_kick_or_a_corner_kick() {
    for model in RobotModel::WHEELED {
        ball_out_of_play_gives_a_goal_kick_or_a_corner_kick_on(model);
    }
}

fn ball_out_of_play_gives_a_goal_kick_or_a_corner_kick_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    // nobody touched it, out beyond the away end: goal kick to the away team
    let mut w = model_world(model, only(|r| r.out_of_play = true));
    scene(&mut w, &[], (HALF_LENGTH + 0.3, 1.5));
    let calls = run(&mut w, &stop(), 1);
    assert_eq!(calls[0], Call::GoalKick { team: TeamId::Away });
    let b = w.ball_body().translation();
    assert!(
        b.x > 3.0 && b.y.abs() < 1e-3,
        "ball at the away goal kick spot: {b:?}"
    );

    // an away robot lifts it over its own end wall: corner kick to the home team
    let mut w = model_world(model, only(|r| r.out_of_play = true));
    scene(
        &mut w,
        &[(8, HALF_LENGTH - 0.6, 1.2, 0.0)],
        (HALF_LENGTH - 0.47, 1.2),
    );
    let mut cmds = stop();
    cmds[8] = Command {
        kick_speed: 10.0,
        kick_angle: 10.0,
        ..Command::STOP
    };
    let calls = run(&mut w, &cmds, 20);
    assert!(
        calls.contains(&Call::CornerKick { team: TeamId::Home }),
        "{calls:?}"
    );
    assert_eq!(active_ids(&w), vec!["home.F2"]);
}

#[test]
fn penalty_area_crowding() {
    for model in RobotModel::WHEELED {
        penalty_area_crowding_on(model);
    }
}

fn penalty_area_crowding_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    // four away robots defend their area (at +x) with the ball in it: penalty kick for home
    let mut w = model_world(model, only(|r| r.penalty_area_crowding = true));
    let x = HALF_LENGTH - 0.5;
    scene(
        &mut w,
        &[
            (5, x, -0.6, 0.0),
            (6, x, -0.2, 0.0),
            (7, x, 0.2, 0.0),
            (8, x, 0.6, 0.0),
        ],
        (x - 0.2, 0.0),
    );
    let calls = run(&mut w, &stop(), 1);
    assert_eq!(calls[0], Call::PenaltyKick { team: TeamId::Home });
    let b = w.ball_body().translation();
    assert!(
        (b.x - (HALF_LENGTH - 0.65)).abs() < 1e-3,
        "ball on the penalty spot: {b:?}"
    );
    assert_eq!(active_ids(&w), vec!["home.F2", "away.GK"]);

    // three home attackers in the away area: goal kick for away
    let mut w = model_world(model, only(|r| r.penalty_area_crowding = true));
    scene(
        &mut w,
        &[(2, x, -0.6, 0.0), (3, x, 0.0, 0.0), (4, x, 0.6, 0.0)],
        (x - 0.2, 0.3),
    );
    let calls = run(&mut w, &stop(), 1);
    assert_eq!(calls[0], Call::GoalKick { team: TeamId::Away });
}

#[test]
fn attacker_in_opponent_area_and_goalkeeper_outside_return_to_formation() {
    for model in RobotModel::WHEELED {
        attacker_in_opponent_area_and_goalkeeper_outside_return_to_formation_on(model);
    }
}

fn attacker_in_opponent_area_and_goalkeeper_outside_return_to_formation_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, only(|r| r.reposition = true));
    scene(
        &mut w,
        &[(3, HALF_LENGTH - 0.4, 0.0, 0.0), (0, -1.0, 0.0, 0.0)],
        (0.0, 1.0),
    );
    run(&mut w, &stop(), 20);
    assert!(
        w.robot_body(3).translation().x > 3.0,
        "still there after 1 s"
    );
    run(&mut w, &stop(), 2);
    let (fx, fy, _) = field::formation_position(3);
    let p = w.robot_body(3).translation();
    assert!(
        (p.x - fx).abs() < 0.05 && (p.y - fy).abs() < 0.05,
        "F1 back at formation: {p:?}"
    );
    let p = w.robot_body(0).translation();
    assert!(
        field::in_penalty_area(p.x, p.y, -1.0),
        "GK back in its area: {p:?}"
    );
}

#[test]
fn fallen_robot_waits_in_the_foul_zone_then_returns() {
    for model in RobotModel::ALL {
        fallen_robot_waits_in_the_foul_zone_then_returns_on(model);
    }
}

fn fallen_robot_waits_in_the_foul_zone_then_returns_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    let mut w = model_world(model, only(|r| r.foul_zone = true));
    scene(&mut w, &[], (0.0, 1.0));
    let mut s = w.field_state();
    // D1 on its back
    s.robots[1] = BodyState {
        rot: rapier3d::prelude::Rotation::from_rotation_x(std::f32::consts::PI),
        ..body(-1.0, 0.0, 0.05, 0.0)
    };
    w.set_field_state(&s);
    run(&mut w, &stop(), 60);
    assert!(w.referee().in_foul_zone(RobotId::from_index(1)));
    assert!(!w.robot_body(1).is_enabled());
    assert!(!w.referee().active(RobotId::from_index(1)));
    run(&mut w, &stop(), 100);
    assert!(!w.referee().in_foul_zone(RobotId::from_index(1)));
    let b = w.robot_body(1);
    assert!(b.is_enabled() && robot::upright(b.rotation()));
    let (fx, _, _) = field::formation_position(1);
    assert!((b.translation().x - fx).abs() < 0.05);
}

#[test]
fn no_kicking_inside_the_opponent_penalty_area() {
    for model in RobotModel::WHEELED {
        no_kicking_inside_the_opponent_penalty_area_on(model);
    }
}

fn no_kicking_inside_the_opponent_penalty_area_on(model: RobotModel) {
    eprintln!("robot model {model:?}");
    for (rule_on, expect_kick) in [(true, false), (false, true)] {
        let mut w = model_world(
            model,
            only(|r| r.no_kick_in_opponent_penalty_area = rule_on),
        );
        let x = HALF_LENGTH - 0.6;
        scene(&mut w, &[(3, x, 0.0, 0.0)], (x + 0.13, 0.0));
        let mut cmds = stop();
        cmds[3] = Command {
            kick_speed: 10.0,
            ..Command::STOP
        };
        run(&mut w, &cmds, 1);
        let kicked = w.ball_body().linvel().length() > 3.0;
        assert_eq!(kicked, expect_kick, "rule on: {rule_on}");
    }
}
