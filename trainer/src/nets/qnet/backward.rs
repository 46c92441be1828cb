//! Backpropagation through time of the Q network: from the values' gradient back through the
//! head, the recurrence (the GRU steps in reverse) and the trunk, into one flat gradient.

use super::{resize, AgentKind, QNet, Tape};
use crate::nets::dense::one_hot_tail;
use crate::nets::gru::gru_cell_backward;
use crate::nets::linalg::{
    add_col_sums, matmul, relu_backward, relu_backward_col_sums, simd, transpose,
};

impl QNet {
    /// Backpropagation through time of `dq` (same shape as the forward's `q`); accumulates the
    /// parameter gradients into `g` (length `n_params`).
    pub fn backward(&self, p: &[f32], x: &[f32], tape: &mut Tape, dq: &[f32], g: &mut [f32]) {
        assert!(
            tape.kept,
            "backward needs a forward that kept its activations"
        );
        let s = &self.shape;
        let rows = tape.rows;
        // Steps after the last one with a gradient contribute exactly zero (their hidden
        // states only feed later steps): BPTT starts at that step. A TD loss never has one at
        // the last step, whose values are only the next state's.
        let per_step = rows * s.actions;
        let steps = (0..tape.steps)
            .rev()
            .find(|&t| {
                dq[t * per_step..(t + 1) * per_step]
                    .iter()
                    .any(|v| *v != 0.0)
            })
            .map_or(0, |t| t + 1);
        if steps == 0 {
            return;
        }
        self.head_backward(p, tape, dq, g, steps);
        self.recurrence_backward(p, tape, g, steps);
        self.trunk_backward(p, x, tape, g, steps * rows);
    }

    /// Backward through the head (DRQN's linear layer, or Dueling's value and advantage
    /// branches) for the first `steps` steps: accumulates its gradients into `g`, writes dL/dh
    /// of every step into `tape.dhs`.
    fn head_backward(&self, p: &[f32], tape: &mut Tape, dq: &[f32], g: &mut [f32], steps: usize) {
        let s = &self.shape;
        let l = &self.layout;
        let rows = tape.rows;
        let n = steps * rows;
        let hr = s.rnn;
        resize(&mut tape.dhs, n * hr);
        {
            let hs = &tape.h[rows * hr..(steps + 1) * rows * hr];
            match s.kind {
                AgentKind::Drqn => l.head[0].backward(p, g, hs, dq, n, Some(&mut tape.dhs)),
                AgentKind::Dueling => {
                    let (v1d, v2d, a1d, a2d) = (l.head[0], l.head[1], l.head[2], l.head[3]);
                    let a = s.actions;
                    // dA = dq - mean(dq), dV = sum(dq)
                    resize(&mut tape.dhead, n * (a + 1 + s.head));
                    let (da, rest) = tape.dhead.split_at_mut(n * a);
                    let (dv, dh1) = rest.split_at_mut(n);
                    for ((dar, dqr), dvv) in da
                        .chunks_exact_mut(a)
                        .zip(dq.chunks_exact(a))
                        .zip(dv.iter_mut())
                    {
                        let sum: f32 = dqr.iter().sum();
                        *dvv = sum;
                        let mean = sum / a as f32;
                        for (d, q) in dar.iter_mut().zip(dqr) {
                            *d = q - mean;
                        }
                    }
                    let v1 = &tape.head[0];
                    let a1 = &tape.head[1];
                    a2d.backward(p, g, a1, da, n, Some(&mut dh1[..n * s.head]));
                    relu_backward(&mut dh1[..n * s.head], &a1[..n * s.head]);
                    a1d.backward(p, g, hs, &dh1[..n * s.head], n, Some(&mut tape.dhs));
                    v2d.backward(p, g, v1, dv, n, Some(&mut dh1[..n * s.head]));
                    relu_backward(&mut dh1[..n * s.head], &v1[..n * s.head]);
                    // accumulate the value branch's dhs on top of the advantage branch's
                    matmul(
                        &mut tape.dhs,
                        n,
                        hr,
                        s.head,
                        &dh1[..n * s.head],
                        false,
                        v1d.w(p),
                        true,
                        true,
                    );
                    matmul(
                        &mut g[v1d.w..v1d.w + hr * s.head],
                        hr,
                        s.head,
                        n,
                        hs,
                        true,
                        &dh1[..n * s.head],
                        false,
                        true,
                    );
                    add_col_sums(&mut g[v1d.b..v1d.b + s.head], &dh1[..n * s.head]);
                }
            }
        }
    }

    /// Backpropagation through time over the GRU from step `steps − 1` down to 0, from
    /// `tape.dhs`: accumulates the recurrent weights' and both biases' gradients, writes the
    /// input projections' gradients into `tape.dgi`.
    fn recurrence_backward(&self, p: &[f32], tape: &mut Tape, g: &mut [f32], steps: usize) {
        let l = &self.layout;
        let rows = tape.rows;
        let n = steps * rows;
        let hr = self.shape.rnn;
        // Only dh·W_hhᵀ must run step by step; dW_hh and db_hh come from one GEMM over every
        // step afterwards.
        resize(&mut tape.dh, rows * hr);
        resize(&mut tape.dgh, n * 3 * hr);
        resize(&mut tape.dgi, n * 3 * hr);
        tape.dh[..rows * hr].fill(0.0);
        // W_hhᵀ once, so that no step's product transposes it again
        resize(&mut tape.w_hh_t, 3 * hr * hr);
        transpose(l.gru_h.w(p), hr, 3 * hr, &mut tape.w_hh_t);
        // the two biases' gradients, summed in the gate loop
        let mut dbi = vec![0.0; 3 * hr];
        let mut dbh = vec![0.0; 3 * hr];
        for t in (0..steps).rev() {
            let hprev = &tape.h[t * rows * hr..(t + 1) * rows * hr];
            let gates = &tape.gates[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let ghn = &tape.ghn[t * rows * hr..(t + 1) * rows * hr];
            let dhs_t = &tape.dhs[t * rows * hr..(t + 1) * rows * hr];
            let dgi = &mut tape.dgi[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let dgh = &mut tape.dgh[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let dh = &mut tape.dh;
            let (dbi, dbh) = (&mut dbi, &mut dbh);
            simd(
                #[inline(always)]
                || {
                    for r in 0..rows {
                        gru_cell_backward(
                            &gates[r * 3 * hr..(r + 1) * 3 * hr],
                            &ghn[r * hr..(r + 1) * hr],
                            &hprev[r * hr..(r + 1) * hr],
                            &dhs_t[r * hr..(r + 1) * hr],
                            &mut dh[r * hr..(r + 1) * hr],
                            &mut dgi[r * 3 * hr..(r + 1) * 3 * hr],
                            &mut dgh[r * 3 * hr..(r + 1) * 3 * hr],
                            dbi,
                            dbh,
                        );
                    }
                },
            );
            // dh now holds dh ⊙ z (the direct path); add dgh · W_hhᵀ
            if t > 0 {
                matmul(
                    &mut tape.dh,
                    rows,
                    hr,
                    3 * hr,
                    dgh,
                    false,
                    &tape.w_hh_t,
                    false,
                    true,
                );
            }
        }
        let hprevs = &tape.h[..n * hr];
        matmul(
            &mut g[l.gru_h.w..l.gru_h.w + hr * 3 * hr],
            hr,
            3 * hr,
            n,
            hprevs,
            true,
            &tape.dgh,
            false,
            true,
        );
        for (a, b) in g[l.gru_h.b..l.gru_h.b + 3 * hr].iter_mut().zip(&dbh) {
            *a += b;
        }
        for (a, b) in g[l.gru_i.b..l.gru_i.b + 3 * hr].iter_mut().zip(&dbi) {
            *a += b;
        }
    }

    /// Backward through the GRU's input projection and the trunk's dense layers for `n` rows
    /// (steps × rows), from `tape.dgi`; the first layer's input `x` is not differentiated.
    fn trunk_backward(&self, p: &[f32], x: &[f32], tape: &mut Tape, g: &mut [f32], n: usize) {
        let s = &self.shape;
        let l = &self.layout;
        let last = l.trunk.len() - 1;
        let width = l.trunk[last].out;
        resize(&mut tape.dtrunk, n * width.max(s.hidden));
        let trunk_out: &[f32] = &tape.trunk[last];
        l.gru_i
            .backward_nobias(p, g, trunk_out, &tape.dgi, n, Some(&mut tape.dtrunk));
        for i in (0..l.trunk.len()).rev() {
            let d = l.trunk[i];
            let (dy, out) = (&mut tape.dtrunk[..n * d.out], &tape.trunk[i][..n * d.out]);
            let db = &mut g[d.b..d.b + d.out];
            simd(
                #[inline(always)]
                || relu_backward_col_sums(dy, out, db),
            );
            let input: &[f32] = if i == 0 { x } else { &tape.trunk[i - 1] };
            if i == 0 {
                let dy = &tape.dtrunk[..n * d.out];
                if one_hot_tail(input, n, s.input, s.actions, &mut tape.hot) {
                    d.backward_one_hot_weights(g, input, dy, n, s.actions, &tape.hot);
                } else {
                    d.backward_nobias(p, g, input, dy, n, None);
                }
            } else {
                let mut dx = std::mem::take(&mut tape.dtrunk2);
                resize(&mut dx, n * d.inp);
                d.backward_nobias(p, g, input, &tape.dtrunk[..n * d.out], n, Some(&mut dx));
                std::mem::swap(&mut tape.dtrunk, &mut dx);
                tape.dtrunk2 = dx;
            }
        }
    }
}
