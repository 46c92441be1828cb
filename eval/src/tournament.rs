//! Cross-team tournaments: a round robin with every pairing played both ways round, Elo ratings
//! with their uncertainty, and the pairwise score-concede matrix (table and heat-map).

use std::path::Path;

use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;
use soccer_world::{derive_seed, WorldConfig};
use trainer::{play_games, IoContext, Policy, Summary};

/// One pairing's games, `home` entrant against `away` entrant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pairing {
    pub home: usize,
    pub away: usize,
    /// `[home goals, away goals]` per game.
    pub results: Vec<[u32; 2]>,
}

/// An entrant's Elo rating: the mean of all entrants is 1500; `sd` is the standard error of
/// its distance from that mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rating {
    pub elo: f64,
    pub sd: f64,
}

/// Elo points per natural-log unit of odds: P(i beats j) = 1 / (1 + 10^((r_j - r_i) / 400)).
const ELO_PER_NAT: f64 = 400.0 / std::f64::consts::LN_10;
/// A weak Gaussian prior (sd 400 Elo around the mean) keeps ratings finite when an entrant
/// wins or loses every game; with tens of games it moves a rating by a few points at most.
const PRIOR_SD_ELO: f64 = 400.0;

/// Maximum a-posteriori Elo ratings of `n` entrants from game outcomes `(i, j, s)`, where `s`
/// is i's score against j (1 win, 0.5 draw, 0 loss). Newton's method on the logistic
/// (Bradley-Terry) likelihood; uncertainty from the inverse Hessian, centred on the mean.
pub fn elo(n: usize, games: &[(usize, usize, f64)]) -> Vec<Rating> {
    let prior = (ELO_PER_NAT / PRIOR_SD_ELO).powi(2);
    let mut theta = vec![0.0f64; n];
    let mut hess = vec![vec![0.0; n]; n];
    for _ in 0..100 {
        let mut grad: Vec<f64> = theta.iter().map(|t| -prior * t).collect();
        for (r, row) in hess.iter_mut().enumerate() {
            row.fill(0.0);
            row[r] = prior;
        }
        for &(i, j, s) in games {
            let p = 1.0 / (1.0 + (theta[j] - theta[i]).exp());
            grad[i] += s - p;
            grad[j] -= s - p;
            let w = p * (1.0 - p);
            hess[i][i] += w;
            hess[j][j] += w;
            hess[i][j] -= w;
            hess[j][i] -= w;
        }
        let step = solve(&hess, &grad);
        let size = step.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        for (t, d) in theta.iter_mut().zip(&step) {
            *t += d;
        }
        if size < 1e-12 {
            break;
        }
    }
    // covariance of θ − mean(θ): P H⁻¹ P with P = I − 11ᵀ/n
    let cov: Vec<Vec<f64>> = (0..n)
        .map(|c| {
            let e: Vec<f64> = (0..n).map(|r| if r == c { 1.0 } else { 0.0 }).collect();
            solve(&hess, &e)
        })
        .collect();
    let nf = n as f64;
    let mean = theta.iter().sum::<f64>() / nf;
    let row_mean: Vec<f64> = (0..n).map(|i| cov[i].iter().sum::<f64>() / nf).collect();
    let all_mean = row_mean.iter().sum::<f64>() / nf;
    (0..n)
        .map(|i| {
            let var = cov[i][i] - 2.0 * row_mean[i] + all_mean;
            Rating {
                elo: 1500.0 + (theta[i] - mean) * ELO_PER_NAT,
                sd: var.max(0.0).sqrt() * ELO_PER_NAT,
            }
        })
        .collect()
}

/// Solves `a x = b` (a symmetric positive definite, small) by Gaussian elimination.
fn solve(a: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut m: Vec<Vec<f64>> = a
        .iter()
        .zip(b)
        .map(|(row, v)| {
            let mut r = row.clone();
            r.push(*v);
            r
        })
        .collect();
    for c in 0..n {
        let p = (c..n)
            .max_by(|x, y| m[*x][c].abs().total_cmp(&m[*y][c].abs()))
            .unwrap_or(c);
        m.swap(c, p);
        for r in c + 1..n {
            let f = m[r][c] / m[c][c];
            for k in c..=n {
                m[r][k] -= f * m[c][k];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| m[r][k] * x[k]).sum();
        x[r] = (m[r][n] - s) / m[r][r];
    }
    x
}

/// Every ordered pairing (both ways round) of `n` entrants.
pub fn schedule(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|i| (0..n).filter(move |j| *j != i).map(move |j| (i, j)))
        .collect()
}

/// Plays the round robin: `games` full games of `minutes` per ordered pairing, pairings in
/// parallel over the cores; pairing k is seeded from `seed` and k. `done` is called after each
/// pairing (a progress bar).
pub fn play(
    policies: &[Policy],
    games: usize,
    minutes: f32,
    world: &WorldConfig,
    seed: u64,
    done: impl Fn() + Sync,
) -> crate::Result<Vec<Pairing>> {
    schedule(policies.len())
        .into_par_iter()
        .enumerate()
        .map(|(k, (h, a))| {
            let results = play_games(
                &policies[h],
                &policies[a],
                games,
                minutes,
                world,
                derive_seed(seed, k as u64),
            )?;
            done();
            Ok(Pairing {
                home: h,
                away: a,
                results,
            })
        })
        .collect()
}

/// Game outcomes for [`elo`] from the pairings.
pub fn outcomes(pairings: &[Pairing]) -> Vec<(usize, usize, f64)> {
    pairings
        .iter()
        .flat_map(|p| {
            p.results.iter().map(|r| {
                let s = match r[0].cmp(&r[1]) {
                    std::cmp::Ordering::Greater => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Less => 0.0,
                };
                (p.home, p.away, s)
            })
        })
        .collect()
}

/// `m[i][j]`: the summary of i's games against j, home and away together (i's point of view);
/// `None` on the diagonal.
pub fn matrix(n: usize, pairings: &[Pairing]) -> Vec<Vec<Option<Summary>>> {
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    if i == j {
                        return None;
                    }
                    let mut r = Vec::new();
                    for p in pairings {
                        if (p.home, p.away) == (i, j) {
                            r.extend(p.results.iter().copied());
                        } else if (p.home, p.away) == (j, i) {
                            r.extend(p.results.iter().map(|g| [g[1], g[0]]));
                        }
                    }
                    Some(Summary::of(&r))
                })
                .collect()
        })
        .collect()
}

/// The ratings table (best first) and the score-concede matrix, as Markdown.
pub fn markdown(names: &[String], ratings: &[Rating], pairings: &[Pairing]) -> String {
    let n = names.len();
    let m = matrix(n, pairings);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| ratings[*b].elo.total_cmp(&ratings[*a].elo));
    let mut out = String::from(
        "| rank | entrant | Elo | games | won | drawn | lost | score-concede rate |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (rank, &i) in order.iter().enumerate() {
        let all: Vec<[u32; 2]> = pairings
            .iter()
            .flat_map(|p| {
                p.results.iter().filter_map(move |g| {
                    if p.home == i {
                        Some(*g)
                    } else if p.away == i {
                        Some([g[1], g[0]])
                    } else {
                        None
                    }
                })
            })
            .collect();
        let s = Summary::of(&all);
        let won = all.iter().filter(|g| g[0] > g[1]).count();
        let drawn = all.iter().filter(|g| g[0] == g[1]).count();
        out += &format!(
            "| {} | {} | {:.0} ± {:.0} | {} | {won} | {drawn} | {} | {:.3} |\n",
            rank + 1,
            names[i],
            ratings[i].elo,
            ratings[i].sd,
            all.len(),
            all.len() - won - drawn,
            s.score_concede_rate
        );
    }
    out += "\nScore-concede rate of the row entrant against the column entrant (home and away games):\n\n| |";
    for j in &order {
        out += &format!(" {} |", names[*j]);
    }
    out += "\n|---|";
    out += &"---|".repeat(n);
    out += "\n";
    for &i in &order {
        out += &format!("| {} |", names[i]);
        for &j in &order {
            match &m[i][j] {
                Some(s) => out += &format!(" {:.3} |", s.score_concede_rate),
                None => out += " — |",
            }
        }
        out += "\n";
    }
    out
}

/// The score-concede matrix as a heat-map PNG (blue: the row entrant scores more).
pub fn heatmap(path: &Path, names: &[String], pairings: &[Pairing]) -> crate::Result<()> {
    trainer::register_font();
    let n = names.len();
    let m = matrix(n, pairings);
    let cell = 90i32;
    let left = 40 + 8 * names.iter().map(|s| s.len()).max().unwrap_or(4).min(30) as i32;
    let (w, h) = (left + cell * n as i32 + 20, 80 + cell * n as i32 + 30);
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE)?;
        let font = ("sans-serif", 15).into_font();
        root.draw(&Text::new(
            "score-concede rate, row vs column",
            (left, 14),
            ("sans-serif", 18).into_font(),
        ))?;
        for (c, name) in names.iter().enumerate() {
            let x = left + c as i32 * cell;
            root.draw(&Text::new(short(name), (x + 4, 56), font.clone()))?;
        }
        for (r, row) in m.iter().enumerate() {
            let y = 80 + r as i32 * cell;
            root.draw(&Text::new(
                short(&names[r]),
                (8, y + cell / 2 - 8),
                font.clone(),
            ))?;
            for (c, v) in row.iter().enumerate() {
                let x = left + c as i32 * cell;
                let (color, label) = match v {
                    Some(s) => (
                        rate_color(s.score_concede_rate),
                        format!("{:.2}", s.score_concede_rate),
                    ),
                    None => (RGBColor(220, 220, 220), "—".to_string()),
                };
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell - 2, y + cell - 2)],
                    color.filled(),
                ))?;
                root.draw(&Text::new(
                    label,
                    (x + cell / 2 - 16, y + cell / 2 - 8),
                    font.clone(),
                ))?;
            }
        }
        root.present()?;
    }
    std::fs::rename(&tmp, path).io(format!("renaming {} to", tmp.display()), path)?;
    Ok(())
}

fn short(name: &str) -> String {
    let n: Vec<char> = name.chars().collect();
    if n.len() <= 30 {
        name.to_string()
    } else {
        format!("…{}", n[n.len() - 29..].iter().collect::<String>())
    }
}

/// 0 → red, 0.5 → white, 1 → blue.
fn rate_color(r: f64) -> RGBColor {
    let r = r.clamp(0.0, 1.0);
    let mix = |a: f64, b: f64, t: f64| (a + (b - a) * t).round() as u8;
    if r < 0.5 {
        let t = r / 0.5;
        RGBColor(
            mix(214.0, 255.0, t),
            mix(39.0, 255.0, t),
            mix(40.0, 255.0, t),
        )
    } else {
        let t = (r - 0.5) / 0.5;
        RGBColor(
            mix(255.0, 31.0, t),
            mix(255.0, 119.0, t),
            mix(255.0, 180.0, t),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elo_of_a_known_case() {
        // A beats B in 750 of 1000 games: the Elo difference is 400·log10(3) ≈ 190.85, and
        // the difference's standard error 1/sqrt(n p (1-p)) nats ≈ 12.7 Elo, half each side
        let games: Vec<_> = (0..1000)
            .map(|k| (0, 1, if k < 750 { 1.0 } else { 0.0 }))
            .collect();
        let r = elo(2, &games);
        let diff = r[0].elo - r[1].elo;
        assert!((diff - 400.0 * 3f64.log10()).abs() < 0.5, "{diff}");
        assert!(((r[0].elo + r[1].elo) / 2.0 - 1500.0).abs() < 1e-9);
        let se = ELO_PER_NAT / (1000.0f64 * 0.75 * 0.25).sqrt();
        assert!(
            (r[0].sd - se / 2.0).abs() < 0.1,
            "{} vs {}",
            r[0].sd,
            se / 2.0
        );
        // a cycle with equal records rates everyone the same; draws count half
        let cycle = [(0, 1, 1.0), (1, 2, 1.0), (2, 0, 1.0), (0, 2, 1.0)];
        let r = elo(3, &cycle[..3]);
        assert!(r.iter().all(|x| (x.elo - 1500.0).abs() < 1e-6), "{r:?}");
        let r = elo(3, &cycle);
        assert!(r[0].elo > r[1].elo && r[0].elo > r[2].elo, "{r:?}");
        let r = elo(2, &[(0, 1, 0.5); 10]);
        assert!((r[0].elo - r[1].elo).abs() < 1e-9);
        // a perfect record stays finite
        let r = elo(2, &[(0, 1, 1.0); 4]);
        assert!(r[0].elo.is_finite() && r[0].elo > 1600.0, "{r:?}");
    }

    #[test]
    fn matrix_and_outcomes_take_both_ways_round() {
        let p = vec![
            Pairing {
                home: 0,
                away: 1,
                results: vec![[2, 0], [1, 1]],
            },
            Pairing {
                home: 1,
                away: 0,
                results: vec![[0, 3]],
            },
        ];
        let m = matrix(2, &p);
        // entrant 0: scored 2 + 1 + 3 = 6, conceded 0 + 1 + 0 = 1
        let s = m[0][1].expect("pair");
        assert_eq!(s.games, 3);
        assert!((s.score_concede_rate - 6.0 / 7.0).abs() < 1e-12);
        assert!((m[1][0].expect("pair").score_concede_rate - 1.0 / 7.0).abs() < 1e-12);
        assert!(m[0][0].is_none());
        assert_eq!(outcomes(&p), vec![(0, 1, 1.0), (0, 1, 0.5), (1, 0, 0.0)]);
        assert_eq!(schedule(3).len(), 6);
    }
}
