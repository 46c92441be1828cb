//! A run's metrics: the sums since the last line, the `metrics.jsonl` lines, and the plots
//! read back from them (docs/metrics.md).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use soccer_world::N_ROLES;

use crate::error::IoContext;
use crate::learners::value_decomposition::UpdateStats;
use crate::running::plot::{plot_panels, Series};
use crate::running::runner::Run;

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

impl Run {
    pub(super) fn record_update(&mut self, s: &UpdateStats) {
        let r = &mut self.st.recent;
        r.updates += 1;
        r.team_loss += s.team_loss as f64;
        for k in 0..N_ROLES {
            r.role_loss[k] += s.role_loss[k] as f64;
        }
        r.q_mean += s.q_mean as f64;
        r.grad_norm += s.grad_norm as f64;
    }

    pub(super) fn log_line(&mut self) -> crate::Result<()> {
        let r = std::mem::take(&mut self.st.recent);
        let w = r.windows.max(1) as f64;
        let u = r.updates.max(1) as f64;
        let mut m = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            m.insert(k.into(), v);
        };
        put("episode", self.st.windows.into());
        put("decisions", self.st.decisions.into());
        put("frames", self.st.frames.into());
        put("updates", self.learner.updates().into());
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
        put(
            "charts/epsilon",
            (self.st.config.explore.at(self.st.decisions) as f64).into(),
        );
        if let Some(s) = self.st.last_eval.as_ref().filter(|_| !self.st.eval_logged) {
            put("charts/score", s.score_mean.into());
            put("charts/concede", s.concede_mean.into());
            put("charts/score_concede_rate", s.score_concede_rate.into());
            put("charts/eval_games", (s.games as u64).into());
            // the paper's figure: the best 10 consecutive evaluation games so far, each run of
            // 10 inside one evaluation round (one policy), and the pooled form beside it
            use crate::running::evaluate::{max_consecutive_rate, RateForm};
            let round = self.st.config.eval.games.max(1);
            for (key, form) in [
                ("charts/max_score_concede_rate_10", RateForm::MeanOfGames),
                ("charts/max_pooled_score_concede_rate_10", RateForm::Pooled),
            ] {
                if let Some(best) = max_consecutive_rate(self.st.eval_games.chunks(round), 10, form)
                {
                    put(key, best.into());
                }
            }
        }
        self.st.eval_logged = true;
        put("perf/env_frames_per_s", self.frames_per_s().into());
        let el = self.started.elapsed().as_secs_f64().max(1e-9);
        put(
            "perf/updates_per_s",
            ((self.learner.updates() - self.updates_at_start) as f64 / el).into(),
        );
        let line = serde_json::to_string(&m)?;
        let path = self.dir.join("metrics.jsonl");
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .io("opening", &path)?;
        writeln!(f, "{line}").io("appending to", &path)?;
        f.sync_data().io("syncing", &path)?;
        self.st.metrics_lines += 1;
        Ok(())
    }

    /// metrics.png (and .svg) of this run's curves.
    pub fn plot(&self) -> crate::Result<()> {
        let rows = read_metrics(&self.dir.join("metrics.jsonl"))?;
        let label = self.st.config.algo.name().to_string();
        let panels = metric_panels(&[(label, rows)]);
        plot_panels(&self.dir.join("metrics.png"), &panels, "windows")?;
        plot_panels(&self.dir.join("metrics.svg"), &panels, "windows")
    }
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
