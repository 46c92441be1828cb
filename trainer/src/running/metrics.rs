//! A run's metrics: the sums since the last line, the `metrics.jsonl` lines, and the plots
//! read back from them (docs/metrics.md).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use soccer_world::N_ROLES;

use crate::error::IoContext;
use crate::learners::value_decomposition::UpdateStats;
use crate::running::evaluate::{max_consecutive_rate, RateForm, Summary};
use crate::running::plot::{plot_panels, Series};

/// Sums since the last metrics line.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(super) struct Recent {
    pub(super) windows: u64,
    pub(super) total: f64,
    pub(super) team: f64,
    pub(super) role: [f64; N_ROLES],
    pub(super) decisions: u64,
    pub(super) updates: u64,
    pub(super) team_loss: f64,
    pub(super) role_loss: [f64; N_ROLES],
    pub(super) q_mean: f64,
    pub(super) grad_norm: f64,
}

impl Recent {
    /// Adds one update's losses to the sums.
    pub(super) fn add_update(&mut self, s: &UpdateStats) {
        self.updates += 1;
        self.team_loss += s.team_loss as f64;
        for k in 0..N_ROLES {
            self.role_loss[k] += s.role_loss[k] as f64;
        }
        self.q_mean += s.q_mean as f64;
        self.grad_norm += s.grad_norm as f64;
    }

    /// The metrics line of these sums, at the run's point `at`.
    pub(super) fn line(&self, at: &LinePoint) -> serde_json::Map<String, serde_json::Value> {
        let r = self;
        let w = r.windows.max(1) as f64;
        let u = r.updates.max(1) as f64;
        let mut m = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            m.insert(k.into(), v);
        };
        put("episode", at.windows.into());
        put("decisions", at.decisions.into());
        put("frames", at.frames.into());
        put("updates", at.updates.into());
        if r.windows > 0 {
            put("charts/total_reward", (r.total / w).into());
            put("charts/team_reward", (r.team / w).into());
            for (k, name) in ["gk", "d12", "f12"].iter().enumerate() {
                put(
                    &format!("charts/role_reward_{name}"),
                    (r.role[k] / w).into(),
                );
            }
            put("charts/window_len", (r.decisions as f64 / w).into());
        }
        if r.updates > 0 {
            for (k, name) in ["gk", "d12", "f12"].iter().enumerate() {
                put(
                    &format!("losses/role_td_{name}"),
                    (r.role_loss[k] / u).into(),
                );
            }
            put("losses/team_td", (r.team_loss / u).into());
            put("losses/q_mean", (r.q_mean / u).into());
            put("losses/grad_norm", (r.grad_norm / u).into());
        }
        put("charts/epsilon", (at.epsilon as f64).into());
        if let Some(e) = &at.eval {
            let s = e.last;
            put("charts/score", s.score_mean.into());
            put("charts/concede", s.concede_mean.into());
            put("charts/score_concede_rate", s.score_concede_rate.into());
            put("charts/eval_games", (s.games as u64).into());
            // the paper's figure: the best 10 consecutive evaluation games so far, each run of
            // 10 inside one evaluation round (one policy), and the pooled form beside it
            let round = e.round.max(1);
            for (key, form) in [
                ("charts/max_score_concede_rate_10", RateForm::MeanOfGames),
                ("charts/max_pooled_score_concede_rate_10", RateForm::Pooled),
            ] {
                if let Some(best) = max_consecutive_rate(e.games.chunks(round), 10, form) {
                    put(key, best.into());
                }
            }
        }
        put("perf/env_frames_per_s", at.frames_per_s.into());
        put("perf/updates_per_s", at.updates_per_s.into());
        m
    }
}

/// Where a run is when it writes a metrics line.
pub(super) struct LinePoint<'a> {
    pub(super) windows: u64,
    pub(super) decisions: u64,
    pub(super) frames: u64,
    pub(super) updates: u64,
    pub(super) epsilon: f32,
    /// The last evaluation, when no line has reported it yet.
    pub(super) eval: Option<EvalPoint<'a>>,
    pub(super) frames_per_s: f64,
    pub(super) updates_per_s: f64,
}

/// The evaluation a metrics line reports.
pub(super) struct EvalPoint<'a> {
    pub(super) last: &'a Summary,
    /// Every training-time evaluation game so far, in order.
    pub(super) games: &'a [[u32; 2]],
    /// Games of one evaluation round.
    pub(super) round: usize,
}

/// Appends `line` to the metrics file `path` and syncs it.
pub(super) fn append_line(
    path: &Path,
    line: &serde_json::Map<String, serde_json::Value>,
) -> crate::Result<()> {
    let line = serde_json::to_string(line)?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .io("opening", path)?;
    writeln!(f, "{line}").io("appending to", path)?;
    f.sync_data().io("syncing", path)?;
    Ok(())
}

/// metrics.png (and .svg) in `dir` of the curves in its metrics.jsonl, labelled `label`.
pub fn plot_run(dir: &Path, label: &str) -> crate::Result<()> {
    let rows = read_metrics(&dir.join("metrics.jsonl"))?;
    let panels = metric_panels(&[(label.to_string(), rows)]);
    plot_panels(&dir.join("metrics.png"), &panels, "windows")?;
    plot_panels(&dir.join("metrics.svg"), &panels, "windows")
}

/// The metrics lines of a run.
pub fn read_metrics(path: &Path) -> crate::Result<Vec<serde_json::Map<String, serde_json::Value>>> {
    let text = std::fs::read_to_string(path).io("reading", path)?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l)
                .map_err(|e| crate::Error::corrupt(format!("{}: a line", path.display()), e))
        })
        .collect()
}

/// The paper's panels from labelled runs: total reward, and score / concede / score-concede
/// rate against the fixed opponent, vs training windows.
pub fn metric_panels(
    runs: &[(String, Vec<serde_json::Map<String, serde_json::Value>>)],
) -> Vec<(String, String, Vec<Series>)> {
    let series = |key: &str| -> Vec<Series> {
        runs.iter()
            .map(|(label, rows)| Series {
                label: label.clone(),
                points: rows
                    .iter()
                    .filter_map(|r| Some((r.get("episode")?.as_f64()?, r.get(key)?.as_f64()?)))
                    .collect(),
                band: Vec::new(),
            })
            .collect()
    };
    vec![
        (
            "total reward per window".into(),
            "total reward".into(),
            series("charts/total_reward"),
        ),
        (
            "score vs scripted".into(),
            "goals per game".into(),
            series("charts/score"),
        ),
        (
            "concede vs scripted".into(),
            "goals per game".into(),
            series("charts/concede"),
        ),
        (
            "score-concede rate".into(),
            "rate".into(),
            series("charts/score_concede_rate"),
        ),
    ]
}
