//! `eval`: matches between checkpoints and built-in teams, with the paper's table.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};
use env_server::world::WorldConfig;
use eval::{table_csv, table_markdown, Spec};
use trainer::checkpoint::write_atomic;
use trainer::evaluate::{play_games, Summary};

#[derive(Parser)]
#[command(
    name = "eval",
    version,
    about = "Robot soccer matches and their tables"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Full games (two halves) between two sides; prints and writes the paper's table.
    Match {
        /// `scripted`, `random`, `idle`, or a checkpoint (run directory).
        #[arg(long)]
        home: String,
        #[arg(long)]
        away: String,
        #[arg(long, default_value_t = 10)]
        games: usize,
        /// Minutes per game (two halves).
        #[arg(long, default_value_t = 10.0)]
        minutes: f32,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where match.md, match.csv and match.json go.
        #[arg(long, default_value = "results")]
        out: PathBuf,
    },
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Match {
            home,
            away,
            games,
            minutes,
            seed,
            out,
        } => run_match(&home, &away, games, minutes, seed, &out),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run_match(
    home: &str,
    away: &str,
    games: usize,
    minutes: f32,
    seed: u64,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let (h, a) = (Spec::parse(home)?, Spec::parse(away)?);
    let results = play_games(
        &h.policy()?,
        &a.policy()?,
        games,
        minutes,
        &WorldConfig::default(),
        seed,
    )?;
    let s = Summary::of(&results);
    let md = table_markdown(&h.name(), &a.name(), &s);
    print!("{md}");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join("match.md"), md.as_bytes())?;
    write_atomic(
        &out.join("match.csv"),
        table_csv(&h.name(), &a.name(), &s).as_bytes(),
    )?;
    let json = serde_json::json!({ "home": h.name(), "away": a.name(), "seed": seed, "minutes": minutes, "results": results, "summary": s });
    write_atomic(
        &out.join("match.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    Ok(())
}
