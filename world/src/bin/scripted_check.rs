//! Plays seeded games of one built-in team against another and prints the scores.
//! `cargo run --release -p soccer-world --bin scripted_check -- [games] [minutes] [robot_model]`

use rand::SeedableRng;
use soccer_world::scripted::builtin_commands;
use soccer_world::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let games: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(4);
    let minutes: f32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let mut cfg = WorldConfig::default();
    if let Some(m) = args.get(3) {
        cfg.robot_model = RobotModel::from_name(m)
            .unwrap_or_else(|| panic!("robot model {m:?}: jointed, simple or legged"));
    }
    cfg.timing.half_frames = (minutes * 60.0 * 20.0 / 2.0) as u32;
    for (home, away) in [
        (BuiltIn::Scripted, BuiltIn::Random),
        (BuiltIn::Scripted, BuiltIn::Idle),
        (BuiltIn::Random, BuiltIn::Random),
        (BuiltIn::Scripted, BuiltIn::Scripted),
    ] {
        let mut total = [0u32; 2];
        for g in 0..games {
            let mut w = World::new(cfg.clone(), g).expect("valid");
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(g);
            let mut cmds = [Command::STOP; N_ROBOTS];
            let mut frame = 0u64;
            while !w.referee().ended() {
                if frame.is_multiple_of(2) {
                    let h = builtin_commands(home, &w, TeamId::Home, &mut rng);
                    let a = builtin_commands(away, &w, TeamId::Away, &mut rng);
                    cmds = world_commands(&h, &a);
                }
                w.step_frame(&cmds).expect("running");
                frame += 1;
            }
            let s = w.referee().score;
            total[0] += s[0];
            total[1] += s[1];
        }
        println!(
            "{home:?} vs {away:?}: {} - {} over {games} games of {minutes} min",
            total[0], total[1]
        );
    }
}
