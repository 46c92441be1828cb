//! `trainer`: trains a robot soccer team with TSHCT, QMIX, VDN or COMA.

use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use trainer::{
    finish_join, folder_state, spawn_join, AgentKind, Algo, FolderState, Games, OpponentSpec, Run,
    TrainConfig, DONE_FILE, EXIT_LEASE_LOST,
};

#[derive(Parser)]
#[command(
    name = "trainer",
    version,
    about = "Multi-agent RL for 5 vs 5 robot soccer (TSHCT, QMIX, VDN, COMA)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Train a team; writes checkpoints, metrics.jsonl and metrics.png into the run directory.
    Train(TrainArgs),
}

/// Where the networks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DeviceArg {
    Cpu,
    /// Through candle's `cuda` feature (build with `--features cuda`).
    Cuda,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// Algorithm (overrides the config file).
    #[arg(long, value_enum)]
    algo: Option<Algo>,
    /// Agent network (overrides the config file).
    #[arg(long, value_enum)]
    agent: Option<AgentKind>,
    /// TOML preset; default configs/quick.toml (built into the binary).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Training windows to collect (also `--episodes`, the paper's word for a window).
    #[arg(long, visible_alias = "episodes")]
    windows: Option<u64>,
    /// Games stepped in parallel.
    #[arg(long)]
    envs: Option<usize>,
    /// Games of the final match against the scripted team (`eval.final_games`; 0: none).
    #[arg(long)]
    final_games: Option<usize>,
    /// Run directory; default runs/{algo}__{seed}__{timestamp}.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint (`checkpoint.old` too, a save stopped
    /// between its renames); a finished run (its `done` marker) is left as it is; a folder with
    /// no checkpoint yet starts the run from --config and the other flags, else from its own
    /// config.json. The one judge of a run folder (docs/cluster.md, "Fencing").
    #[arg(long, requires = "out")]
    resume: bool,
    /// Play the games on soccer.v1 servers (comma-separated host:port) instead of in process.
    #[arg(long, value_delimiter = ',')]
    server: Vec<String>,
    /// The opponent (overrides the config file): selfplay, scripted, random, idle, remote (a
    /// client that joins through --server), or a checkpoint directory.
    #[arg(long)]
    opponent: Option<String>,
    /// With `--opponent remote`: a command that starts the remote client, run with `sh -c`
    /// for each seat; {addr}, {match}, {team} and {token} are replaced by the seat's.
    #[arg(long)]
    join_cmd: Option<String>,
    /// Device for the mixer and critic networks.
    #[arg(long, value_enum, default_value = "cpu")]
    device: DeviceArg,
}

fn device(d: DeviceArg) -> anyhow::Result<candle_core::Device> {
    match d {
        DeviceArg::Cpu => Ok(candle_core::Device::Cpu),
        DeviceArg::Cuda => candle_core::Device::new_cuda(0)
            .context("--device cuda needs a build with `--features cuda` and a CUDA GPU"),
    }
}

fn train(a: TrainArgs) -> anyhow::Result<()> {
    let device = device(a.device)?;
    let games = if a.server.is_empty() {
        Games::InProcess
    } else {
        Games::Servers(a.server.clone())
    };
    let judged = if a.resume {
        let out = a.out.clone().context("--resume needs --out")?;
        match folder_state(&out) {
            FolderState::Done => {
                println!(
                    "{}: done (its `{DONE_FILE}` marker): nothing to train",
                    out.display()
                );
                return Ok(());
            }
            FolderState::Fresh if a.config.is_some() => {
                eprintln!(
                    "no checkpoint in {}: starting the run from --config",
                    out.display()
                );
                None
            }
            _ => Some(Run::resume_on(&out, a.windows, &device, &games)?),
        }
    } else {
        None
    };
    let mut run = if let Some(run) = judged {
        run
    } else {
        let mut cfg = match &a.config {
            Some(path) => TrainConfig::from_file(path)?,
            None => TrainConfig::quick(),
        };
        if let Some(v) = a.algo {
            cfg.algo = v;
        }
        if let Some(v) = a.agent {
            cfg.agent = v;
        }
        if let Some(v) = a.seed {
            cfg.seed = v;
        }
        if let Some(v) = a.windows {
            cfg.windows = v;
        }
        if let Some(v) = a.envs {
            cfg.envs = v;
        }
        if let Some(v) = a.final_games {
            cfg.eval.final_games = v;
        }
        if let Some(v) = &a.opponent {
            cfg.selfplay.opponent = match v.as_str() {
                "selfplay" => OpponentSpec::SelfPlay,
                "scripted" => OpponentSpec::Scripted,
                "random" => OpponentSpec::Random,
                "idle" => OpponentSpec::Idle,
                "remote" => OpponentSpec::Remote,
                path => OpponentSpec::Checkpoint(PathBuf::from(path)),
            };
        }
        cfg.validate()?;
        let out = a.out.unwrap_or_else(|| {
            let ts = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            PathBuf::from("runs").join(format!("{}__{}__{}", cfg.algo.name(), cfg.seed, ts))
        });
        println!("run directory: {}", out.display());
        Run::new_on(cfg, &out, &device, &games)?
    };
    let mut joined = Vec::new();
    for seat in run.seats() {
        eprintln!(
            "{} seat: --server {} --match {} --team {} --token {}",
            seat.team, seat.addr, seat.match_id, seat.team, seat.token
        );
        if let Some(cmd) = &a.join_cmd {
            joined.push(spawn_join(cmd, &seat)?);
        }
    }
    let summary = run.run();
    let final_match = match summary {
        Ok(_) => run.final_match(),
        Err(_) => Ok(None),
    };
    // the `done` marker last, once the rest of the run is in place (and while the lease holds)
    let marked = match &summary {
        Ok(_) => run.mark_done(),
        Err(_) => Ok(()),
    };
    // closing the matches tells the joined clients that training is over
    drop(run);
    for c in joined {
        finish_join(c);
    }
    let summary = summary?;
    marked?;
    if let Some(s) = summary {
        println!(
            "final evaluation vs scripted: score {:.2} ± {:.2}, concede {:.2} ± {:.2}, score-concede rate {:.3}, win rate {:.2}",
            s.score_mean, s.score_std, s.concede_mean, s.concede_std, s.score_concede_rate, s.win_rate
        );
    }
    if let Some(m) = final_match? {
        println!("{}", m.lines());
    }
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Train(a) => train(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        // a lost lease is not a failure of the run: a newer attempt owns it (docs/cluster.md)
        let lost = matches!(
            e.downcast_ref::<trainer::Error>(),
            Some(trainer::Error::LeaseLost { .. })
        );
        std::process::exit(if lost { EXIT_LEASE_LOST } else { 1 });
    }
}
