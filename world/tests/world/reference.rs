//! The reference team: the observation values it reads are the layout's, it plays the table of
//! cases its Python twin is checked against too, and it beats the scripted team.

use rand::SeedableRng;
use soccer_world::observation::observation_layout;
use soccer_world::reference::idx;
use soccer_world::scripted::builtin_commands;
use soccer_world::*;

#[test]
fn reads_the_layouts_names() {
    let names: Vec<String> = observation_layout().into_iter().map(|f| f.name).collect();
    for (i, name) in [
        (idx::SELF_X, "self.x"),
        (idx::SELF_Y, "self.y"),
        (idx::COS_HEADING, "self.cos_heading"),
        (idx::SIN_HEADING, "self.sin_heading"),
        (idx::CLOSEST, "self.closest"),
        (idx::ACTIVE, "self.active"),
        (idx::BALL_DISTANCE, "ball.distance"),
        (idx::BALL_BEARING, "ball.bearing"),
        (idx::MATES, "mate.D1.visible"),
        (idx::MATES + 1, "mate.D1.distance"),
        (idx::MATES + 2, "mate.D1.bearing"),
        (idx::OPPS, "opp.GK.visible"),
        (idx::OPPS + 14, "opp.F2.bearing"),
    ] {
        assert_eq!(names[i], name, "index {i}");
    }
}

/// The committed table (`reference_cases.json`, written by the `reference_cases` binary):
/// every case's action is what the team plays now. The Python twin's test reads the same file.
#[test]
fn plays_the_table_of_cases() {
    let text = include_str!("reference_cases.json");
    let doc: serde_json::Value = serde_json::from_str(text).expect("json");
    let cases = doc["cases"].as_array().expect("cases");
    assert!(cases.len() > 400, "{} cases", cases.len());
    let mut actions = std::collections::BTreeSet::new();
    for (k, c) in cases.iter().enumerate() {
        let obs: Vec<f32> = c["obs"]
            .as_array()
            .expect("obs")
            .iter()
            .map(|v| v.as_f64().expect("number") as f32)
            .collect();
        let slot = c["slot"].as_u64().expect("slot") as usize;
        let want = c["action"].as_u64().expect("action") as u32;
        assert_eq!(reference_action(&obs, slot), want, "case {k} (slot {slot})");
        actions.insert(want);
    }
    // the table exercises the team: driving, turning, backing, kicking and stopping
    for a in [0, 1, 16, 17, 19] {
        assert!(
            actions.contains(&a),
            "no case plays action {a}: {actions:?}"
        );
    }
    assert!(actions.len() >= 10, "{actions:?}");
}

/// A robot the rules hold, or an observation too short, stops.
#[test]
fn a_held_robot_stops() {
    let w = World::new(WorldConfig::default(), 3).expect("world");
    let mut obs = [0.0f32; soccer_world::OBS_DIM];
    soccer_world::observation::observe(
        &w,
        RobotId {
            team: TeamId::Away,
            slot: 1,
        },
        &mut obs,
    );
    obs[idx::ACTIVE] = 0.0;
    assert_eq!(reference_action(&obs, 1), STOP_ACTION);
    assert_eq!(reference_action(&obs[..10], 1), STOP_ACTION);
}

/// Over four 2-minute games, two at home, the reference team outscores the scripted team.
#[test]
fn outscores_the_scripted_team() {
    let mut cfg = WorldConfig::default();
    cfg.timing.half_frames = 1200;
    let (mut ours, mut theirs) = (0, 0);
    for g in 0..4u64 {
        let mut w = World::new(cfg.clone(), 100 + g).expect("world");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(g);
        let (me, opp) = if g < 2 {
            (TeamId::Home, TeamId::Away)
        } else {
            (TeamId::Away, TeamId::Home)
        };
        let mut frame = 0u64;
        let mut cmds = [Command::STOP; N_ROBOTS];
        while !w.referee().ended() {
            if frame.is_multiple_of(2) {
                let r = builtin_commands(BuiltIn::Reference, &w, me, &mut rng);
                let s = builtin_commands(BuiltIn::Scripted, &w, opp, &mut rng);
                cmds = if me == TeamId::Home {
                    world_commands(&r, &s)
                } else {
                    world_commands(&s, &r)
                };
            }
            w.step_frame(&cmds).expect("step");
            frame += 1;
        }
        let score = w.referee().score;
        ours += score[me.index()];
        theirs += score[opp.index()];
    }
    assert!(ours > theirs, "reference {ours} - scripted {theirs}");
}
