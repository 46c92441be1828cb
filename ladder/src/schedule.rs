//! Who plays next: the entrant with the fewest games, against an opponent of similar rating
//! (weighted by how close the two ratings are, widened by their uncertainty, and by how seldom
//! the pair has met), with a share of uniformly random pairings as exploration, as the Kaggle
//! simulation ladders pair; the side that has been home less often in the pairing plays at
//! home, so both sides are at home equally often.

use std::collections::HashMap;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// An entrant the scheduler may seat now.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub id: i64,
    pub rating: f64,
    pub rd: f64,
    pub games: i64,
    pub home_games: i64,
}

/// How pairings are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pairing {
    /// The share of pairings drawn uniformly (exploration).
    pub explore: f64,
    /// Rating points of the closeness kernel beside the two deviations.
    pub width: f64,
}

impl Default for Pairing {
    fn default() -> Self {
        Pairing {
            explore: 0.15,
            width: 200.0,
        }
    }
}

/// The next match `(home, away)` among `cands`, or `None` with fewer than two; `met` counts
/// finished matches by (home, away).
pub fn next(
    cands: &[Candidate],
    met: &HashMap<(i64, i64), u32>,
    how: Pairing,
    rng: &mut ChaCha8Rng,
) -> Option<(i64, i64)> {
    if cands.len() < 2 {
        return None;
    }
    let fewest = cands.iter().map(|c| c.games).min()?;
    let firsts: Vec<&Candidate> = cands.iter().filter(|c| c.games == fewest).collect();
    let a = firsts[rng.random_range(0..firsts.len())];
    let others: Vec<&Candidate> = cands.iter().filter(|c| c.id != a.id).collect();
    let meetings = |x: i64, y: i64| {
        met.get(&(x, y)).copied().unwrap_or(0) + met.get(&(y, x)).copied().unwrap_or(0)
    };
    let b = if rng.random::<f64>() < how.explore {
        others[rng.random_range(0..others.len())]
    } else {
        let weights: Vec<f64> = others
            .iter()
            .map(|o| {
                let s2 = how.width.powi(2) + a.rd.powi(2) + o.rd.powi(2);
                let close = (-(a.rating - o.rating).powi(2) / (2.0 * s2)).exp();
                let fresh = 1.0 / (1.0 + meetings(a.id, o.id) as f64).powi(2);
                (close * fresh).max(1e-12)
            })
            .collect();
        let total: f64 = weights.iter().sum();
        let mut x = rng.random::<f64>() * total;
        let mut pick = others[others.len() - 1];
        for (o, w) in others.iter().zip(&weights) {
            if x < *w {
                pick = o;
                break;
            }
            x -= w;
        }
        pick
    };
    Some(sides(a, b, met, rng))
}

/// Home is the one of the two that has been home less often against the other, then less
/// often overall, then a coin.
fn sides(
    a: &Candidate,
    b: &Candidate,
    met: &HashMap<(i64, i64), u32>,
    rng: &mut ChaCha8Rng,
) -> (i64, i64) {
    let ab = met.get(&(a.id, b.id)).copied().unwrap_or(0);
    let ba = met.get(&(b.id, a.id)).copied().unwrap_or(0);
    let a_home = match ab.cmp(&ba) {
        std::cmp::Ordering::Less => true,
        std::cmp::Ordering::Greater => false,
        std::cmp::Ordering::Equal => match a.home_games.cmp(&b.home_games) {
            std::cmp::Ordering::Less => true,
            std::cmp::Ordering::Greater => false,
            std::cmp::Ordering::Equal => rng.random::<bool>(),
        },
    };
    if a_home {
        (a.id, b.id)
    } else {
        (b.id, a.id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn field(ratings: &[f64]) -> Vec<Candidate> {
        ratings
            .iter()
            .enumerate()
            .map(|(i, r)| Candidate {
                id: i as i64 + 1,
                rating: *r,
                rd: 50.0,
                games: 0,
                home_games: 0,
            })
            .collect()
    }

    #[test]
    fn similar_ratings_meet_more_often_yet_every_pair_meets() {
        let mut c = field(&[1000.0, 1050.0, 1500.0, 1550.0, 2000.0, 2050.0]);
        let mut met = HashMap::new();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..600 {
            let (h, a) = next(&c, &met, Pairing::default(), &mut rng).unwrap();
            *met.entry((h, a)).or_insert(0) += 1;
            for x in c.iter_mut() {
                if x.id == h || x.id == a {
                    x.games += 1;
                }
                if x.id == h {
                    x.home_games += 1;
                }
            }
        }
        let pair = |x: i64, y: i64| met.get(&(x, y)).unwrap_or(&0) + met.get(&(y, x)).unwrap_or(&0);
        assert!(pair(1, 2) > 3 * pair(1, 6), "{met:?}");
        for x in 1..=6 {
            for y in x + 1..=6 {
                assert!(pair(x, y) >= 2, "{x} and {y} met {} times", pair(x, y));
                let d = met
                    .get(&(x, y))
                    .unwrap_or(&0)
                    .abs_diff(*met.get(&(y, x)).unwrap_or(&0));
                assert!(
                    d <= 1,
                    "{x} and {y}: home {:?} away {:?}",
                    met.get(&(x, y)),
                    met.get(&(y, x))
                );
            }
        }
        let games: Vec<i64> = c.iter().map(|x| x.games).collect();
        assert!(
            games.iter().max().unwrap() - games.iter().min().unwrap() <= 2,
            "{games:?}"
        );
    }

    #[test]
    fn fewer_than_two_candidates_play_nothing() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(
            next(
                &field(&[1500.0]),
                &HashMap::new(),
                Pairing::default(),
                &mut rng
            ),
            None
        );
        assert_eq!(
            next(&[], &HashMap::new(), Pairing::default(), &mut rng),
            None
        );
    }
}
