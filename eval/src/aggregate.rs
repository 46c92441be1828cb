//! Results across seeds (docs/replication.md, seeds and spread): every seed's results folder as
//! `scripts/replicate.sh` writes it (`curves/vs_<opponent>/curve.json`, `tables/**/match.json`)
//! is read, and each headline figure is reported over the seeds as their mean with a 95%
//! percentile-bootstrap interval of the mean, and the interquartile mean (rliable's IQM: the
//! mean of the middle half; with fewer than four seeds nothing is trimmed, so it is the mean).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use trainer::{plot_panels, read_metrics, Series, Summary};

/// Bootstrap resamples of the seeds' values.
pub const RESAMPLES: usize = 10_000;

/// One figure over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figure {
    /// What it is, e.g. `curve vs qmix: tshct` or `table1/tshct_full_vs_qmix: rate`.
    pub name: String,
    /// (seed folder, value), in the order the folders were given.
    pub values: Vec<(String, f64)>,
    pub mean: f64,
    /// 95% bootstrap interval of the mean.
    pub lo: f64,
    pub hi: f64,
    pub iqm: f64,
}

/// The interquartile mean: the mean of `v` without its lowest and highest quarter
/// (`floor(n / 4)` values at each end).
pub fn iqm(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = s.len() / 4;
    let mid = &s[k..s.len() - k];
    mid.iter().sum::<f64>() / mid.len().max(1) as f64
}

/// The 2.5th and 97.5th percentiles of the mean of `v` resampled with replacement
/// `resamples` times from `seed`.
pub fn bootstrap_ci(v: &[f64], resamples: usize, seed: u64) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples.max(1))
        .map(|_| {
            (0..v.len())
                .map(|_| v[rng.random_range(0..v.len())])
                .sum::<f64>()
                / v.len() as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| means[((q * (means.len() - 1) as f64).round() as usize).min(means.len() - 1)];
    (at(0.025), at(0.975))
}

impl Figure {
    fn of(name: String, values: Vec<(String, f64)>) -> Figure {
        let v: Vec<f64> = values.iter().map(|(_, x)| *x).collect();
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let (lo, hi) = bootstrap_ci(&v, RESAMPLES, 0);
        Figure {
            name,
            values,
            mean,
            lo,
            hi,
            iqm: iqm(&v),
        }
    }
}

fn read_json(path: &Path) -> crate::Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::Error::Corrupt {
        what: path.display().to_string(),
        reason: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| crate::Error::Corrupt {
        what: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Every `match.json` under `dir`, as paths relative to it (sorted).
fn matches_under(dir: &Path, rel: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir.join(rel)) else {
        return;
    };
    let mut names: Vec<_> = entries.flatten().map(|e| e.file_name()).collect();
    names.sort();
    for n in names {
        let r = rel.join(&n);
        let p = dir.join(&r);
        if p.is_dir() {
            matches_under(dir, &r, out);
        } else if n == "match.json" {
            out.push(r);
        }
    }
}

/// The headline figures of every seed folder: each run's best rate against each opponent
/// over its snapshots (the paper's form, and the pooled one), and every match's score-concede
/// rate, win rate, score and concede. A figure missing from a seed is left out of that seed.
pub fn collect(seed_dirs: &[PathBuf]) -> crate::Result<Vec<Figure>> {
    let mut by_name: BTreeMap<String, (usize, Vec<(String, f64)>)> = BTreeMap::new();
    let mut put = |name: String, seed: &str, v: f64| {
        let n = by_name.len();
        by_name
            .entry(name)
            .or_insert_with(|| (n, Vec::new()))
            .1
            .push((seed.to_string(), v));
    };
    for dir in seed_dirs {
        let seed = dir
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| dir.display().to_string());
        let curves = dir.join("curves");
        let mut opps: Vec<_> = std::fs::read_dir(&curves)
            .map(|r| r.flatten().map(|e| e.file_name()).collect())
            .unwrap_or_default();
        opps.sort();
        for o in opps {
            let f = curves.join(&o).join("curve.json");
            if !f.exists() {
                continue;
            }
            let j = read_json(&f)?;
            let opp = o.to_string_lossy().trim_start_matches("vs_").to_string();
            for r in j["runs"].as_array().into_iter().flatten() {
                let run = r["run"].as_str().unwrap_or("?");
                for (key, label) in [
                    ("max_score_concede_rate_10", "best rate"),
                    ("max_pooled_score_concede_rate_10", "best pooled rate"),
                ] {
                    if let Some(v) = r[key].as_f64() {
                        put(format!("curve vs {opp}, {label}: {run}"), &seed, v);
                    }
                }
                // the paper's reward figure: the best snapshot's mean total reward per decision
                let best = r["cells"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|c| {
                        let v: Vec<f64> =
                            serde_json::from_value(c["reward_per_decision"].clone()).ok()?;
                        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                    })
                    .reduce(f64::max);
                if let Some(v) = best {
                    put(
                        format!("curve vs {opp}, best reward per decision: {run}"),
                        &seed,
                        v,
                    );
                }
            }
        }
        let tables = dir.join("tables");
        let mut found = Vec::new();
        matches_under(&tables, Path::new(""), &mut found);
        for rel in found {
            let j = read_json(&tables.join(&rel))?;
            let key = rel
                .parent()
                .map(|p| p.display().to_string())
                .unwrap_or_default();
            let s = &j["summary"];
            for (field, label) in [
                ("score_concede_rate", "rate"),
                ("win_rate", "win rate"),
                ("score_mean", "score"),
                ("concede_mean", "concede"),
            ] {
                if let Some(v) = s[field].as_f64() {
                    put(format!("{key}: {label}"), &seed, v);
                }
            }
        }
    }
    let mut figs: Vec<(usize, Figure)> = by_name
        .into_iter()
        .map(|(name, (order, values))| (order, Figure::of(name, values)))
        .collect();
    figs.sort_by_key(|(o, _)| *o);
    Ok(figs.into_iter().map(|(_, f)| f).collect())
}

/// Resamples for the bands of the curves (each point's interval over the seeds).
pub const BAND_RESAMPLES: usize = 2_000;

/// One run's curve over the seeds: the seeds' points grouped by where they fall (a snapshot or
/// log row lands a few windows apart from seed to seed, as windows end early at goals: points
/// closer than 0.5% of the curve's span are one point, at their mean x), and at each the
/// seeds' mean and its 95% bootstrap interval as the band. `by_seed` holds one (x, y) list per
/// seed.
pub fn band_series(label: &str, by_seed: &[Vec<(f64, f64)>]) -> Series {
    let mut pts: Vec<(f64, f64)> = by_seed
        .iter()
        .flatten()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let span = pts.last().map_or(0.0, |p| p.0) - pts.first().map_or(0.0, |p| p.0);
    let near = 0.005 * span;
    let mut groups: Vec<Vec<(f64, f64)>> = Vec::new();
    for p in pts {
        match groups.last_mut() {
            Some(g) if p.0 - g[0].0 <= near => g.push(p),
            _ => groups.push(vec![p]),
        }
    }
    let mut s = Series {
        label: format!("{label} ({} seeds)", by_seed.len()),
        ..Series::default()
    };
    for g in groups {
        let n = g.len() as f64;
        let x = g.iter().map(|p| p.0).sum::<f64>() / n;
        let v: Vec<f64> = g.iter().map(|p| p.1).collect();
        let (lo, hi) = bootstrap_ci(&v, BAND_RESAMPLES, 0);
        s.points.push((x, v.iter().sum::<f64>() / n));
        s.band.push((x, lo, hi));
    }
    s
}

/// Folder names under `dir` (sorted), or none.
fn subdirs(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .filter(|e| e.path().is_dir())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The curves with their bands over the seeds: for each opponent of `curves/`, every run's
/// score-concede rate and reward per decision at each snapshot (`curves_vs_<opp>.png/.svg`),
/// and every run's training curve of total reward per window from its `metrics.jsonl`
/// (`training.png/.svg`). Returns the files written.
pub fn write_bands(seed_dirs: &[PathBuf], out: &Path) -> crate::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let mut opps: Vec<String> = seed_dirs
        .iter()
        .flat_map(|d| subdirs(&d.join("curves")))
        .collect();
    opps.sort();
    opps.dedup();
    for o in opps {
        let opp = o.trim_start_matches("vs_").to_string();
        // run -> per seed: (windows, rate) and (windows, reward per decision)
        let mut rate: BTreeMap<String, Vec<Vec<(f64, f64)>>> = BTreeMap::new();
        let mut reward: BTreeMap<String, Vec<Vec<(f64, f64)>>> = BTreeMap::new();
        for d in seed_dirs {
            let f = d.join("curves").join(&o).join("curve.json");
            if !f.exists() {
                continue;
            }
            let j = read_json(&f)?;
            for r in j["runs"].as_array().into_iter().flatten() {
                let run = r["run"].as_str().unwrap_or("?").to_string();
                let (mut rs, mut ws) = (Vec::new(), Vec::new());
                for c in r["cells"].as_array().into_iter().flatten() {
                    let x = c["windows"].as_f64().unwrap_or(f64::NAN);
                    let results: Vec<[u32; 2]> =
                        serde_json::from_value(c["results"].clone()).unwrap_or_default();
                    if !results.is_empty() {
                        rs.push((x, Summary::of(&results).score_concede_rate));
                    }
                    let rpd: Vec<f64> = serde_json::from_value(c["reward_per_decision"].clone())
                        .unwrap_or_default();
                    if !rpd.is_empty() {
                        ws.push((x, rpd.iter().sum::<f64>() / rpd.len() as f64));
                    }
                }
                rate.entry(run.clone()).or_default().push(rs);
                reward.entry(run).or_default().push(ws);
            }
        }
        let bands = |m: &BTreeMap<String, Vec<Vec<(f64, f64)>>>| -> Vec<Series> {
            m.iter()
                .map(|(run, seeds)| band_series(run, seeds))
                .collect()
        };
        let panels = vec![
            (
                format!("score-concede rate vs {opp}"),
                "rate (mean, 95% interval)".to_string(),
                bands(&rate),
            ),
            (
                format!("reward per decision vs {opp}"),
                "reward (mean, 95% interval)".to_string(),
                bands(&reward),
            ),
        ];
        for ext in ["png", "svg"] {
            let p = out.join(format!("curves_vs_{opp}.{ext}"));
            plot_panels(&p, &panels, "training windows")?;
            written.push(p);
        }
    }
    // training curves: every run folder of the seeds that holds metrics.jsonl
    let mut runs: BTreeMap<String, Vec<Vec<(f64, f64)>>> = BTreeMap::new();
    for d in seed_dirs {
        for run in subdirs(d) {
            let m = d.join(&run).join("metrics.jsonl");
            if !m.exists() {
                continue;
            }
            let rows = read_metrics(&m)?;
            let pts = rows
                .iter()
                .filter_map(|r| {
                    Some((
                        r.get("episode")?.as_f64()?,
                        r.get("charts/total_reward")?.as_f64()?,
                    ))
                })
                .collect();
            runs.entry(run).or_default().push(pts);
        }
    }
    if !runs.is_empty() {
        let series = runs
            .iter()
            .map(|(run, seeds)| band_series(run, seeds))
            .collect();
        let panels = vec![(
            "total reward per window (training)".to_string(),
            "reward (mean, 95% interval)".to_string(),
            series,
        )];
        for ext in ["png", "svg"] {
            let p = out.join(format!("training.{ext}"));
            plot_panels(&p, &panels, "training windows")?;
            written.push(p);
        }
    }
    Ok(written)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn iqm_trims_a_quarter_at_each_end() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0]), 2.0);
        // 8 values: the lowest and highest two go
        assert_eq!(iqm(&[100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -50.0]), 3.5);
    }

    #[test]
    fn bootstrap_interval_holds_the_mean_and_widens_with_spread() {
        let tight = [0.70, 0.71, 0.72];
        let wide = [0.4, 0.7, 1.0];
        let (a, b) = bootstrap_ci(&tight, RESAMPLES, 0);
        let (c, d) = bootstrap_ci(&wide, RESAMPLES, 0);
        assert!(a <= 0.71 && 0.71 <= b && c <= 0.7 && 0.7 <= d);
        assert!(d - c > 10.0 * (b - a), "[{a}, {b}] vs [{c}, {d}]");
        // within the data's range, and reproducible
        assert!(c >= 0.4 && d <= 1.0);
        assert_eq!(bootstrap_ci(&wide, RESAMPLES, 0), (c, d));
    }

    #[test]
    fn a_band_is_the_seeds_mean_and_its_interval_at_each_point() {
        let s = band_series(
            "tshct",
            &[
                vec![(100.0, 0.4), (200.0, 0.6)],
                vec![(100.0, 0.6), (200.0, 0.8)],
                // a seed whose snapshot came a window later is the same point
                vec![(100.25, 0.5)],
            ],
        );
        assert_eq!(s.label, "tshct (3 seeds)");
        assert_eq!(s.points.len(), 2);
        assert!((s.points[0].1 - 0.5).abs() < 1e-12 && (s.points[1].1 - 0.7).abs() < 1e-12);
        assert!((s.points[0].0 - (100.0 + 100.0 + 100.25) / 3.0).abs() < 1e-9);
        for (&(x, m), &(bx, lo, hi)) in s.points.iter().zip(&s.band) {
            assert_eq!(x, bx);
            assert!(lo <= m && m <= hi && lo < hi, "{lo} {m} {hi}");
        }
        assert!(s.band[0].1 >= 0.4 && s.band[0].2 <= 0.6);
    }

    /// Two seeds' results folders under `root` (rates 0.6 and 0.8 against QMIX's final team).
    pub(crate) fn two_seed_folders(root: &Path) -> Vec<PathBuf> {
        for (k, rate) in [(0, 0.6), (1, 0.8)] {
            let d = root.join(format!("seed{k}"));
            std::fs::create_dir_all(d.join("curves/vs_qmix")).unwrap();
            std::fs::create_dir_all(d.join("tables/table1/tshct_full_vs_qmix")).unwrap();
            std::fs::write(
            d.join("curves/vs_qmix/curve.json"),
            serde_json::json!({"opponent": "q", "runs": [{"run": "tshct", "cells": [], "max_score_concede_rate_10": rate, "max_pooled_score_concede_rate_10": null}]}).to_string(),
        )
        .unwrap();
            std::fs::write(
            d.join("tables/table1/tshct_full_vs_qmix/match.json"),
            serde_json::json!({"summary": {"score_concede_rate": rate, "win_rate": 1.0, "score_mean": 5.0, "concede_mean": 2.0}}).to_string(),
        )
        .unwrap();
        }
        vec![root.join("seed0"), root.join("seed1")]
    }

    #[test]
    fn figures_are_collected_across_seed_folders() {
        let root = std::env::temp_dir().join(format!("eval-aggregate-{}", std::process::id()));
        let dirs = two_seed_folders(&root);
        let figs = collect(&dirs).expect("collects");
        let curve = figs
            .iter()
            .find(|f| f.name == "curve vs qmix, best rate: tshct")
            .expect("curve figure");
        assert_eq!(
            curve.values,
            vec![("seed0".into(), 0.6), ("seed1".into(), 0.8)]
        );
        assert!((curve.mean - 0.7).abs() < 1e-12);
        assert!(figs
            .iter()
            .all(|f| f.name != "curve vs qmix, best pooled rate: tshct"));
        let rate = figs
            .iter()
            .find(|f| f.name == "table1/tshct_full_vs_qmix: rate")
            .expect("match figure");
        assert_eq!(rate.values.len(), 2);
        let _ = std::fs::remove_dir_all(&root);
    }
}
