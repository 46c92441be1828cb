//! `fmu_bench`: the cost of a step through the FMU layer against `SoccerEnv::step` in process,
//! side by side in one run (docs/fmi.md, figures). Both play the same game (same seed, same
//! actions, the scripted away team); rounds alternate so that drift in the machine's speed
//! falls on both. The last line is JSON.

use std::time::Instant;

use clap::Parser;
use fmu::fmi3::{Instance, Model, Values, ValuesMut};
use fmu::soccer::{builtin_rng, Var};
use fmu::SoccerModel;
use soccer_world::scripted::builtin_commands;
use soccer_world::{BuiltIn, SoccerEnv, TeamAction, TeamId, WorldConfig, OBS_DIM};

#[derive(Parser)]
struct Args {
    /// Decisions a round.
    #[arg(long, default_value_t = 2000)]
    decisions: usize,
    /// Rounds of each, alternating.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn actions(k: usize) -> [i32; 5] {
    std::array::from_fn(|r| ((k * 7 + r * 3 + k / 11) % 20) as i32)
}

/// Seconds for `n` decisions of `SoccerEnv::step`, reading home's observations as the FMU does.
fn native(seed: u64, n: usize) -> anyhow::Result<(f64, f32)> {
    let mut env = SoccerEnv::new(WorldConfig::default(), seed)?;
    let mut rng = builtin_rng(seed);
    let mut check = 0.0;
    let t = Instant::now();
    for k in 0..n {
        let a: Vec<u32> = actions(k).iter().map(|x| *x as u32).collect();
        let home = TeamAction::Discrete(a).to_commands(TeamId::Home)?;
        let away = builtin_commands(BuiltIn::Scripted, env.world(), TeamId::Away, &mut rng);
        let s = env.step(&soccer_world::world_commands(&home, &away))?;
        check += s.teams[0].obs[4][0];
    }
    Ok((t.elapsed().as_secs_f64(), check))
}

/// Seconds for `n` DoSteps of 0.1 s through the FMU layer, with a set of the actions before and
/// a get of home's observations after each, as a master does.
fn through_fmu(seed: u64, n: usize) -> anyhow::Result<(f64, f32)> {
    let token = SoccerModel::info().token;
    let mut i = Instance::<SoccerModel>::new("bench", token, None)?;
    i.set(&[Var::Seed.vr() as u32], Values::U64(&[seed]))?;
    i.enter_initialization(0.0)?;
    i.exit_initialization()?;
    let mut obs = vec![0f32; 5 * OBS_DIM];
    let mut check = 0.0;
    let t = Instant::now();
    for k in 0..n {
        i.set(&[Var::HomeActions.vr() as u32], Values::I32(&actions(k)))?;
        i.do_step(i.time(), 0.1)?;
        i.get(&[Var::HomeObs.vr() as u32], ValuesMut::F32(&mut obs))?;
        check += obs[4 * OBS_DIM];
    }
    Ok((t.elapsed().as_secs_f64(), check))
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let (mut best_native, mut best_fmu) = (f64::INFINITY, f64::INFINITY);
    for round in 0..a.rounds {
        let (tn, cn) = native(a.seed, a.decisions)?;
        let (tf, cf) = through_fmu(a.seed, a.decisions)?;
        anyhow::ensure!(
            cn.to_bits() == cf.to_bits(),
            "the two played different games"
        );
        println!(
            "round {round}: SoccerEnv::step {:.1} us, DoStep {:.1} us a decision",
            tn * 1e6 / a.decisions as f64,
            tf * 1e6 / a.decisions as f64
        );
        best_native = best_native.min(tn);
        best_fmu = best_fmu.min(tf);
    }
    let overhead = best_fmu / best_native - 1.0;
    println!(
        "best of {}: SoccerEnv::step {:.1} us, DoStep {:.1} us: overhead {:+.2}%",
        a.rounds,
        best_native * 1e6 / a.decisions as f64,
        best_fmu * 1e6 / a.decisions as f64,
        overhead * 100.0
    );
    println!(
        "{{\"decisions\":{},\"rounds\":{},\"native_us\":{:.2},\"fmu_us\":{:.2},\"overhead_pct\":{:.3}}}",
        a.decisions,
        a.rounds,
        best_native * 1e6 / a.decisions as f64,
        best_fmu * 1e6 / a.decisions as f64,
        overhead * 100.0
    );
    Ok(())
}
