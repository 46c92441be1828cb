//! Adam over a flat parameter vector.

use serde::{Deserialize, Serialize};

use crate::nets::linalg::simd;

/// Adam on a flat parameter vector (β = 0.9, 0.999; ε = 1e-8; no weight decay).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    pub lr: f32,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
    pub t: u64,
}

impl Adam {
    pub fn new(n: usize, lr: f32) -> Adam {
        Adam {
            lr,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step on `params` with gradient `g`.
    pub fn step(&mut self, params: &mut [f32], g: &[f32]) {
        self.step_scaled(params, g, 1.0);
    }

    /// One step with gradient `scale · g` (a clipped gradient without a pass to scale it).
    pub fn step_scaled(&mut self, params: &mut [f32], g: &[f32], scale: f32) {
        simd(
            #[inline(always)]
            || self.step_impl(params, g, scale),
        )
    }

    #[inline(always)]
    fn step_impl(&mut self, params: &mut [f32], g: &[f32], scale: f32) {
        let (b1, b2, eps) = (0.9f32, 0.999f32, 1e-8f32);
        self.t += 1;
        let c1 = 1.0 - b1.powi(self.t as i32);
        let c2 = 1.0 - b2.powi(self.t as i32);
        let step = self.lr / c1;
        let c2s = c2.sqrt();
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(g)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            let g = g * scale;
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / ((*v).sqrt() / c2s + eps);
        }
    }
}
