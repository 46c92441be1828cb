//! The paper's claims against the seeds (docs/replication.md, claims): each claim is a
//! comparison of two figures of [`crate::aggregate`] (TSHCT's against a baseline's) or of one
//! figure against an even match (a score-concede rate of 0.5), judged on the 95% intervals of
//! the mean over the seeds: supported when the intervals do not overlap in the claim's
//! direction, against it when they do not overlap the other way, and not told apart otherwise.

use serde::Serialize;

use crate::aggregate::Figure;

/// The final teams the paper's curves and Table 1 play against.
const BASELINES: [&str; 3] = ["qmix", "vdn", "coma"];

/// How the seeds answer one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Supported,
    NotToldApart,
    TheOtherWay,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Supported => "supported",
            Verdict::NotToldApart => "not told apart",
            Verdict::TheOtherWay => "the other way",
        }
    }
}

/// What a figure is compared with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Against {
    /// Another figure (the claim: ours is higher).
    Figure(Figure),
    /// A value (the claim: ours is higher, or with `below` lower).
    Value { value: f64, below: bool },
}

/// One of the paper's claims and how the seeds answer it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// The claim's group: `reward`, `max rate`, `Table 1`, `Table 2`.
    pub group: &'static str,
    pub claim: String,
    pub ours: Figure,
    pub against: Against,
    pub verdict: Verdict,
}

/// The verdict on "`a` is higher than `b`" from two intervals `[lo, hi]`.
pub fn higher(a: (f64, f64), b: (f64, f64)) -> Verdict {
    if a.0 > b.1 {
        Verdict::Supported
    } else if a.1 < b.0 {
        Verdict::TheOtherWay
    } else {
        Verdict::NotToldApart
    }
}

/// Every claim of the paper that `figs` hold both sides of: TSHCT (DRQN) ahead of QMIX, VDN
/// and COMA on the best reward per decision and on the best score-concede rate against each
/// final team (Figures 5–10); TSHCT at half and full budget beating each final team (Table 1);
/// TSHCT-Dueling beating TSHCT-DRQN (Table 2).
pub fn claims(figs: &[Figure]) -> Vec<Claim> {
    let find = |name: &str| figs.iter().find(|f| f.name == name).cloned();
    let mut out = Vec::new();
    for (group, label) in [
        ("reward", "best reward per decision"),
        ("max rate", "best rate"),
    ] {
        for opp in BASELINES {
            for other in BASELINES {
                let (Some(ours), Some(theirs)) = (
                    find(&format!("curve vs {opp}, {label}: tshct")),
                    find(&format!("curve vs {opp}, {label}: {other}")),
                ) else {
                    continue;
                };
                out.push(Claim {
                    group,
                    claim: format!(
                        "against the final {opp} team, TSHCT's {label} is above {other}'s"
                    ),
                    verdict: higher((ours.lo, ours.hi), (theirs.lo, theirs.hi)),
                    ours,
                    against: Against::Figure(theirs),
                });
            }
        }
    }
    let even = |group, claim: String, name: &str, below: bool, out: &mut Vec<Claim>| {
        if let Some(ours) = find(name) {
            let v = if below {
                higher((0.5, 0.5), (ours.lo, ours.hi))
            } else {
                higher((ours.lo, ours.hi), (0.5, 0.5))
            };
            out.push(Claim {
                group,
                claim,
                verdict: v,
                ours,
                against: Against::Value { value: 0.5, below },
            });
        }
    };
    for budget in ["half", "full"] {
        for opp in BASELINES {
            even(
                "Table 1",
                format!("TSHCT at {budget} budget beats the final {opp} team (rate above 0.5)"),
                &format!("table1/tshct_{budget}_vs_{opp}: rate"),
                false,
                &mut out,
            );
        }
    }
    for (pairing, claim, below) in [
        (
            "dueling_half_vs_drqn_half",
            "TSHCT-Dueling beats TSHCT-DRQN, both at half budget (rate above 0.5)",
            false,
        ),
        (
            "dueling_half_vs_drqn_full",
            "TSHCT-Dueling at half budget beats TSHCT-DRQN at full (rate above 0.5)",
            false,
        ),
        (
            "drqn_half_vs_dueling_half",
            "TSHCT-DRQN loses to TSHCT-Dueling, both at half budget (rate below 0.5)",
            true,
        ),
    ] {
        even(
            "Table 2",
            claim.to_string(),
            &format!("table2/{pairing}: rate"),
            below,
            &mut out,
        );
    }
    out
}

/// The claims as a markdown table.
pub fn markdown(claims: &[Claim]) -> String {
    let iv = |f: &Figure| format!("{:.3} [{:.3}, {:.3}]", f.mean, f.lo, f.hi);
    let mut md = String::from(
        "| group | the paper's claim | TSHCT | against | our seeds |\n|---|---|---|---|---|\n",
    );
    for c in claims {
        let against = match &c.against {
            Against::Figure(f) => iv(f),
            Against::Value { value, .. } => format!("{value:.1}"),
        };
        md += &format!(
            "| {} | {} | {} | {} | {} |\n",
            c.group,
            c.claim,
            iv(&c.ours),
            against,
            c.verdict.text()
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig(name: &str, lo: f64, hi: f64) -> Figure {
        Figure {
            name: name.into(),
            values: vec![],
            mean: (lo + hi) / 2.0,
            lo,
            hi,
            iqm: (lo + hi) / 2.0,
        }
    }

    #[test]
    fn intervals_decide_the_verdict() {
        assert_eq!(higher((0.6, 0.7), (0.4, 0.55)), Verdict::Supported);
        assert_eq!(higher((0.6, 0.7), (0.65, 0.8)), Verdict::NotToldApart);
        assert_eq!(higher((0.3, 0.4), (0.45, 0.8)), Verdict::TheOtherWay);
    }

    #[test]
    fn each_claim_is_judged_from_its_figures() {
        let figs = vec![
            fig("curve vs qmix, best rate: tshct", 0.6, 0.7),
            fig("curve vs qmix, best rate: vdn", 0.4, 0.5),
            fig("curve vs qmix, best rate: coma", 0.65, 0.9),
            fig("table1/tshct_full_vs_vdn: rate", 0.3, 0.45),
            fig("table2/drqn_half_vs_dueling_half: rate", 0.2, 0.4),
        ];
        let c = claims(&figs);
        let verdict = |needle: &str| {
            c.iter()
                .find(|c| c.claim.contains(needle))
                .map(|c| c.verdict)
        };
        // one row a baseline the figures hold: vdn below, coma overlapping, no qmix row
        assert_eq!(c.iter().filter(|c| c.group == "max rate").count(), 2);
        assert_eq!(verdict("above vdn's"), Some(Verdict::Supported));
        assert_eq!(verdict("above coma's"), Some(Verdict::NotToldApart));
        assert_eq!(
            verdict("full budget beats the final vdn"),
            Some(Verdict::TheOtherWay)
        );
        assert_eq!(verdict("TSHCT-DRQN loses"), Some(Verdict::Supported));
        // a figure no seed holds makes no row
        assert_eq!(verdict("reward"), None);
        let md = markdown(&c);
        assert_eq!(md.lines().count(), 2 + c.len());
        assert!(md.contains("| Table 1 |") && md.contains("the other way"));
    }
}
