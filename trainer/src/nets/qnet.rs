//! The recurrent Q network of docs/trainer.md, written by hand over `linalg::matmul`: forward
//! through time and backpropagation through time, over one flat parameter vector.
//!
//! Why by hand: autograd over the 41-step unroll in candle 0.11 took 850-1100 ms per paper-shaped
//! update on this machine (5-6× PyTorch). Here the layers before the GRU and the GRU's input
//! projection are single GEMMs over every row and step; only `h·W_hh` and the gate math run
//! inside the time loop. A finite-difference test checks the gradients.
//!
//! Layout: inputs are time-major, `(steps, rows, input)`; a row is one agent of one window.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::nets::dense::{one_hot_tail, Dense, Packer};
use crate::nets::gru::gru_cell;
use crate::nets::linalg::{add_bias_relu, relu, simd};

mod backward;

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
    /// Whether the activations of every step are kept (else only the last block's).
    kept: bool,
    trunk: Vec<Vec<f32>>,
    /// The input projections of one block of steps.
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
    /// W_hhᵀ for the backward pass's steps.
    w_hh_t: Vec<f32>,
    /// Each row's hot input column (the one-hot last action), see [`one_hot_tail`].
    hot: Vec<u32>,
}

/// Rows (steps × rows of a step) of one block of the forward pass: its activations, about 1 MB,
/// stay in a core's L2 cache.
const BLOCK_ROWS: usize = 256;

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
    /// initial hidden state (zero if None). Writes Q values `(steps, rows, actions)` into `q` and
    /// keeps in `tape` what [`backward`](Self::backward) needs.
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
        self.run(p, x, steps, rows, h0, tape, q, true);
    }

    /// The Q values alone (a target network's): the same numbers as [`forward`](Self::forward),
    /// but no activations are kept, so the whole pass stays in the core's cache.
    pub fn forward_values(
        &self,
        p: &[f32],
        x: &[f32],
        steps: usize,
        rows: usize,
        tape: &mut Tape,
        q: &mut [f32],
    ) {
        self.run(p, x, steps, rows, None, tape, q, false);
    }

    /// The forward pass in blocks of steps of about [`BLOCK_ROWS`] rows: the layers before the
    /// recurrence run as one GEMM per block, and the block's GRU steps consume their input
    /// projections while these are still in cache. With `keep`, activations go to the tape at
    /// their step's place; without, every block reuses the same scratch.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        p: &[f32],
        x: &[f32],
        steps: usize,
        rows: usize,
        h0: Option<&[f32]>,
        tape: &mut Tape,
        q: &mut [f32],
        keep: bool,
    ) {
        let s = &self.shape;
        let l = &self.layout;
        let n = steps * rows;
        let hr = s.rnn;
        let a = s.actions;
        tape.steps = steps;
        tape.rows = rows;
        tape.kept = keep;
        if n == 0 {
            return;
        }
        let bs = (BLOCK_ROWS / rows).clamp(1, steps);
        let kept = |width: usize| if keep { n * width } else { bs * rows * width };
        let nt = l.trunk.len();
        tape.trunk.resize(nt, Vec::new());
        for (t, d) in tape.trunk.iter_mut().zip(&l.trunk) {
            resize(t, kept(d.out));
        }
        tape.head.resize(3, Vec::new());
        if s.kind == AgentKind::Dueling {
            resize(&mut tape.head[0], kept(s.head));
            resize(&mut tape.head[1], kept(s.head));
            resize(&mut tape.head[2], kept(1));
        }
        resize(&mut tape.gi, bs * rows * 3 * hr);
        resize(&mut tape.gates, kept(3 * hr));
        resize(&mut tape.ghn, kept(hr));
        resize(
            &mut tape.h,
            if keep { steps + 1 } else { bs + 1 } * rows * hr,
        );
        resize(&mut tape.gh, rows * 3 * hr);
        match h0 {
            Some(h0) => tape.h[..rows * hr].copy_from_slice(&h0[..rows * hr]),
            None => tape.h[..rows * hr].fill(0.0),
        }
        // the GRU's biases are added in the gate loop
        let (bi, bh) = (l.gru_i.b(p), l.gru_h.b(p));
        for t0 in (0..steps).step_by(bs) {
            let t1 = (t0 + bs).min(steps);
            let m = (t1 - t0) * rows;
            // this block's first row in the kept arrays, and its first hidden state in `h`
            let (off, h_at) = if keep { (t0 * rows, t0) } else { (0, 0) };
            for i in 0..nt {
                let d = l.trunk[i];
                let (before, rest) = tape.trunk.split_at_mut(i);
                let out = &mut rest[0][off * d.out..(off + m) * d.out];
                let input: &[f32] = if i == 0 {
                    &x[t0 * rows * s.input..t1 * rows * s.input]
                } else {
                    let w = l.trunk[i - 1].out;
                    &before[i - 1][off * w..(off + m) * w]
                };
                if i == 0 && one_hot_tail(input, m, s.input, s.actions, &mut tape.hot) {
                    d.forward_one_hot(p, input, m, s.actions, &tape.hot, out);
                } else {
                    d.forward_nobias(p, input, m, out);
                }
                simd(
                    #[inline(always)]
                    || add_bias_relu(out, d.b(p)),
                );
            }
            let w = l.trunk[nt - 1].out;
            l.gru_i.forward_nobias(
                p,
                &tape.trunk[nt - 1][off * w..(off + m) * w],
                m,
                &mut tape.gi,
            );
            for t in t0..t1 {
                let (k, ht) = (t - t0, h_at + t - t0);
                let (hprev_all, hnext_all) = tape.h.split_at_mut((ht + 1) * rows * hr);
                let hprev = &hprev_all[ht * rows * hr..];
                l.gru_h.forward_nobias(p, hprev, rows, &mut tape.gh);
                let gi = &tape.gi[k * rows * 3 * hr..(k + 1) * rows * 3 * hr];
                let g0 = off + k * rows;
                let gates = &mut tape.gates[g0 * 3 * hr..(g0 + rows) * 3 * hr];
                let ghn = &mut tape.ghn[g0 * hr..(g0 + rows) * hr];
                let hnext = &mut hnext_all[..rows * hr];
                let gh = &tape.gh;
                simd(
                    #[inline(always)]
                    || {
                        for r in 0..rows {
                            gru_cell(
                                &gi[r * 3 * hr..(r + 1) * 3 * hr],
                                &gh[r * 3 * hr..(r + 1) * 3 * hr],
                                bi,
                                bh,
                                &hprev[r * hr..(r + 1) * hr],
                                &mut gates[r * 3 * hr..(r + 1) * 3 * hr],
                                &mut ghn[r * hr..(r + 1) * hr],
                                &mut hnext[r * hr..(r + 1) * hr],
                            );
                        }
                    },
                );
            }
            let hs = &tape.h[(h_at + 1) * rows * hr..(h_at + 1) * rows * hr + m * hr];
            let qb = &mut q[t0 * rows * a..t1 * rows * a];
            match s.kind {
                AgentKind::Drqn => l.head[0].forward(p, hs, m, qb),
                AgentKind::Dueling => {
                    let (v1d, v2d, a1d, a2d) = (l.head[0], l.head[1], l.head[2], l.head[3]);
                    let (v1s, rest) = tape.head.split_at_mut(1);
                    let (a1s, vs) = rest.split_at_mut(1);
                    let v1 = &mut v1s[0][off * s.head..(off + m) * s.head];
                    let a1 = &mut a1s[0][off * s.head..(off + m) * s.head];
                    let v = &mut vs[0][off..off + m];
                    v1d.forward(p, hs, m, v1);
                    relu(v1);
                    a1d.forward(p, hs, m, a1);
                    relu(a1);
                    v2d.forward(p, v1, m, v);
                    a2d.forward(p, a1, m, qb);
                    for (row, vv) in qb.chunks_exact_mut(a).zip(v.iter()) {
                        let mean = row.iter().sum::<f32>() / a as f32;
                        for x in row.iter_mut() {
                            *x += vv - mean;
                        }
                    }
                }
            }
            if !keep {
                // the block's last hidden state starts the next block
                tape.h
                    .copy_within((t1 - t0) * rows * hr..(t1 - t0 + 1) * rows * hr, 0);
            }
        }
    }

    /// The hidden state after the last step of the forward pass in `tape`, `(rows, rnn)`.
    pub fn last_hidden<'a>(&self, tape: &'a Tape) -> &'a [f32] {
        let hr = self.shape.rnn;
        let at = if tape.kept { tape.steps } else { 0 };
        &tape.h[at * tape.rows * hr..(at + 1) * tape.rows * hr]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::dense::NOT_HOT;
    use crate::nets::gru::gru_cell_backward;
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

    /// A tiny network, its parameters and `steps × rows` inputs from `seed`; the RNG goes on
    /// for whatever else a test draws.
    fn fixture(
        kind: AgentKind,
        seed: u64,
        steps: usize,
        rows: usize,
    ) -> (QNet, rand_chacha::ChaCha8Rng, Vec<f32>, Vec<f32>) {
        let net = tiny(kind);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let p = net.init(&mut rng);
        let x = uniform(&mut rng, steps * rows * net.shape.input);
        (net, rng, p, x)
    }

    /// `n` values uniform in [-1, 1).
    fn uniform(rng: &mut impl Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    /// A kept forward pass: its tape and Q values.
    fn unroll(
        net: &QNet,
        p: &[f32],
        x: &[f32],
        steps: usize,
        rows: usize,
        h0: Option<&[f32]>,
    ) -> (Tape, Vec<f32>) {
        let mut tape = Tape::default();
        let mut q = vec![0.0; steps * rows * net.shape.actions];
        net.forward(p, x, steps, rows, h0, &mut tape, &mut q);
        (tape, q)
    }

    /// Stepping one step at a time from the carried hidden state gives the unroll's values.
    fn assert_stepping_equals_unroll(net: &QNet, p: &[f32], x: &[f32], steps: usize, rows: usize) {
        let (a, inp) = (net.shape.actions, net.shape.input);
        let (_, q) = unroll(net, p, x, steps, rows, None);
        let mut h = vec![0.0; rows * net.shape.rnn];
        for t in 0..steps {
            let (t1, q1) = unroll(
                net,
                p,
                &x[t * rows * inp..(t + 1) * rows * inp],
                1,
                rows,
                Some(&h),
            );
            h.copy_from_slice(net.last_hidden(&t1));
            for (u, v) in q1.iter().zip(&q[t * rows * a..(t + 1) * rows * a]) {
                assert!(
                    (u - v).abs() < 1e-6,
                    "{:?} step {t}: {u} vs {v}",
                    net.shape.kind
                );
            }
        }
    }

    /// Loss = Σ w ⊙ Q over every step; compares analytic and central-difference gradients.
    fn grad_check(kind: AgentKind) {
        let (steps, rows) = (4, 3);
        let (net, mut rng, p, x) = fixture(kind, 1, steps, rows);
        let w = uniform(&mut rng, steps * rows * 3);
        let loss = |p: &[f32]| -> f64 {
            let (_, q) = unroll(&net, p, &x, steps, rows, None);
            q.iter()
                .zip(&w)
                .map(|(a, b)| (*a as f64) * (*b as f64))
                .sum()
        };
        let (mut tape, _) = unroll(&net, &p, &x, steps, rows, None);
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
            let (steps, rows) = (5, 2);
            let (net, mut rng, p, x) = fixture(kind, 5, steps, rows);
            let mut dq = uniform(&mut rng, steps * rows * 3);
            dq[(steps - 2) * rows * 3..].fill(0.0);
            let grad = |steps: usize| {
                let (mut tape, _) = unroll(&net, &p, &x, steps, rows, None);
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
        let (bi, bh) = (v(3 * hr), v(3 * hr));
        let run = |wide: bool| {
            let (mut gates, mut ghn, mut hn) = (vec![0.0; 3 * hr], vec![0.0; hr], vec![0.0; hr]);
            let (mut dh, mut dgi, mut dgh) = (dh0.clone(), vec![0.0; 3 * hr], vec![0.0; 3 * hr]);
            let (mut dbi, mut dbh) = (vec![0.5; 3 * hr], vec![0.5; 3 * hr]);
            if wide {
                simd(
                    #[inline(always)]
                    || {
                        gru_cell(&gi, &gh, &bi, &bh, &h, &mut gates, &mut ghn, &mut hn);
                        gru_cell_backward(
                            &gates, &ghn, &h, &dhs, &mut dh, &mut dgi, &mut dgh, &mut dbi, &mut dbh,
                        );
                    },
                );
            } else {
                gru_cell(&gi, &gh, &bi, &bh, &h, &mut gates, &mut ghn, &mut hn);
                gru_cell_backward(
                    &gates, &ghn, &h, &dhs, &mut dh, &mut dgi, &mut dgh, &mut dbi, &mut dbh,
                );
            }
            [gates, ghn, hn, dh, dgi, dgh, dbi, dbh]
        };
        assert_eq!(run(true), run(false));
    }

    #[test]
    fn blocked_forward_equals_stepping_and_values_only_equals_kept() {
        // 100 rows: blocks of 2 steps, so 7 steps take 4 blocks (the last one short)
        for kind in [AgentKind::Drqn, AgentKind::Dueling] {
            let (steps, rows) = (7, 100);
            let (net, _, p, x) = fixture(kind, 7, steps, rows);
            let (tape, q) = unroll(&net, &p, &x, steps, rows, None);
            let mut values = Tape::default();
            let mut qv = vec![0.0; steps * rows * 3];
            net.forward_values(&p, &x, steps, rows, &mut values, &mut qv);
            assert_eq!(q, qv, "{kind:?}");
            assert_eq!(net.last_hidden(&tape), net.last_hidden(&values));
            assert_stepping_equals_unroll(&net, &p, &x, steps, rows);
        }
    }

    #[test]
    fn one_hot_inputs_give_the_full_products_numbers() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // 600 rows: the dW product runs over three k blocks
        let (obs, tail, out, rows) = (7, 5, 32, 600);
        let d = Packer::default().dense(obs + tail, out);
        let p = uniform(&mut rng, obs * out + tail * out + out);
        let mut x = uniform(&mut rng, rows * (obs + tail));
        for (r, row) in x.chunks_exact_mut(obs + tail).enumerate() {
            row[obs..].fill(0.0);
            if r % 4 != 0 {
                row[obs + (r * 7) % tail] = 1.0;
            }
        }
        let mut hot = Vec::new();
        assert!(one_hot_tail(&x, rows, obs + tail, tail, &mut hot));
        assert_eq!((hot[0], hot[1]), (NOT_HOT, 2));
        let (mut y1, mut y2) = (vec![0.0; rows * out], vec![0.0; rows * out]);
        d.forward_nobias(&p, &x, rows, &mut y1);
        d.forward_one_hot(&p, &x, rows, tail, &hot, &mut y2);
        let dy = uniform(&mut rng, rows * out);
        let (mut g1, mut g2) = (uniform(&mut rng, p.len()), Vec::new());
        g2.clone_from(&g1);
        d.backward_nobias(&p, &mut g1, &x, &dy, rows, None);
        d.backward_one_hot_weights(&mut g2, &x, &dy, rows, tail, &hot);
        if crate::nets::linalg::own_kernel() {
            // the same sums in the same order
            assert_eq!((&y1, &g1), (&y2, &g2));
        }
        for (a, b) in y1.iter().zip(&y2).chain(g1.iter().zip(&g2)) {
            assert!((a - b).abs() < 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
        }
        // anything but a one-hot takes the full product
        x[obs + 1] = 0.5;
        assert!(!one_hot_tail(&x, rows, obs + tail, tail, &mut hot));
        x[obs + 1] = 1.0;
        x[obs + 2] = 1.0;
        assert!(!one_hot_tail(&x, rows, obs + tail, tail, &mut hot));
    }

    #[test]
    fn dueling_advantages_have_zero_mean() {
        // Q − V = A − mean(A): averaging Q over actions gives V exactly.
        let (net, _, p, x) = fixture(AgentKind::Dueling, 2, 1, 2);
        let (tape, q) = unroll(&net, &p, &x, 1, 2, None);
        for (row, v) in q.chunks_exact(3).zip(&tape.head[2]) {
            let mean = row.iter().sum::<f32>() / 3.0;
            assert!((mean - v).abs() < 1e-5, "mean Q {mean} vs V {v}");
        }
    }

    #[test]
    fn stepping_one_at_a_time_equals_the_unroll() {
        let (steps, rows) = (3, 2);
        let (net, _, p, x) = fixture(AgentKind::Drqn, 3, steps, rows);
        assert_stepping_equals_unroll(&net, &p, &x, steps, rows);
    }
}
