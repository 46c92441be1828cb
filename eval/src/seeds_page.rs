//! The page over the seeds (docs/replication.md, seeds and spread): `aggregate.md` and
//! `aggregate.json` from the figures of [`crate::aggregate`] and the paper's claims judged on
//! them by [`crate::claims`]. Apart from both, so that the figures know nothing of the claims.

use std::path::{Path, PathBuf};

use trainer::write_atomic;

use crate::aggregate::{Figure, RESAMPLES};

/// `aggregate.md` (a row a figure: the seeds' values, mean [95% interval], IQM) and
/// `aggregate.json` into `out`.
/// `plots` (from [`write_bands`]) are shown at the end of the page.
pub fn write(
    figs: &[Figure],
    seed_dirs: &[PathBuf],
    plots: &[PathBuf],
    out: &Path,
) -> crate::Result<()> {
    std::fs::create_dir_all(out).map_err(|e| crate::Error::Corrupt {
        what: out.display().to_string(),
        reason: e.to_string(),
    })?;
    let mut md = format!(
        "Over {} seeds ({}): mean, 95% bootstrap interval of the mean ({RESAMPLES} resamples), interquartile mean.\n",
        seed_dirs.len(),
        seed_dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    md += "\n";
    md += &crate::claims::paper_tables(figs);
    md += "\nEvery figure:\n\n| figure | seeds | mean [95% interval] | IQM |\n|---|---|---|---|\n";
    for f in figs {
        let vals = f
            .values
            .iter()
            .map(|(s, v)| format!("{s} {v:.3}"))
            .collect::<Vec<_>>()
            .join(", ");
        md += &format!(
            "| {} | {} | {:.3} [{:.3}, {:.3}] | {:.3} |\n",
            f.name, vals, f.mean, f.lo, f.hi, f.iqm
        );
    }
    let claims = crate::claims::claims(figs);
    if !claims.is_empty() {
        md += "\nThe paper's claims, judged on the 95% intervals (supported: the intervals do not overlap in the claim's direction):\n\n";
        md += &crate::claims::markdown(&claims);
    }
    let pngs: Vec<String> = plots
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().to_string()))
        .collect();
    if !pngs.is_empty() {
        md += "\nCurves over the seeds: each line the seeds' mean, its band the 95% bootstrap interval of the mean at that point.\n\n";
        for n in pngs {
            md += &format!("![{n}]({n})\n");
        }
    }
    write_atomic(&out.join("aggregate.md"), md.as_bytes())?;
    let json = serde_json::json!({
        "seeds": seed_dirs, "resamples": RESAMPLES, "figures": figs, "claims": claims
    });
    write_atomic(
        &out.join("aggregate.json"),
        serde_json::to_string_pretty(&json)
            .map_err(|e| crate::Error::Corrupt {
                what: "aggregate.json".into(),
                reason: e.to_string(),
            })?
            .as_bytes(),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aggregate::{collect, tests::two_seed_folders, write_bands};

    #[test]
    fn the_page_shows_every_figure_the_claims_and_the_curves() {
        let root = std::env::temp_dir().join(format!("eval-seeds-page-{}", std::process::id()));
        let dirs = two_seed_folders(&root);
        let figs = collect(&dirs).expect("collects");
        std::fs::create_dir_all(root.join("agg")).unwrap();
        let plots = write_bands(&dirs, &root.join("agg")).expect("draws");
        write(&figs, &dirs, &plots, &root.join("agg")).expect("writes");
        // Table 1's claim from the two seeds' rates (0.6, 0.8)
        let md = std::fs::read_to_string(root.join("agg/aggregate.md")).unwrap();
        assert!(
            md.contains("| Table 1 | TSHCT at full budget beats the final qmix team"),
            "{md}"
        );
        assert!(plots.iter().any(|p| p.ends_with("curves_vs_qmix.png")));
        assert!(
            std::fs::metadata(root.join("agg/curves_vs_qmix.png"))
                .unwrap()
                .len()
                > 1000
        );
        let md = std::fs::read_to_string(root.join("agg/aggregate.md")).unwrap();
        assert!(md.contains("| table1/tshct_full_vs_qmix: rate | seed0 0.600, seed1 0.800 | 0.700"));
        assert!(md.contains("![curves_vs_qmix.png](curves_vs_qmix.png)"));
        let _ = std::fs::remove_dir_all(&root);
    }
}
