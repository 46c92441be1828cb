//! `eval`: matches, tournaments, training plots and replays.

use std::path::{Path, PathBuf};
use std::process::Child;

use anyhow::Context;
use clap::{Parser, Subcommand};
use eval::remote::play_remote;
use eval::replay::Replay;
use eval::tournament;
use eval::{table_csv, table_markdown, Spec};
use soccer_world::WorldConfig;
use trainer::{play_games_recorded, write_atomic, Summary};

#[derive(Parser)]
#[command(
    name = "eval",
    version,
    about = "Robot soccer matches, tournaments, training plots and replays"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Full games (two halves) between two sides; prints and writes the paper's table.
    Match {
        /// `scripted`, `random`, `idle`, `remote:ADDR` (a client joins through the server at
        /// ADDR) or a checkpoint (run directory).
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
        /// Store every frame of every game in this replay file (a remote match's as its server
        /// recorded them).
        #[arg(long)]
        record: Option<PathBuf>,
        /// A command that starts the remote client, run with `sh -c` once the match is open;
        /// {addr}, {match}, {team} and {token} are replaced by its seat.
        #[arg(long)]
        join_cmd: Option<String>,
        /// A world config (TOML: `robot_model`, `[rules]`, `[reward]`, `[timing]`; unknown keys
        /// are named) instead of the default world; match.json records the one played.
        #[arg(long)]
        world: Option<PathBuf>,
        /// Each side at home in half the games (the first half as named, then swapped, on the
        /// same seeds); the table reads from `--home`'s side all the same.
        #[arg(long)]
        both_ways: bool,
    },
    /// Every seed's results (folders as `scripts/replicate.sh` writes them) as one table: each
    /// headline figure's mean over the seeds, its 95% bootstrap interval and the IQM.
    Aggregate {
        /// The seeds' results folders (e.g. results/replication/seed0 seed1 seed2).
        #[arg(required = true)]
        seeds: Vec<PathBuf>,
        /// Where aggregate.md, aggregate.json and the curves with their bands go.
        #[arg(long)]
        out: PathBuf,
    },
    /// A round robin, every pairing both ways round: Elo ratings with their uncertainty and
    /// the score-concede matrix (Markdown, CSV, JSON and a heat-map PNG).
    Tournament {
        /// `[NAME=]SPEC`, at least two (SPEC as for `match`, not remote).
        #[arg(long = "entrant", required = true, num_args = 1)]
        entrants: Vec<String>,
        /// Games per pairing and way round.
        #[arg(long, default_value_t = 4)]
        games: usize,
        #[arg(long, default_value_t = 10.0)]
        minutes: f32,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "results/tournament")]
        out: PathBuf,
    },
    /// The paper's figures from training runs (metrics.jsonl), runs overlaid: total reward, and
    /// score, concede and score-concede rate against the fixed opponent, vs training windows.
    Plot {
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, default_value = "results/plots")]
        out: PathBuf,
    },
    /// Every kept policy snapshot of each run (`RUN/policies/`) against one fixed opponent:
    /// the paper's curves against training windows (reward per decision, score, concede,
    /// score-concede rate) and each run's best 10 consecutive games; a rerun skips what it
    /// already wrote.
    Curve {
        /// `[NAME=]RUN_DIR`, one or more (named after the directory by default).
        #[arg(required = true)]
        runs: Vec<String>,
        /// `scripted`, `random`, `idle`, a checkpoint or a policy snapshot.
        #[arg(long)]
        opponent: String,
        /// Games per snapshot.
        #[arg(long, default_value_t = 10)]
        games: usize,
        #[arg(long, default_value_t = 10.0)]
        minutes: f32,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "results/curve")]
        out: PathBuf,
    },
    /// One self-contained HTML page that plays a recorded game.
    Replay {
        file: PathBuf,
        #[arg(long)]
        html: PathBuf,
        /// Which game of the replay.
        #[arg(long, default_value_t = 0)]
        game: usize,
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
            record,
            join_cmd,
            world,
            both_ways,
        } => run_match(
            &MatchArgs {
                home,
                away,
                games,
                minutes,
                seed,
                record,
                join_cmd,
                world,
                both_ways,
            },
            &out,
        ),
        Cmd::Tournament {
            entrants,
            games,
            minutes,
            seed,
            out,
        } => run_tournament(&entrants, games, minutes, seed, &out),
        Cmd::Plot { runs, out } => run_plot(&runs, &out),
        Cmd::Aggregate { seeds, out } => run_aggregate(&seeds, &out),
        Cmd::Curve {
            runs,
            opponent,
            games,
            minutes,
            seed,
            out,
        } => run_curve(&runs, &opponent, games, minutes, seed, &out),
        Cmd::Replay { file, html, game } => run_replay(&file, &html, game),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

struct MatchArgs {
    home: String,
    away: String,
    games: usize,
    minutes: f32,
    seed: u64,
    record: Option<PathBuf>,
    join_cmd: Option<String>,
    world: Option<PathBuf>,
    both_ways: bool,
}

fn run_match(a: &MatchArgs, out: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(a.games > 0, "--games must be at least 1");
    let (h, w) = (Spec::parse(&a.home)?, Spec::parse(&a.away)?);
    let remote = matches!(h, Spec::Remote(_)) || matches!(w, Spec::Remote(_));
    let world = match &a.world {
        None => WorldConfig::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("--world {}: {e}", p.display()))?;
            WorldConfig::from_toml(&text)
                .map_err(|e| anyhow::anyhow!("--world {}: {e}", p.display()))?
        }
    };
    // which games `--home`'s side plays at home
    let at_home: Vec<bool> = (0..a.games)
        .map(|g| !a.both_ways || g < a.games.div_ceil(2))
        .collect();
    let results = if a.both_ways {
        anyhow::ensure!(
            !remote && a.record.is_none(),
            "--both-ways plays both sides in this process, without --record"
        );
        let first = a.games.div_ceil(2);
        let (h, w) = (h.policy()?, w.policy()?);
        let mut r = play_games_recorded(&h, &w, first, a.minutes, &world, a.seed, false)?.0;
        let swapped =
            play_games_recorded(&w, &h, a.games - first, a.minutes, &world, a.seed, false)?.0;
        r.extend(swapped.into_iter().map(|[x, y]| [y, x]));
        r
    } else if remote {
        let mut children: Vec<Child> = Vec::new();
        let record = a.record.is_some();
        let r = play_remote(&h, &w, a.games, a.minutes, &world, a.seed, record, |seat| {
            eprintln!(
                "{} seat: --server {} --match {} --team {} --token {}",
                seat.team, seat.addr, seat.match_id, seat.team, seat.token
            );
            if let Some(cmd) = &a.join_cmd {
                children.push(trainer::spawn_join(cmd, seat)?);
            }
            Ok(())
        });
        for c in children {
            trainer::finish_join(c);
        }
        let played = r?;
        save_replay(a, &h, &w, &world, &played.scores, played.frames)?;
        played.scores
    } else {
        let (results, frames) = play_games_recorded(
            &h.policy()?,
            &w.policy()?,
            a.games,
            a.minutes,
            &world,
            a.seed,
            a.record.is_some(),
        )?;
        save_replay(a, &h, &w, &world, &results, frames)?;
        results
    };
    let s = Summary::of(&results);
    let md = table_markdown(&h.name(), &w.name(), &s);
    print!("{md}");
    let iv = trainer::Intervals::of(&results, a.seed);
    println!(
        "95% intervals over {} games: score [{:.2}, {:.2}], concede [{:.2}, {:.2}], rate [{:.3}, {:.3}], wins {} [{:.2}, {:.2}]",
        iv.games, iv.score.0, iv.score.1, iv.concede.0, iv.concede.1, iv.rate.0, iv.rate.1, iv.wins, iv.win_rate.0, iv.win_rate.1
    );
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join("match.md"), md.as_bytes())?;
    write_atomic(
        &out.join("match.csv"),
        table_csv(&h.name(), &w.name(), &s).as_bytes(),
    )?;
    // results read from `--home`'s side; `home_at_home` says where each game was played
    let json = serde_json::json!({ "home": h.name(), "away": w.name(), "seed": a.seed, "minutes": a.minutes, "world": world, "both_ways": a.both_ways, "home_at_home": at_home, "results": results, "summary": s, "intervals": iv });
    write_atomic(
        &out.join("match.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    Ok(())
}

/// `NAME=SPEC` or `SPEC` (named after its last path component).
/// With `--record`, the match's replay (both sides in process, or recorded by the server).
fn save_replay(
    a: &MatchArgs,
    h: &Spec,
    w: &Spec,
    world: &WorldConfig,
    scores: &[[u32; 2]],
    frames: Vec<Vec<soccer_world::RecordedFrame>>,
) -> anyhow::Result<()> {
    let Some(path) = &a.record else {
        return Ok(());
    };
    let replay = Replay::of_match(
        h.name(),
        w.name(),
        a.seed,
        a.minutes,
        world,
        scores.to_vec(),
        frames,
    );
    write_atomic(path, &replay.to_bytes()?)?;
    eprintln!("replay: {}", path.display());
    Ok(())
}

fn entrant(s: &str) -> anyhow::Result<(String, Spec)> {
    if let Some((name, spec)) = s.split_once('=') {
        if !name.is_empty() && !name.contains(['/', ':']) {
            return Ok((name.to_string(), Spec::parse(spec)?));
        }
    }
    let spec = Spec::parse(s)?;
    let name = match &spec {
        Spec::Checkpoint(p) => p
            .components()
            .rev()
            .map(|c| c.as_os_str().to_string_lossy().to_string())
            .find(|c| c != "checkpoint" && c != "policy" && c != "." && !c.is_empty())
            .unwrap_or_else(|| spec.name()),
        _ => spec.name(),
    };
    Ok((name, spec))
}

fn run_tournament(
    entrants: &[String],
    games: usize,
    minutes: f32,
    seed: u64,
    out: &Path,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        entrants.len() >= 2,
        "a tournament needs at least two --entrant"
    );
    anyhow::ensure!(games > 0, "--games must be at least 1");
    let parsed = entrants
        .iter()
        .map(|e| entrant(e))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut names: Vec<String> = Vec::new();
    for (n, _) in &parsed {
        anyhow::ensure!(
            !names.contains(n),
            "two entrants are named {n}: name them NAME=SPEC"
        );
        names.push(n.clone());
    }
    let policies = parsed
        .iter()
        .map(|(n, s)| {
            anyhow::ensure!(
                !matches!(s, Spec::Remote(_)),
                "entrant {n}: remote entrants are not supported in tournaments (use eval match)"
            );
            s.policy().with_context(|| format!("entrant {n}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let pairs = tournament::schedule(names.len()).len();
    let bar = indicatif::ProgressBar::new(pairs as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} pairings {pos}/{len} [{bar:30}] {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let pairings = tournament::play(
        &policies,
        games,
        minutes,
        &WorldConfig::default(),
        seed,
        || bar.inc(1),
    )?;
    bar.finish_and_clear();
    let ratings = tournament::elo(names.len(), &tournament::outcomes(&pairings));
    let md = tournament::markdown(&names, &ratings, &pairings);
    print!("{md}");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join("tournament.md"), md.as_bytes())?;
    let mut csv = String::from("entrant,spec,elo,elo_sd\n");
    for (i, (n, s)) in parsed.iter().enumerate() {
        csv += &format!(
            "{n},{},{:.1},{:.1}\n",
            s.name(),
            ratings[i].elo,
            ratings[i].sd
        );
    }
    write_atomic(&out.join("ratings.csv"), csv.as_bytes())?;
    let m = tournament::matrix(names.len(), &pairings);
    let mut mcsv = format!("entrant,{}\n", names.join(","));
    for (i, row) in m.iter().enumerate() {
        let cells: Vec<String> = row
            .iter()
            .map(|c| {
                c.map(|s| format!("{:.4}", s.score_concede_rate))
                    .unwrap_or_default()
            })
            .collect();
        mcsv += &format!("{},{}\n", names[i], cells.join(","));
    }
    write_atomic(&out.join("matrix.csv"), mcsv.as_bytes())?;
    let json = serde_json::json!({
        "entrants": parsed.iter().map(|(n, s)| serde_json::json!({"name": n, "spec": s.name()})).collect::<Vec<_>>(),
        "games": games, "minutes": minutes, "seed": seed,
        "ratings": ratings, "pairings": pairings,
    });
    write_atomic(
        &out.join("tournament.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    tournament::heatmap(&out.join("matrix.png"), &names, &pairings)?;
    eprintln!("written to {}", out.display());
    Ok(())
}

fn run_aggregate(seeds: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    for d in seeds {
        anyhow::ensure!(d.is_dir(), "{}: no such results folder", d.display());
    }
    let figs = eval::aggregate::collect(seeds)?;
    anyhow::ensure!(
        !figs.is_empty(),
        "no curve.json or match.json under {}",
        seeds
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    std::fs::create_dir_all(out)?;
    let plots = eval::aggregate::write_bands(seeds, out)?;
    eval::seeds_page::write(&figs, seeds, &plots, out)?;
    eprintln!(
        "{} figures and {} curve plots over {} seeds: {}",
        figs.len(),
        plots.len(),
        seeds.len(),
        out.join("aggregate.md").display()
    );
    Ok(())
}

fn run_plot(runs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let mut labelled = Vec::new();
    for dir in runs {
        let rows = trainer::read_metrics(&dir.join("metrics.jsonl"))?;
        anyhow::ensure!(
            !rows.is_empty(),
            "{}: metrics.jsonl has no lines",
            dir.display()
        );
        let algo = trainer::load_checkpoint(dir)
            .ok()
            .and_then(|l| trainer::config_of(&l).ok())
            .map(|c| c.algo.name().to_string());
        let label = match algo {
            Some(a) => format!("{a} ({})", dir.display()),
            None => dir.display().to_string(),
        };
        labelled.push((label, rows));
    }
    let panels = trainer::metric_panels(&labelled);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for ext in ["png", "svg"] {
        trainer::plot_panels(
            &out.join(format!("total_reward.{ext}")),
            &panels[..1],
            "windows",
        )?;
        trainer::plot_panels(
            &out.join(format!("vs_opponent.{ext}")),
            &panels[1..],
            "windows",
        )?;
    }
    eprintln!(
        "written: {}/total_reward.{{png,svg}}, {}/vs_opponent.{{png,svg}}",
        out.display(),
        out.display()
    );
    Ok(())
}

fn run_curve(
    runs: &[String],
    opponent: &str,
    games: usize,
    minutes: f32,
    seed: u64,
    out: &Path,
) -> anyhow::Result<()> {
    anyhow::ensure!(games > 0, "--games must be at least 1");
    let opp = Spec::parse(opponent)?;
    anyhow::ensure!(
        !matches!(opp, Spec::Remote(_)),
        "--opponent {opponent}: a curve's opponent plays in this process (not remote)"
    );
    let policy = opp
        .policy()
        .with_context(|| format!("--opponent {opponent}"))?;
    let mut planned = Vec::new();
    for r in runs {
        // `[NAME=]RUN_DIR`, named as tournament entrants are
        let (name, dir) = match entrant(r)? {
            (name, Spec::Checkpoint(dir)) => (name, dir),
            (_, spec) => anyhow::bail!("{r}: a run directory, not {}", spec.name()),
        };
        let snaps = trainer::list_policies(&dir)?;
        anyhow::ensure!(
            !snaps.is_empty(),
            "{}: no policy snapshots (RUN/policies/<windows>/; set policy_every when training)",
            dir.display()
        );
        anyhow::ensure!(
            !planned.iter().any(|(n, _): &(String, _)| *n == name),
            "two runs are named {name}: name them NAME=RUN_DIR"
        );
        planned.push((name, snaps));
    }
    let plan = eval::curve::Plan {
        runs: planned,
        games,
        minutes,
        seed,
    };
    let cells: usize = plan.runs.iter().map(|r| r.1.len()).sum();
    let bar = indicatif::ProgressBar::new(cells as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} snapshots {pos}/{len} [{bar:30}] {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let curves = eval::curve::play(&plan, &policy, &WorldConfig::default(), out, || bar.inc(1))?;
    bar.finish_and_clear();
    let name = match &opp {
        Spec::Checkpoint(p) => entrant(&p.display().to_string())?.0,
        _ => opp.name(),
    };
    eval::curve::write(&curves, &name, out)?;
    print!("{}", std::fs::read_to_string(out.join("curve.md"))?);
    eprintln!("written to {}", out.display());
    Ok(())
}

fn run_replay(file: &Path, html: &Path, game: usize) -> anyhow::Result<()> {
    let replay = Replay::read(file)?;
    let page = replay.html(game)?;
    write_atomic(html, page.as_bytes())?;
    eprintln!(
        "{}: game {game} of {}, {} frames",
        html.display(),
        replay.games.len(),
        replay.games[game].len()
    );
    Ok(())
}
