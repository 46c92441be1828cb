//! The TD helpers of the value learners: a masked TD loss over summed agent values with its
//! gradient, and gradient clipping by norm.

use soccer_world::ROBOTS_PER_TEAM;

/// A masked TD loss over summed agent values and its gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct SummedTd {
    pub loss: f32,
    pub q_mean: f32,
    /// ∂loss/∂chosen, rows × 5 (zero outside `slots`).
    pub dchosen: Vec<f32>,
}

/// `Q = Σ_{slots} chosen`, `y = r + γ (1 − terminal) Σ_{slots} next`, loss = Σ mask (Q − y)² / Σ mask.
/// `chosen` and `next` are rows × 5; `reward`, `terminal`, `mask` one value per row.
pub fn summed_td(
    chosen: &[f32],
    next: &[f32],
    slots: &[usize],
    reward: &[f32],
    terminal: &[f32],
    mask: &[f32],
    gamma: f32,
) -> SummedTd {
    let rows = mask.len();
    let n_mask: f32 = mask.iter().sum::<f32>().max(1.0);
    let mut out = SummedTd {
        loss: 0.0,
        q_mean: 0.0,
        dchosen: vec![0.0; rows * ROBOTS_PER_TEAM],
    };
    for i in 0..rows {
        if mask[i] == 0.0 {
            continue;
        }
        let q: f32 = slots.iter().map(|s| chosen[i * ROBOTS_PER_TEAM + s]).sum();
        let nq: f32 = slots.iter().map(|s| next[i * ROBOTS_PER_TEAM + s]).sum();
        let delta = q - (reward[i] + gamma * (1.0 - terminal[i]) * nq);
        out.loss += delta * delta / n_mask;
        out.q_mean += q / n_mask;
        for s in slots {
            out.dchosen[i * ROBOTS_PER_TEAM + s] = 2.0 * delta / n_mask;
        }
    }
    out
}

/// Σ v² in f64.
pub(crate) fn sum_sq(g: &[f32]) -> f64 {
    g.iter().map(|v| (*v as f64) * (*v as f64)).sum()
}

/// Scales `g` so that its norm is at most `max`; returns the norm before.
pub fn clip(g: &mut [f32], max: f32) -> f32 {
    let norm = sum_sq(g).sqrt() as f32;
    if norm > max {
        let s = max / norm;
        g.iter_mut().for_each(|v| *v *= s);
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::agents::ALL_SLOTS;

    // Two rows, VDN over all five slots, γ = 0.5. Row 0: Q = 5·1 = 5, y = 1 + 0.5·(5·2) = 6,
    // δ = −1. Row 1 is terminal: Q = 5·3 = 15, y = 2, δ = 13. Row 2 is padding (mask 0).
    // loss = (1 + 169) / 2 = 85; ∂loss/∂chosen = 2δ/2 = δ per slot.
    #[test]
    fn td_target_and_masked_loss_by_hand() {
        let chosen = [[1.0f32; 5], [3.0; 5], [100.0; 5]].concat();
        let next = [[2.0f32; 5], [7.0; 5], [100.0; 5]].concat();
        let td = summed_td(
            &chosen,
            &next,
            &ALL_SLOTS,
            &[1.0, 2.0, 50.0],
            &[0.0, 1.0, 0.0],
            &[1.0, 1.0, 0.0],
            0.5,
        );
        assert!((td.loss - 85.0).abs() < 1e-4, "{}", td.loss);
        assert!(td.dchosen[..5].iter().all(|d| (*d + 1.0).abs() < 1e-6));
        assert!(td.dchosen[5..10].iter().all(|d| (*d - 13.0).abs() < 1e-5));
        assert!(td.dchosen[10..].iter().all(|d| *d == 0.0));
        // a role target sums only its slots (D1, D2)
        let td = summed_td(
            &chosen,
            &next,
            &[1, 2],
            &[1.0, 2.0, 0.0],
            &[0.0, 1.0, 0.0],
            &[1.0, 1.0, 0.0],
            0.5,
        );
        // row 0: Q = 2, y = 1 + 0.5·4 = 3, δ = −1; row 1: Q = 6, y = 2, δ = 4 → loss (1 + 16) / 2
        assert!((td.loss - 8.5).abs() < 1e-5);
        assert_eq!(td.dchosen[0], 0.0);
        assert!((td.dchosen[1] + 1.0).abs() < 1e-6);
    }
}
