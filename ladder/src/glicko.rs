//! Glicko-2 (Glickman, "Example of the Glicko-2 system", 2012): a rating with its deviation
//! (uncertainty) and volatility, updated after every game, each game its own rating period,
//! as the online ladders do (docs/ladder.md says why Glicko-2).

use serde::Serialize;

/// Glicko points per unit of the internal scale.
const SCALE: f64 = 173.7178;
/// The system constant τ: how much the volatility may change (Glickman: 0.3 to 1.2).
const TAU: f64 = 0.5;
/// Convergence tolerance of the volatility's iteration.
const EPS: f64 = 1e-6;
/// A new entrant's rating, deviation and volatility (Glickman's defaults).
pub const START: Rating = Rating {
    rating: 1500.0,
    rd: 350.0,
    volatility: 0.06,
};

/// A rating on the Glicko scale: `rating ± 2 rd` is ~95% sure to hold the entrant's strength.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rating {
    pub rating: f64,
    pub rd: f64,
    pub volatility: f64,
}

fn g(phi: f64) -> f64 {
    1.0 / (1.0 + 3.0 * phi * phi / (std::f64::consts::PI * std::f64::consts::PI)).sqrt()
}

fn expected(mu: f64, mu_j: f64, phi_j: f64) -> f64 {
    1.0 / (1.0 + (-g(phi_j) * (mu - mu_j)).exp())
}

impl Rating {
    /// The chance this entrant beats `other` (a draw counts half).
    pub fn expected_score(&self, other: &Rating) -> f64 {
        let phi = (self.rd.powi(2) + other.rd.powi(2)).sqrt() / SCALE;
        expected(
            (self.rating - 1500.0) / SCALE,
            (other.rating - 1500.0) / SCALE,
            phi,
        )
    }

    /// The rating after one period of games `(opponent, score)`, score 1 a win, 0.5 a draw,
    /// 0 a loss. With no games only the deviation grows.
    pub fn update(&self, games: &[(Rating, f64)]) -> Rating {
        let mu = (self.rating - 1500.0) / SCALE;
        let phi = self.rd / SCALE;
        let sigma = self.volatility;
        if games.is_empty() {
            let phi_star = (phi * phi + sigma * sigma).sqrt().min(START.rd / SCALE);
            return Rating {
                rd: phi_star * SCALE,
                ..*self
            };
        }
        let (mut inv_v, mut sum) = (0.0, 0.0);
        for (o, s) in games {
            let (mu_j, phi_j) = ((o.rating - 1500.0) / SCALE, o.rd / SCALE);
            let e = expected(mu, mu_j, phi_j);
            inv_v += g(phi_j).powi(2) * e * (1.0 - e);
            sum += g(phi_j) * (s - e);
        }
        let v = 1.0 / inv_v;
        let delta = v * sum;
        // the new volatility: the root of f by the Illinois algorithm (step 5)
        let a = (sigma * sigma).ln();
        let f = |x: f64| {
            let ex = x.exp();
            ex * (delta * delta - phi * phi - v - ex) / (2.0 * (phi * phi + v + ex).powi(2))
                - (x - a) / (TAU * TAU)
        };
        let mut big_a = a;
        let mut big_b = if delta * delta > phi * phi + v {
            (delta * delta - phi * phi - v).ln()
        } else {
            let mut k = 1.0;
            while f(a - k * TAU) < 0.0 {
                k += 1.0;
            }
            a - k * TAU
        };
        let (mut fa, mut fb) = (f(big_a), f(big_b));
        let mut rounds = 0;
        while (big_b - big_a).abs() > EPS && rounds < 200 {
            let c = big_a + (big_a - big_b) * fa / (fb - fa);
            let fc = f(c);
            if fc * fb <= 0.0 {
                big_a = big_b;
                fa = fb;
            } else {
                fa /= 2.0;
            }
            big_b = c;
            fb = fc;
            rounds += 1;
        }
        let sigma_new = (big_a / 2.0).exp();
        let phi_star = (phi * phi + sigma_new * sigma_new).sqrt();
        let phi_new = 1.0 / (1.0 / (phi_star * phi_star) + 1.0 / v).sqrt();
        let mu_new = mu + phi_new * phi_new * sum;
        Rating {
            rating: 1500.0 + SCALE * mu_new,
            rd: (SCALE * phi_new).min(START.rd),
            volatility: sigma_new,
        }
    }
}

/// Both entrants' ratings after one game; `score` is the first one's (1, 0.5 or 0).
pub fn after_game(a: &Rating, b: &Rating, score: f64) -> (Rating, Rating) {
    (a.update(&[(*b, score)]), b.update(&[(*a, 1.0 - score)]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Glickman's worked example (section "Example calculation"): 1500 / 200 / 0.06 against
    /// 1400 / 30 (won), 1550 / 100 (lost), 1700 / 300 (lost) gives 1464.06 / 151.52 / 0.05999.
    #[test]
    fn glickmans_worked_example() {
        let me = Rating {
            rating: 1500.0,
            rd: 200.0,
            volatility: 0.06,
        };
        let op = |rating, rd| Rating {
            rating,
            rd,
            volatility: 0.06,
        };
        let r = me.update(&[
            (op(1400.0, 30.0), 1.0),
            (op(1550.0, 100.0), 0.0),
            (op(1700.0, 300.0), 0.0),
        ]);
        assert!((r.rating - 1464.06).abs() < 0.01, "{r:?}");
        assert!((r.rd - 151.52).abs() < 0.01, "{r:?}");
        assert!((r.volatility - 0.05999).abs() < 1e-5, "{r:?}");
    }

    #[test]
    fn a_win_raises_the_winner_and_lowers_the_loser_and_both_grow_surer() {
        let (a, b) = after_game(&START, &START, 1.0);
        assert!(a.rating > 1500.0 && b.rating < 1500.0);
        assert!(
            (a.rating - 1500.0 + b.rating - 1500.0).abs() < 1e-9,
            "symmetric: {a:?} {b:?}"
        );
        assert!(a.rd < START.rd && b.rd < START.rd);
        let (c, d) = after_game(&START, &START, 0.5);
        assert!((c.rating - 1500.0).abs() < 1e-9 && (d.rating - 1500.0).abs() < 1e-9);
    }

    #[test]
    fn idle_periods_grow_the_deviation_up_to_the_start() {
        let r = Rating {
            rating: 1700.0,
            rd: 50.0,
            volatility: 0.06,
        };
        let later = r.update(&[]);
        assert!(later.rd > 50.0 && later.rating == 1700.0);
        let mut x = r;
        for _ in 0..100_000 {
            x = x.update(&[]);
        }
        assert!((x.rd - START.rd).abs() < 1e-9);
    }

    #[test]
    fn the_expected_score_favours_the_higher_rating() {
        let hi = Rating {
            rating: 1800.0,
            rd: 60.0,
            volatility: 0.06,
        };
        let lo = Rating {
            rating: 1400.0,
            rd: 60.0,
            volatility: 0.06,
        };
        let e = hi.expected_score(&lo);
        assert!(e > 0.85 && e < 0.95, "{e}");
        assert!((e + lo.expected_score(&hi) - 1.0).abs() < 1e-12);
    }
}
