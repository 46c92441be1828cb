//! The recurrent agent networks of DESIGN §7, written by hand over `linalg::matmul`: forward
//! through time and backpropagation through time, over one flat parameter vector.
//!
//! Why by hand: autograd over the 41-step unroll in candle 0.11 took 850-1100 ms per paper-shaped
//! update on this machine (5-6× PyTorch). Here the layers before the GRU and the GRU's input
//! projection are single GEMMs over every row and step; only `h·W_hh` and the gate math run
//! inside the time loop. A finite-difference test checks the gradients.
//!
//! Layout: inputs are time-major, `(steps, rows, input)`; a row is one agent of one episode.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::linalg::{add_bias, add_col_sums, matmul, relu, relu_backward, sigmoid, simd, tanh};

/// Which agent network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    /// FC 256 → FC 256 → GRU 128 → linear to the Q values.
    Drqn,
    /// FC 256 → GRU 128 → value head FC 128 → 1 and advantage head FC 128 → A,
    /// Q = V + A − mean(A).
    Dueling,
}

/// Sizes of an agent network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NetShape {
    pub kind: AgentKind,
    pub input: usize,
    pub hidden: usize,
    pub rnn: usize,
    pub head: usize,
    pub actions: usize,
}

/// A dense layer's place in the flat parameter vector: weight `(inp, out)` row-major, then bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Dense {
    pub(crate) w: usize,
    pub(crate) b: usize,
    pub(crate) inp: usize,
    pub(crate) out: usize,
}

/// Places dense layers one after another in a flat parameter vector.
#[derive(Debug, Default)]
pub(crate) struct Packer {
    pub(crate) len: usize,
}

impl Packer {
    /// The next layer, `inp → out`.
    pub(crate) fn dense(&mut self, inp: usize, out: usize) -> Dense {
        let d = Dense {
            w: self.len,
            b: self.len + inp * out,
            inp,
            out,
        };
        self.len += inp * out + out;
        d
    }
}

impl Dense {
    pub(crate) fn w<'a>(&self, p: &'a [f32]) -> &'a [f32] {
        &p[self.w..self.w + self.inp * self.out]
    }
    pub(crate) fn b<'a>(&self, p: &'a [f32]) -> &'a [f32] {
        &p[self.b..self.b + self.out]
    }

    /// `y = x·W + b` for `rows` rows.
    pub(crate) fn forward(&self, p: &[f32], x: &[f32], rows: usize, y: &mut [f32]) {
        matmul(
            y,
            rows,
            self.out,
            self.inp,
            x,
            false,
            self.w(p),
            false,
            false,
        );
        add_bias(&mut y[..rows * self.out], self.b(p));
    }

    /// Accumulates dW, db into `g`; writes dx when asked.
    pub(crate) fn backward(
        &self,
        p: &[f32],
        g: &mut [f32],
        x: &[f32],
        dy: &[f32],
        rows: usize,
        dx: Option<&mut [f32]>,
    ) {
        matmul(
            &mut g[self.w..self.w + self.inp * self.out],
            self.inp,
            self.out,
            rows,
            x,
            true,
            dy,
            false,
            true,
        );
        add_col_sums(&mut g[self.b..self.b + self.out], &dy[..rows * self.out]);
        if let Some(dx) = dx {
            matmul(
                dx,
                rows,
                self.inp,
                self.out,
                dy,
                false,
                self.w(p),
                true,
                false,
            );
        }
    }
}

/// Parameter layout of one network.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    trunk: Vec<Dense>,
    gru_i: Dense,
    gru_h: Dense,
    /// DRQN: [out]; Dueling: [v1, v2, a1, a2].
    head: Vec<Dense>,
    len: usize,
}

impl Layout {
    fn new(s: &NetShape) -> Layout {
        let mut packer = Packer::default();
        let mut dense = |inp: usize, out: usize| packer.dense(inp, out);
        let trunk = match s.kind {
            AgentKind::Drqn => vec![dense(s.input, s.hidden), dense(s.hidden, s.hidden)],
            AgentKind::Dueling => vec![dense(s.input, s.hidden)],
        };
        let gru_i = dense(s.hidden, 3 * s.rnn);
        let gru_h = dense(s.rnn, 3 * s.rnn);
        let head = match s.kind {
            AgentKind::Drqn => vec![dense(s.rnn, s.actions)],
            AgentKind::Dueling => vec![
                dense(s.rnn, s.head),
                dense(s.head, 1),
                dense(s.rnn, s.head),
                dense(s.head, s.actions),
            ],
        };
        Layout {
            trunk,
            gru_i,
            gru_h,
            head,
            len: packer.len,
        }
    }
}

/// Activations kept from a forward pass for the backward pass; reused between calls.
#[derive(Debug, Default, Clone)]
pub struct Tape {
    steps: usize,
    rows: usize,
    trunk: Vec<Vec<f32>>,
    gi: Vec<f32>,
    /// r, z, n per row and step.
    gates: Vec<f32>,
    /// h·W_hn + b_hn per row and step (needed for dr).
    ghn: Vec<f32>,
    /// Hidden states h_0..h_T, (steps + 1) × rows × rnn.
    h: Vec<f32>,
    head: Vec<Vec<f32>>,
    gh: Vec<f32>,
    // backward scratch
    dh: Vec<f32>,
    dgh: Vec<f32>,
    dgi: Vec<f32>,
    dhs: Vec<f32>,
    dtrunk: Vec<f32>,
    dtrunk2: Vec<f32>,
    dhead: Vec<f32>,
}

fn resize(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

/// One recurrent Q network.
#[derive(Debug, Clone, PartialEq)]
pub struct QNet {
    pub shape: NetShape,
    layout: Layout,
}

impl QNet {
    pub fn new(shape: NetShape) -> QNet {
        QNet {
            shape,
            layout: Layout::new(&shape),
        }
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.layout.len
    }

    /// PyTorch's default initialisation (uniform ±1/√fan_in), from the caller's RNG.
    pub fn init(&self, rng: &mut impl Rng) -> Vec<f32> {
        let mut p = vec![0.0; self.layout.len];
        let l = &self.layout;
        let mut fill = |d: &Dense, fan_in: usize| {
            let bound = 1.0 / (fan_in as f32).sqrt();
            for v in &mut p[d.w..d.b + d.out] {
                *v = rng.random_range(-bound..bound);
            }
        };
        for d in l.trunk.iter().chain(l.head.iter()) {
            fill(d, d.inp);
        }
        // PyTorch's GRU uses 1/√hidden for both of its matrices
        fill(&l.gru_i, self.shape.rnn);
        fill(&l.gru_h, self.shape.rnn);
        p
    }

    /// Forward through `steps` steps for `rows` rows; `x` is `(steps, rows, input)`, `h0` the
    /// initial hidden state (zero if None). Writes Q values `(steps, rows, actions)` into `q`.
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        p: &[f32],
        x: &[f32],
        steps: usize,
        rows: usize,
        h0: Option<&[f32]>,
        tape: &mut Tape,
        q: &mut [f32],
    ) {
        let s = &self.shape;
        let l = &self.layout;
        let n = steps * rows;
        let hr = s.rnn;
        tape.steps = steps;
        tape.rows = rows;
        tape.trunk.resize(l.trunk.len(), Vec::new());
        for (i, d) in l.trunk.iter().enumerate() {
            let mut out = std::mem::take(&mut tape.trunk[i]);
            resize(&mut out, n * d.out);
            let input: &[f32] = if i == 0 { x } else { &tape.trunk[i - 1] };
            d.forward(p, input, n, &mut out);
            relu(&mut out[..n * d.out]);
            tape.trunk[i] = out;
        }
        resize(&mut tape.gi, n * 3 * hr);
        l.gru_i
            .forward(p, &tape.trunk[l.trunk.len() - 1], n, &mut tape.gi);
        resize(&mut tape.gates, n * 3 * hr);
        resize(&mut tape.ghn, n * hr);
        resize(&mut tape.h, (steps + 1) * rows * hr);
        resize(&mut tape.gh, rows * 3 * hr);
        match h0 {
            Some(h0) => tape.h[..rows * hr].copy_from_slice(&h0[..rows * hr]),
            None => tape.h[..rows * hr].fill(0.0),
        }
        for t in 0..steps {
            let (hprev_all, hnext_all) = tape.h.split_at_mut((t + 1) * rows * hr);
            let hprev = &hprev_all[t * rows * hr..];
            l.gru_h.forward(p, hprev, rows, &mut tape.gh);
            let gi = &tape.gi[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let gates = &mut tape.gates[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let ghn = &mut tape.ghn[t * rows * hr..(t + 1) * rows * hr];
            let hnext = &mut hnext_all[..rows * hr];
            let gh = &tape.gh;
            simd(
                #[inline(always)]
                || {
                    for r in 0..rows {
                        gru_cell(
                            &gi[r * 3 * hr..(r + 1) * 3 * hr],
                            &gh[r * 3 * hr..(r + 1) * 3 * hr],
                            &hprev[r * hr..(r + 1) * hr],
                            &mut gates[r * 3 * hr..(r + 1) * 3 * hr],
                            &mut ghn[r * hr..(r + 1) * hr],
                            &mut hnext[r * hr..(r + 1) * hr],
                        );
                    }
                },
            );
        }
        let hs = &tape.h[rows * hr..(steps + 1) * rows * hr];
        match s.kind {
            AgentKind::Drqn => l.head[0].forward(p, hs, n, q),
            AgentKind::Dueling => {
                tape.head.resize(3, Vec::new());
                let (v1d, v2d, a1d, a2d) = (l.head[0], l.head[1], l.head[2], l.head[3]);
                let mut v1 = std::mem::take(&mut tape.head[0]);
                let mut a1 = std::mem::take(&mut tape.head[1]);
                let mut v = std::mem::take(&mut tape.head[2]);
                resize(&mut v1, n * s.head);
                resize(&mut a1, n * s.head);
                resize(&mut v, n);
                v1d.forward(p, hs, n, &mut v1);
                relu(&mut v1[..n * s.head]);
                a1d.forward(p, hs, n, &mut a1);
                relu(&mut a1[..n * s.head]);
                v2d.forward(p, &v1, n, &mut v);
                a2d.forward(p, &a1, n, q);
                let a = s.actions;
                for (row, vv) in q[..n * a].chunks_exact_mut(a).zip(&v[..n]) {
                    let mean = row.iter().sum::<f32>() / a as f32;
                    for x in row.iter_mut() {
                        *x += vv - mean;
                    }
                }
                tape.head[0] = v1;
                tape.head[1] = a1;
                tape.head[2] = v;
            }
        }
    }

    /// The hidden state after the last step of the forward pass in `tape`, `(rows, rnn)`.
    pub fn last_hidden<'a>(&self, tape: &'a Tape) -> &'a [f32] {
        let hr = self.shape.rnn;
        &tape.h[tape.steps * tape.rows * hr..(tape.steps + 1) * tape.rows * hr]
    }

    /// Backpropagation through time of `dq` (same shape as the forward's `q`); accumulates the
    /// parameter gradients into `g` (length `n_params`).
    pub fn backward(&self, p: &[f32], x: &[f32], tape: &mut Tape, dq: &[f32], g: &mut [f32]) {
        let s = &self.shape;
        let l = &self.layout;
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
        // GRU, backwards in time. Only dh·W_hhᵀ must run step by step; dW_hh and db_hh come
        // from one GEMM over every step afterwards.
        resize(&mut tape.dh, rows * hr);
        resize(&mut tape.dgh, n * 3 * hr);
        resize(&mut tape.dgi, n * 3 * hr);
        tape.dh[..rows * hr].fill(0.0);
        for t in (0..steps).rev() {
            let hprev = &tape.h[t * rows * hr..(t + 1) * rows * hr];
            let gates = &tape.gates[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let ghn = &tape.ghn[t * rows * hr..(t + 1) * rows * hr];
            let dhs_t = &tape.dhs[t * rows * hr..(t + 1) * rows * hr];
            let dgi = &mut tape.dgi[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let dgh = &mut tape.dgh[t * rows * 3 * hr..(t + 1) * rows * 3 * hr];
            let dh = &mut tape.dh;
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
                    l.gru_h.w(p),
                    true,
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
        add_col_sums(
            &mut g[l.gru_h.b..l.gru_h.b + 3 * hr],
            &tape.dgh[..n * 3 * hr],
        );
        // GRU input projection and the trunk.
        let last = l.trunk.len() - 1;
        let width = l.trunk[last].out;
        resize(&mut tape.dtrunk, n * width.max(s.hidden));
        let trunk_out: &[f32] = &tape.trunk[last];
        l.gru_i
            .backward(p, g, trunk_out, &tape.dgi, n, Some(&mut tape.dtrunk));
        for i in (0..l.trunk.len()).rev() {
            let d = l.trunk[i];
            relu_backward(&mut tape.dtrunk[..n * d.out], &tape.trunk[i][..n * d.out]);
            let input: &[f32] = if i == 0 { x } else { &tape.trunk[i - 1] };
            if i == 0 {
                d.backward(p, g, input, &tape.dtrunk[..n * d.out], n, None);
            } else {
                let mut dx = std::mem::take(&mut tape.dtrunk2);
                resize(&mut dx, n * d.inp);
                d.backward(p, g, input, &tape.dtrunk[..n * d.out], n, Some(&mut dx));
                std::mem::swap(&mut tape.dtrunk, &mut dx);
                tape.dtrunk2 = dx;
            }
        }
    }
}

/// One GRU step for one row (PyTorch's equations): gates r, z from the input and hidden
/// projections, n = tanh(gi_n + r ⊙ gh_n), h' = (1 − z) ⊙ n + z ⊙ h.
#[inline(always)]
fn gru_cell(
    gi: &[f32],
    gh: &[f32],
    h: &[f32],
    gates: &mut [f32],
    ghn: &mut [f32],
    hnext: &mut [f32],
) {
    let hr = h.len();
    let (gi_r, rest) = gi.split_at(hr);
    let (gi_z, gi_n) = rest.split_at(hr);
    let (gh_r, rest) = gh.split_at(hr);
    let (gh_z, gh_n) = rest.split_at(hr);
    let (r, rest) = gates.split_at_mut(hr);
    let (z, nn) = rest.split_at_mut(hr);
    for k in 0..hr {
        r[k] = sigmoid(gi_r[k] + gh_r[k]);
        z[k] = sigmoid(gi_z[k] + gh_z[k]);
    }
    ghn.copy_from_slice(gh_n);
    for k in 0..hr {
        nn[k] = tanh(gi_n[k] + r[k] * gh_n[k]);
        hnext[k] = (1.0 - z[k]) * nn[k] + z[k] * h[k];
    }
}

/// Backward of `gru_cell`: `dh` holds dL/dh' on entry and dL/dh (direct path z ⊙ dh') on exit;
/// writes the gradients of the input and hidden projections.
#[inline(always)]
fn gru_cell_backward(
    gates: &[f32],
    ghn: &[f32],
    h: &[f32],
    dhs: &[f32],
    dh: &mut [f32],
    dgi: &mut [f32],
    dgh: &mut [f32],
) {
    let hr = h.len();
    let (r, rest) = gates.split_at(hr);
    let (z, nn) = rest.split_at(hr);
    let (dgi_r, rest) = dgi.split_at_mut(hr);
    let (dgi_z, dgi_n) = rest.split_at_mut(hr);
    let (dgh_r, rest) = dgh.split_at_mut(hr);
    let (dgh_z, dgh_n) = rest.split_at_mut(hr);
    for k in 0..hr {
        let d = dh[k] + dhs[k];
        let dn = d * (1.0 - z[k]);
        let dz = d * (h[k] - nn[k]);
        let dan = dn * (1.0 - nn[k] * nn[k]);
        let dr = dan * ghn[k];
        let dar = dr * r[k] * (1.0 - r[k]);
        let daz = dz * z[k] * (1.0 - z[k]);
        dgi_r[k] = dar;
        dgi_z[k] = daz;
        dgi_n[k] = dan;
        dgh_r[k] = dar;
        dgh_z[k] = daz;
        dgh_n[k] = dan * r[k];
        dh[k] = d * z[k];
    }
}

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
        simd(
            #[inline(always)]
            || self.step_impl(params, g),
        )
    }

    #[inline(always)]
    fn step_impl(&mut self, params: &mut [f32], g: &[f32]) {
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
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / ((*v).sqrt() / c2s + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn tiny(kind: AgentKind) -> QNet {
        QNet::new(NetShape {
            kind,
            input: 5,
            hidden: 6,
            rnn: 4,
            head: 3,
            actions: 3,
        })
    }

    /// Loss = Σ w ⊙ Q over every step; compares analytic and central-difference gradients.
    fn grad_check(kind: AgentKind) {
        let net = tiny(kind);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let p = net.init(&mut rng);
        let (steps, rows) = (4, 3);
        let x: Vec<f32> = (0..steps * rows * 5)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let w: Vec<f32> = (0..steps * rows * 3)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let loss = |p: &[f32]| -> f64 {
            let mut tape = Tape::default();
            let mut q = vec![0.0; steps * rows * 3];
            net.forward(p, &x, steps, rows, None, &mut tape, &mut q);
            q.iter()
                .zip(&w)
                .map(|(a, b)| (*a as f64) * (*b as f64))
                .sum()
        };
        let mut tape = Tape::default();
        let mut q = vec![0.0; steps * rows * 3];
        net.forward(&p, &x, steps, rows, None, &mut tape, &mut q);
        let mut g = vec![0.0; net.n_params()];
        net.backward(&p, &x, &mut tape, &w, &mut g);
        // f32 forward passes: a step of 3e-3 keeps rounding noise near 1e-4; a parameter whose
        // step crosses a ReLU kink can show a larger error, so allow a few of those.
        let eps = 3e-3f32;
        let mut errs = Vec::new();
        for i in 0..net.n_params() {
            let mut pp = p.clone();
            pp[i] += eps;
            let up = loss(&pp);
            pp[i] -= 2.0 * eps;
            let down = loss(&pp);
            let num = (up - down) / (2.0 * eps as f64);
            errs.push((num - g[i] as f64).abs() / (1.0 + num.abs()));
        }
        errs.sort_by(f64::total_cmp);
        let median = errs[errs.len() / 2];
        let p99 = errs[errs.len() * 99 / 100];
        let worst = errs[errs.len() - 1];
        assert!(
            median < 2e-4 && p99 < 2e-3 && worst < 2e-2,
            "{kind:?}: median {median}, p99 {p99}, worst {}",
            errs[errs.len() - 1]
        );
    }

    #[test]
    fn drqn_gradients_match_finite_differences() {
        grad_check(AgentKind::Drqn);
    }

    #[test]
    fn dueling_gradients_match_finite_differences() {
        grad_check(AgentKind::Dueling);
    }

    #[test]
    fn steps_after_the_last_gradient_are_skipped_exactly() {
        // dq zero at the last two steps: the gradient equals that of the shorter unroll
        for kind in [AgentKind::Drqn, AgentKind::Dueling] {
            let net = tiny(kind);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            let p = net.init(&mut rng);
            let (steps, rows) = (5, 2);
            let x: Vec<f32> = (0..steps * rows * 5)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut dq: Vec<f32> = (0..steps * rows * 3)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            dq[(steps - 2) * rows * 3..].fill(0.0);
            let grad = |steps: usize| {
                let mut tape = Tape::default();
                let mut q = vec![0.0; steps * rows * 3];
                net.forward(&p, &x, steps, rows, None, &mut tape, &mut q);
                let mut g = vec![0.0; net.n_params()];
                net.backward(&p, &x, &mut tape, &dq[..steps * rows * 3], &mut g);
                g
            };
            let full = grad(steps);
            assert_eq!(full, grad(steps - 2), "{kind:?}");
            assert!(full.iter().any(|v| *v != 0.0));
        }
    }

    #[test]
    fn wide_vector_gate_math_is_bit_identical_to_plain() {
        let hr = 37;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut v =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-9.0..9.0)).collect() };
        let (gi, gh, h, dhs, dh0) = (v(3 * hr), v(3 * hr), v(hr), v(hr), v(hr));
        let run = |wide: bool| {
            let (mut gates, mut ghn, mut hn) = (vec![0.0; 3 * hr], vec![0.0; hr], vec![0.0; hr]);
            let (mut dh, mut dgi, mut dgh) = (dh0.clone(), vec![0.0; 3 * hr], vec![0.0; 3 * hr]);
            if wide {
                simd(
                    #[inline(always)]
                    || {
                        gru_cell(&gi, &gh, &h, &mut gates, &mut ghn, &mut hn);
                        gru_cell_backward(&gates, &ghn, &h, &dhs, &mut dh, &mut dgi, &mut dgh);
                    },
                );
            } else {
                gru_cell(&gi, &gh, &h, &mut gates, &mut ghn, &mut hn);
                gru_cell_backward(&gates, &ghn, &h, &dhs, &mut dh, &mut dgi, &mut dgh);
            }
            [gates, ghn, hn, dh, dgi, dgh]
        };
        assert_eq!(run(true), run(false));
    }

    #[test]
    fn dueling_advantages_have_zero_mean() {
        // Q − V = A − mean(A): averaging Q over actions gives V exactly.
        let net = tiny(AgentKind::Dueling);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let p = net.init(&mut rng);
        let x: Vec<f32> = (0..2 * 5).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut tape = Tape::default();
        let mut q = vec![0.0; 2 * 3];
        net.forward(&p, &x, 1, 2, None, &mut tape, &mut q);
        for (row, v) in q.chunks_exact(3).zip(&tape.head[2]) {
            let mean = row.iter().sum::<f32>() / 3.0;
            assert!((mean - v).abs() < 1e-5, "mean Q {mean} vs V {v}");
        }
    }

    #[test]
    fn stepping_one_at_a_time_equals_the_unroll() {
        let net = tiny(AgentKind::Drqn);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let p = net.init(&mut rng);
        let (steps, rows) = (3, 2);
        let x: Vec<f32> = (0..steps * rows * 5)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut tape = Tape::default();
        let mut q = vec![0.0; steps * rows * 3];
        net.forward(&p, &x, steps, rows, None, &mut tape, &mut q);
        let mut h = vec![0.0; rows * 4];
        for t in 0..steps {
            let mut t1 = Tape::default();
            let mut q1 = vec![0.0; rows * 3];
            net.forward(
                &p,
                &x[t * rows * 5..(t + 1) * rows * 5],
                1,
                rows,
                Some(&h),
                &mut t1,
                &mut q1,
            );
            h.copy_from_slice(net.last_hidden(&t1));
            for (a, b) in q1.iter().zip(&q[t * rows * 3..(t + 1) * rows * 3]) {
                assert!((a - b).abs() < 1e-6);
            }
        }
    }
}
