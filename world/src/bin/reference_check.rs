//! Plays seeded games of the reference team against the other built-in teams, half of them at
//! home, in parallel, and prints goals and wins (the quick look; `eval match --both-ways` gives
//! the figures with intervals, docs/evaluation.md).
//! `cargo run --release -p soccer-world --bin reference_check -- [games] [minutes] [first seed]`

use rand::SeedableRng;
use rayon::prelude::*;
use soccer_world::scripted::builtin_commands;
use soccer_world::*;

/// Goals `[home, away]` of one game.
fn game(cfg: &WorldConfig, seed: u64, home: BuiltIn, away: BuiltIn) -> [u32; 2] {
    let Ok(mut w) = World::new(cfg.clone(), seed) else {
        unreachable!("the default world is valid")
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut cmds = [Command::STOP; N_ROBOTS];
    let mut frame = 0u64;
    while !w.referee().ended() {
        if frame.is_multiple_of(2) {
            let h = builtin_commands(home, &w, TeamId::Home, &mut rng);
            let a = builtin_commands(away, &w, TeamId::Away, &mut rng);
            cmds = world_commands(&h, &a);
        }
        if let Err(e) = w.step_frame(&cmds) {
            eprintln!("game {seed}: {e}");
            std::process::exit(1);
        }
        frame += 1;
    }
    w.referee().score
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let games: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(8);
    let minutes: f32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let first: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut cfg = WorldConfig::default();
    cfg.timing.half_frames = ((minutes * 60.0 * 20.0 / 2.0) as u32).max(20);
    let mut summary = Vec::new();
    for opp in [BuiltIn::Scripted, BuiltIn::Random, BuiltIn::Idle] {
        // [ours, theirs] per game, the first half at home
        let results: Vec<[u32; 2]> = (0..games)
            .into_par_iter()
            .map(|g| {
                let seed = first + g;
                if g < games.div_ceil(2) {
                    game(&cfg, seed, BuiltIn::Reference, opp)
                } else {
                    let [a, b] = game(&cfg, seed, opp, BuiltIn::Reference);
                    [b, a]
                }
            })
            .collect();
        let (s, c): (u32, u32) = results.iter().fold((0, 0), |t, r| (t.0 + r[0], t.1 + r[1]));
        let wins = results.iter().filter(|r| r[0] > r[1]).count();
        let losses = results.iter().filter(|r| r[0] < r[1]).count();
        println!(
            "reference vs {opp:?}: {s} - {c} over {games} games of {minutes} min, \
             {wins} won, {losses} lost"
        );
        summary.push(serde_json::json!({
            "opponent": format!("{opp:?}"), "for": s, "against": c, "won": wins, "lost": losses,
        }));
    }
    println!(
        "{}",
        serde_json::json!({ "games": games, "minutes": minutes, "first_seed": first, "pairings": summary })
    );
}
