//! Writes the table of cases the reference team and its Python twin are both checked against
//! (`world/tests/world/reference_cases.json`): observations from seeded games of the reference
//! team against the scripted and the random team, each with the action the reference team
//! plays for it.
//! `cargo run --release -p soccer-world --bin reference_cases > world/tests/world/reference_cases.json`

use rand::SeedableRng;
use soccer_world::observation::{observe, OBS_DIM};
use soccer_world::scripted::builtin_commands;
use soccer_world::*;

/// Every this many decisions, all ten robots' observations become cases.
const EVERY: u64 = 29;
/// Besides, every observation the team kicks from, up to this many.
const MAX_KICKS: usize = 60;

fn main() {
    let mut cfg = WorldConfig::default();
    cfg.timing.half_frames = 600; // two 30-second halves
    let mut cases = Vec::new();
    let mut kicks = 0;
    for (seed, away) in [(1u64, BuiltIn::Scripted), (2, BuiltIn::Random)] {
        let Ok(mut w) = World::new(cfg.clone(), seed) else {
            unreachable!("the default world is valid")
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut cmds = [Command::STOP; N_ROBOTS];
        let mut frame = 0u64;
        while !w.referee().ended() {
            if frame.is_multiple_of(2) {
                let decision = frame / 2;
                for team in TeamId::BOTH {
                    for slot in 0..ROBOTS_PER_TEAM {
                        let mut obs = [0.0f32; OBS_DIM];
                        observe(&w, RobotId { team, slot }, &mut obs);
                        let action = reference_action(&obs, slot);
                        let kick = action == 16 || action == 17;
                        if decision.is_multiple_of(EVERY) || (kick && kicks < MAX_KICKS) {
                            kicks += usize::from(kick);
                            cases.push(serde_json::json!({
                                "slot": slot, "action": action, "obs": obs.to_vec(),
                            }));
                        }
                    }
                }
                let h = builtin_commands(BuiltIn::Reference, &w, TeamId::Home, &mut rng);
                let a = builtin_commands(away, &w, TeamId::Away, &mut rng);
                cmds = world_commands(&h, &a);
            }
            if let Err(e) = w.step_frame(&cmds) {
                eprintln!("step: {e}");
                std::process::exit(1);
            }
            frame += 1;
        }
    }
    let doc = serde_json::json!({
        "about": "observation (46 f32, the team's view), slot, and the reference team's action; \
                  written by world/src/bin/reference_cases.rs",
        "cases": cases,
    });
    match serde_json::to_string(&doc) {
        Ok(s) => println!("{s}"),
        Err(e) => {
            eprintln!("json: {e}");
            std::process::exit(1);
        }
    }
}
