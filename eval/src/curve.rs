//! `eval curve`: every kept policy snapshot of every run against one fixed opponent, the
//! paper's curves against training windows (docs/metrics.md, curves). Each (run, snapshot) is
//! its own result file under `OUT/cells/`, written atomically when its games are done, so a
//! rerun plays only what is missing.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use soccer_world::{derive_seed, WorldConfig};
use trainer::{
    max_consecutive_rate, play_games_rewards, plot_panels, write_atomic, IoContext, Policy,
    RateForm, Series, Summary,
};

/// The games of one snapshot against the opponent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub run: String,
    pub windows: u64,
    /// `[snapshot's goals, opponent's]` per game, in order.
    pub results: Vec<[u32; 2]>,
    /// The snapshot's mean total reward per decision, per game.
    pub reward_per_decision: Vec<f64>,
}

/// One run's curve and its headline figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunCurve {
    pub run: String,
    pub cells: Vec<Cell>,
    /// The paper's figure: the best mean of the games' score-concede rates over 10 consecutive
    /// games of one snapshot (docs/metrics.md).
    pub max_score_concede_rate_10: Option<f64>,
    /// The same with the goals of the 10 games pooled.
    pub max_pooled_score_concede_rate_10: Option<f64>,
}

/// What to play: labelled runs, each with its snapshots (windows, directory).
pub struct Plan {
    pub runs: Vec<(String, Vec<(u64, PathBuf)>)>,
    pub games: usize,
    pub minutes: f32,
    pub seed: u64,
}

fn cell_path(out: &Path, run: &str, windows: u64) -> PathBuf {
    out.join("cells").join(format!("{run}__{windows:08}.json"))
}

/// Plays every missing cell (in parallel over the cores; `done` after each) and returns every
/// run's curve, old cells and new.
pub fn play(
    plan: &Plan,
    opponent: &Policy,
    world: &WorldConfig,
    out: &Path,
    done: impl Fn() + Sync,
) -> crate::Result<Vec<RunCurve>> {
    std::fs::create_dir_all(out.join("cells")).io("creating", out.join("cells"))?;
    let jobs: Vec<(usize, &str, u64, &PathBuf)> = plan
        .runs
        .iter()
        .enumerate()
        .flat_map(|(r, (name, snaps))| snaps.iter().map(move |(w, p)| (r, name.as_str(), *w, p)))
        .collect();
    jobs.par_iter()
        .try_for_each(|&(r, name, windows, dir)| -> crate::Result<()> {
            let path = cell_path(out, name, windows);
            if read_cell(&path).is_some() {
                done();
                return Ok(());
            }
            let me = Policy::Agents(Box::new(crate::load_agents(dir)?));
            // the same seeds for every snapshot of a run: the curve moves with the policy alone
            let (results, reward_per_decision) = play_games_rewards(
                &me,
                opponent,
                plan.games,
                plan.minutes,
                world,
                derive_seed(plan.seed, r as u64),
            )?;
            let cell = Cell {
                run: name.to_string(),
                windows,
                results,
                reward_per_decision,
            };
            write_atomic(&path, serde_json::to_string(&cell)?.as_bytes())?;
            done();
            Ok(())
        })?;
    plan.runs
        .iter()
        .map(|(name, snaps)| {
            let cells = snaps
                .iter()
                .map(|(w, _)| {
                    let p = cell_path(out, name, *w);
                    read_cell(&p).ok_or_else(|| crate::Error::Corrupt {
                        what: p.display().to_string(),
                        reason: "unreadable".into(),
                    })
                })
                .collect::<crate::Result<Vec<_>>>()?;
            let rounds = || cells.iter().map(|c| &c.results[..]);
            Ok(RunCurve {
                run: name.clone(),
                max_score_concede_rate_10: max_consecutive_rate(
                    rounds(),
                    10,
                    RateForm::MeanOfGames,
                ),
                max_pooled_score_concede_rate_10: max_consecutive_rate(
                    rounds(),
                    10,
                    RateForm::Pooled,
                ),
                cells,
            })
        })
        .collect()
}

fn read_cell(path: &Path) -> Option<Cell> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// curve.csv (a row a snapshot), curve.json, curve.md (each run's best 10 consecutive games)
/// and curve.{png,svg}: reward per decision, score, concede and score-concede rate against
/// training windows, the runs overlaid.
pub fn write(curves: &[RunCurve], opponent: &str, out: &Path) -> crate::Result<()> {
    let mut csv = String::from(
        "run,windows,games,score_mean,concede_mean,score_concede_rate,win_rate,reward_per_decision\n",
    );
    for c in curves {
        for cell in &c.cells {
            let s = Summary::of(&cell.results);
            csv += &format!(
                "{},{},{},{:.4},{:.4},{:.4},{:.4},{:.5}\n",
                c.run,
                cell.windows,
                s.games,
                s.score_mean,
                s.concede_mean,
                s.score_concede_rate,
                s.win_rate,
                mean(&cell.reward_per_decision)
            );
        }
    }
    write_atomic(&out.join("curve.csv"), csv.as_bytes())?;
    let json = serde_json::json!({ "opponent": opponent, "runs": curves });
    write_atomic(
        &out.join("curve.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    let mut md = format!(
        "Against {opponent}: over each run's snapshots, the best mean of the games' score-concede rates over 10 consecutive games of one snapshot (the paper's figure), and the same with the 10 games' goals pooled.\n\n| run | snapshots | max score-concede rate (10 games) | pooled |\n|---|---|---|---|\n"
    );
    for c in curves {
        let f = |r: Option<f64>| r.map(|r| format!("{r:.3}")).unwrap_or_else(|| "—".into());
        md += &format!(
            "| {} | {} | {} | {} |\n",
            c.run,
            c.cells.len(),
            f(c.max_score_concede_rate_10),
            f(c.max_pooled_score_concede_rate_10)
        );
    }
    write_atomic(&out.join("curve.md"), md.as_bytes())?;
    let series = |f: &dyn Fn(&Cell) -> f64| -> Vec<Series> {
        curves
            .iter()
            .map(|c| Series {
                label: c.run.clone(),
                points: c.cells.iter().map(|x| (x.windows as f64, f(x))).collect(),
                band: Vec::new(),
            })
            .collect()
    };
    let panels = vec![
        (
            "total reward per decision".to_string(),
            "reward".to_string(),
            series(&|c| mean(&c.reward_per_decision)),
        ),
        (
            format!("score vs {opponent}"),
            "goals per game".into(),
            series(&|c| Summary::of(&c.results).score_mean),
        ),
        (
            format!("concede vs {opponent}"),
            "goals per game".into(),
            series(&|c| Summary::of(&c.results).concede_mean),
        ),
        (
            format!("score-concede rate vs {opponent}"),
            "rate".into(),
            series(&|c| Summary::of(&c.results).score_concede_rate),
        ),
    ];
    for ext in ["png", "svg"] {
        plot_panels(
            &out.join(format!("curve.{ext}")),
            &panels,
            "training windows",
        )?;
    }
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use soccer_world::BuiltIn;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use trainer::{AgentKind, AgentSet, NetConfig};

    /// Two snapshots against the idle team: a cell a snapshot, the best 10 consecutive games
    /// over both in order; a deleted cell is played again and comes out the same (the
    /// seeds do not depend on what was already there), the others are read back.
    #[test]
    fn curve_cells_are_played_once_and_resumed() {
        let dir = std::env::temp_dir().join(format!("curve_test_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let net = NetConfig {
            hidden: 8,
            rnn: 4,
            head: 4,
            ..NetConfig::default()
        };
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let run = dir.join("run");
        for w in [100, 200] {
            let a = AgentSet::new(AgentKind::Drqn, &net, &mut rng);
            trainer::save_policy(&trainer::policy_dir(&run, w), "vdn", w, &net, &a).expect("saved");
        }
        let plan = Plan {
            runs: vec![("a".into(), trainer::list_policies(&run).expect("lists"))],
            games: 5,
            minutes: 0.1,
            seed: 3,
        };
        let out = dir.join("out");
        let opp = Policy::BuiltIn(BuiltIn::Idle);
        let world = WorldConfig::default();
        let played = AtomicUsize::new(0);
        let first = play(&plan, &opp, &world, &out, || {
            played.fetch_add(1, Ordering::SeqCst);
        })
        .expect("plays");
        assert_eq!(played.load(Ordering::SeqCst), 2);
        let c = &first[0];
        assert_eq!(
            c.cells.iter().map(|x| x.windows).collect::<Vec<_>>(),
            vec![100, 200]
        );
        assert!(c
            .cells
            .iter()
            .all(|x| x.results.len() == 5 && x.reward_per_decision.len() == 5));
        // 5 games a snapshot: no run of 10 lies inside one
        assert_eq!(c.max_score_concede_rate_10, None);
        let rounds = c.cells.iter().map(|x| &x.results[..]);
        assert_eq!(
            c.max_pooled_score_concede_rate_10,
            max_consecutive_rate(rounds, 10, RateForm::Pooled)
        );
        let cell = cell_path(&out, "a", 200);
        let before = std::fs::read(&cell).expect("cell");
        std::fs::remove_file(&cell).expect("removed");
        let again = play(&plan, &opp, &world, &out, || {}).expect("plays");
        assert_eq!(again, first);
        assert_eq!(std::fs::read(&cell).expect("cell"), before);
        write(&again, "idle", &out).expect("writes");
        let csv = std::fs::read_to_string(out.join("curve.csv")).expect("csv");
        assert_eq!(csv.lines().count(), 3, "{csv}");
        assert!(out.join("curve.png").exists() && out.join("curve.svg").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
