//! The paper's claims against the seeds (docs/replication.md, claims): each claim is a
//! comparison of two figures of [`crate::aggregate`] (TSHCT's against a baseline's) or of one
//! figure against an even match (a score-concede rate of 0.5), judged on the 95% intervals of
//! the mean over the seeds: supported when the intervals do not overlap in the claim's
//! direction, against it when they do not overlap the other way, and not told apart otherwise.
//! A figure from a single seed has no interval (its "interval" is the one value), so a claim
//! that rests on one is not judged.

use serde::Serialize;

use crate::aggregate::Figure;

/// The final teams the paper's curves and Table 1 play against.
const BASELINES: [&str; 3] = ["qmix", "vdn", "coma"];

/// The paper's Table 1: TSHCT's score-concede rate at half and full budget against each final
/// team (half: 45.6%, 48.1%, 68.4%; full: 53.5%, 63.9%, 71.8%).
const TABLE1: [(&str, &str, f64); 6] = [
    ("half", "qmix", 0.456),
    ("half", "vdn", 0.481),
    ("half", "coma", 0.684),
    ("full", "qmix", 0.535),
    ("full", "vdn", 0.639),
    ("full", "coma", 0.718),
];

/// The paper's Table 2: TSHCT-Dueling's rate against TSHCT-DRQN, (Dueling's budget, DRQN's).
const TABLE2: [(&str, &str, f64); 4] = [
    ("half", "half", 0.571),
    ("half", "full", 0.457),
    ("full", "half", 0.844),
    ("full", "full", 0.719),
];

/// The results folder of a Table 1 match (`tables/` of a seed, as `scripts/replicate.sh` names it).
fn table1_key(budget: &str, opp: &str) -> String {
    format!("table1/tshct_{budget}_vs_{opp}")
}

/// The results folder of a Table 2 match, Dueling at home first.
fn table2_key(dueling: &str, drqn: &str) -> String {
    format!("table2/dueling_{dueling}_vs_drqn_{drqn}")
}

/// How the seeds answer one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Supported,
    NotToldApart,
    TheOtherWay,
    /// A side of the comparison comes from one seed: no interval to judge it by.
    OneSeed,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Supported => "supported",
            Verdict::NotToldApart => "not told apart",
            Verdict::TheOtherWay => "the other way",
            Verdict::OneSeed => "not judged (one seed)",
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

/// `verdict`, unless a figure of the comparison rests on fewer than two seeds.
fn judged(verdict: Verdict, figs: &[&Figure]) -> Verdict {
    if figs.iter().any(|f| f.values.len() < 2) {
        Verdict::OneSeed
    } else {
        verdict
    }
}

/// Every claim of the paper that `figs` hold both sides of: TSHCT (DRQN) ahead of QMIX, VDN
/// and COMA on the best reward per decision and on the best score-concede rate against each
/// final team (Figures 5–10); every cell of Tables 1 and 2 in the direction the paper
/// reports it (TSHCT at half budget loses to QMIX and VDN there, Dueling at half budget to DRQN
/// at full). Every match is played both ways, so each pairing has one row.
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
                    verdict: judged(
                        higher((ours.lo, ours.hi), (theirs.lo, theirs.hi)),
                        &[&ours, &theirs],
                    ),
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
                verdict: judged(v, &[&ours]),
                ours,
                against: Against::Value { value: 0.5, below },
            });
        }
    };
    // Table 1 and Table 2 as the paper reports them: each cell's claim is the direction of the
    // paper's score-concede rate (below 0.5 where its TSHCT or Dueling team lost the pairing)
    let t1 = TABLE1.iter().map(|&(b, o, p)| {
        let (who, whom) = (
            format!("TSHCT at {b} budget"),
            format!("the final {o} team"),
        );
        ("Table 1", who, whom, table1_key(b, o), p)
    });
    let t2 = TABLE2.iter().map(|&(d, q, p)| {
        let (who, whom) = (
            format!("TSHCT-Dueling at {d} budget"),
            format!("TSHCT-DRQN at {q}"),
        );
        ("Table 2", who, whom, table2_key(d, q), p)
    });
    for (group, who, whom, pairing, paper) in t1.chain(t2) {
        let below = paper < 0.5;
        let (verb, side) = if below {
            ("loses to", "below")
        } else {
            ("beats", "above")
        };
        let claim = format!(
            "{who} {verb} {whom} (paper {:.1}%: rate {side} 0.5)",
            paper * 100.0
        );
        even(group, claim, &format!("{pairing}: rate"), below, &mut out);
    }
    out
}

/// The paper's best score-concede rate of 10 consecutive games (Figures 5–10) against each
/// final team, for TSHCT, TSHCT-Dueling, QMIX, VDN and COMA (the order of [`RUNS`]).
const PAPER_CURVES: [(&str, [f64; 5]); 3] = [
    ("coma", [0.790, 0.815, 0.673, 0.642, 0.504]),
    ("vdn", [0.629, 0.815, 0.609, 0.510, 0.323]),
    ("qmix", [0.521, 0.647, 0.466, 0.488, 0.300]),
];

/// The runs of the experiment, in the paper's column order.
const RUNS: [&str; 5] = ["tshct", "tshct_dueling", "qmix", "vdn", "coma"];

/// The paper's tables laid out as the paper has them, each cell the seeds' mean and 95%
/// interval (`—` where no seed has it), the paper's figure beside ours: the best rates against
/// each final team and the scripted team, Table 1, Table 2 (Dueling's view) and every final
/// team against the scripted team.
pub fn paper_tables(figs: &[Figure]) -> String {
    let cell = |name: String| {
        figs.iter()
            .find(|f| f.name == name)
            .map_or("—".to_string(), |f| {
                format!("{:.3} [{:.3}, {:.3}]", f.mean, f.lo, f.hi)
            })
    };
    let pct = |v: f64| format!("{:.1}%", v * 100.0);
    let mut md = String::from(
        "Best rate of 10 consecutive games over the snapshots (the paper's Figures 5–10):\n\n\
         | against | | TSHCT | TSHCT-Dueling | QMIX | VDN | COMA |\n|---|---|---|---|---|---|---|\n",
    );
    for opp in ["coma", "vdn", "qmix", "scripted"] {
        // the paper's row first where it has one; ours below it, named only when alone
        let mut label = format!("the {opp} team");
        if let Some((_, paper)) = PAPER_CURVES.iter().find(|(o, _)| *o == opp) {
            let p: Vec<String> = paper.iter().map(|&v| pct(v)).collect();
            md += &format!("| final {opp} | paper | {} |\n", p.join(" | "));
            label.clear();
        }
        let ours: Vec<String> = RUNS
            .iter()
            .map(|r| cell(format!("curve vs {opp}, best rate: {r}")))
            .collect();
        md += &format!("| {label} | ours | {} |\n", ours.join(" | "));
    }
    let stats = ["score", "concede", "rate", "win rate"];
    let head = "| score | concede | score-concede rate | win rate |";
    md += &format!(
        "\nTable 1, TSHCT against the final teams:\n\n| TSHCT | against | paper's rate {head}\n|---|---|---|---|---|---|---|\n"
    );
    let row = |key: String| -> String {
        let v: Vec<String> = stats.iter().map(|s| cell(format!("{key}: {s}"))).collect();
        v.join(" | ")
    };
    for (budget, opp, paper) in TABLE1 {
        let r = row(table1_key(budget, opp));
        md += &format!("| {budget} | {opp} | {} | {r} |\n", pct(paper));
    }
    md += &format!(
        "\nTable 2, TSHCT-Dueling against TSHCT-DRQN (Dueling's view):\n\n| Dueling | DRQN | paper's rate {head}\n|---|---|---|---|---|---|---|\n"
    );
    for (dueling, drqn, paper) in TABLE2 {
        let r = row(table2_key(dueling, drqn));
        md += &format!("| {dueling} | {drqn} | {} | {r} |\n", pct(paper));
    }
    md += &format!(
        "\nEvery final team against the scripted team:\n\n| final team {head}\n|---|---|---|---|---|\n"
    );
    for r in RUNS {
        md += &format!("| {r} | {} |\n", row(format!("vs_scripted/{r}")));
    }
    md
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
            values: vec![("seed0".into(), lo), ("seed1".into(), hi)],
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
            fig("table1/tshct_half_vs_qmix: rate", 0.3, 0.45),
            fig("table2/dueling_half_vs_drqn_full: rate", 0.2, 0.4),
            fig("table2/dueling_full_vs_drqn_full: rate", 0.2, 0.4),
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
        // the paper's direction: its half-budget TSHCT lost to QMIX (45.6%), so a rate below
        // 0.5 supports that cell, and the same figures contradict a cell it won
        assert_eq!(
            verdict("half budget loses to the final qmix team (paper 45.6%"),
            Some(Verdict::Supported)
        );
        assert_eq!(
            verdict("Dueling at half budget loses to TSHCT-DRQN at full"),
            Some(Verdict::Supported)
        );
        assert_eq!(
            verdict("Dueling at full budget beats TSHCT-DRQN at full"),
            Some(Verdict::TheOtherWay)
        );
        // a figure no seed holds makes no row
        assert_eq!(verdict("reward"), None);
        let md = markdown(&c);
        assert_eq!(md.lines().count(), 2 + c.len());
        // the paper's layout: ours beside the paper's, a dash where no seed has the figure
        let t = paper_tables(&figs);
        assert!(
            t.contains("| final qmix | paper | 52.1% | 64.7% | 46.6% | 48.8% | 30.0% |"),
            "{t}"
        );
        let qmix = "|  | ours | 0.650 [0.600, 0.700] | — | — | 0.450 [0.400, 0.500] | 0.775 [0.650, 0.900] |";
        assert!(t.contains(qmix), "{t}");
        assert!(
            t.contains("| the scripted team | ours | — | — | — | — | — |"),
            "{t}"
        );
        assert!(
            t.contains("| half | qmix | 45.6% | — | — | 0.375 [0.300, 0.450] | — |"),
            "{t}"
        );
        assert!(md.contains("| Table 1 |") && md.contains("the other way"));
    }

    #[test]
    fn a_claim_on_one_seed_is_not_judged() {
        let mut one = fig("table1/tshct_full_vs_vdn: rate", 0.502, 0.502);
        one.values = vec![("seed0".into(), 0.502)];
        let c = claims(&[
            one.clone(),
            fig("curve vs qmix, best rate: tshct", 0.6, 0.7),
            Figure {
                name: "curve vs qmix, best rate: vdn".into(),
                ..one
            },
        ]);
        assert_eq!(c.len(), 2);
        assert!(c.iter().all(|c| c.verdict == Verdict::OneSeed), "{c:?}");
        assert!(markdown(&c).contains("not judged (one seed)"));
    }
}
