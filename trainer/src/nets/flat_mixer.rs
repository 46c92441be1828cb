//! The mixer's forward and backward written by hand over `gemm`, on the weights of the candle
//! [`QMixer`](crate::nets::mixer::QMixer) (the reference it is tested against): the learners' hot
//! path. candle's element-wise ops and autograd took 20–60 ms per update on the CPU for this
//! small network; this takes a few.

use candle_core::{Result, Tensor, Var};
use candle_nn::VarMap;
use rayon::prelude::*;

use crate::nets::dense::{Dense, Packer};
use crate::nets::linalg::relu;
use crate::nets::mixer::{sorted_vars, MixerConfig};

/// The mixer's layers in a flat parameter vector (weights `(in, out)`, then biases).
#[derive(Debug, Clone, PartialEq)]
pub struct FlatMixer {
    pub cfg: MixerConfig,
    /// hyper_w1.0, hyper_w1.2, hyper_w_final.0, hyper_w_final.2, hyper_b1, v.0, v.2
    layers: [Dense; 7],
    pub len: usize,
}

const NAMES: [&str; 7] = [
    "hyper_w1.0",
    "hyper_w1.2",
    "hyper_w_final.0",
    "hyper_w_final.2",
    "hyper_b1",
    "v.0",
    "v.2",
];

/// What the backward pass needs from the forward pass.
#[derive(Debug, Default, Clone)]
pub struct MixTape {
    rows: usize,
    a1: Vec<f32>,
    w1: Vec<f32>,
    pre: Vec<f32>,
    hid: Vec<f32>,
    af: Vec<f32>,
    wf: Vec<f32>,
    av: Vec<f32>,
    tmp: Vec<f32>,
}

impl FlatMixer {
    pub fn new(cfg: MixerConfig) -> FlatMixer {
        let (s, h, e, n) = (cfg.state_dim, cfg.hyper_hidden, cfg.embed, cfg.n_agents);
        let dims = [(s, h), (h, e * n), (s, h), (h, e), (s, e), (s, e), (e, 1)];
        let mut packer = Packer::default();
        let layers = dims.map(|(inp, out)| packer.dense(inp, out));
        FlatMixer {
            cfg,
            layers,
            len: packer.len,
        }
    }

    /// The parameters of a candle mixer's variables (Linear weights are `(out, in)`).
    pub fn pack(&self, map: &VarMap) -> Result<Vec<f32>> {
        let vars = sorted_vars(map);
        let get = |name: &str| -> Result<Vec<f32>> {
            let v = vars
                .iter()
                .find(|(n, _)| n == name)
                .ok_or_else(|| candle_core::Error::Msg(format!("mixer variable {name} missing")))?;
            v.1.as_tensor().flatten_all()?.to_vec1::<f32>()
        };
        let mut p = vec![0.0; self.len];
        for (d, name) in self.layers.iter().zip(NAMES) {
            let w = get(&format!("{name}.weight"))?;
            for o in 0..d.out {
                for i in 0..d.inp {
                    p[d.w + i * d.out + o] = w[o * d.inp + i];
                }
            }
            p[d.b..d.b + d.out].copy_from_slice(&get(&format!("{name}.bias"))?);
        }
        Ok(p)
    }

    /// A gradient in this layout as one tensor per variable of `vars` (sorted by name, as
    /// [`sorted_vars`] gives them), on each variable's device.
    pub fn unpack(&self, g: &[f32], vars: &[(String, Var)]) -> Result<Vec<Tensor>> {
        vars.iter()
            .map(|(name, var)| {
                let (layer, part) = name
                    .rsplit_once('.')
                    .ok_or_else(|| candle_core::Error::Msg(format!("mixer variable {name}")))?;
                let k = NAMES
                    .iter()
                    .position(|n| *n == layer)
                    .ok_or_else(|| candle_core::Error::Msg(format!("mixer variable {name}")))?;
                let d = self.layers[k];
                let data: Vec<f32> = if part == "weight" {
                    let mut w = vec![0.0; d.inp * d.out];
                    for o in 0..d.out {
                        for i in 0..d.inp {
                            w[o * d.inp + i] = g[d.w + i * d.out + o];
                        }
                    }
                    w
                } else {
                    g[d.b..d.b + d.out].to_vec()
                };
                Tensor::from_vec(data, var.dims(), var.device())
            })
            .collect()
    }

    /// [`forward`](Self::forward) with the rows split into one block per thread; `tapes`
    /// receives one tape per block for [`backward_par`](Self::backward_par).
    pub fn forward_par(
        &self,
        p: &[f32],
        q: &[f32],
        s: &[f32],
        rows: usize,
        tapes: &mut Vec<MixTape>,
    ) -> Vec<f32> {
        let (n, sd) = (self.cfg.n_agents, self.cfg.state_dim);
        let per = rows.div_ceil(rayon::current_num_threads().max(1)).max(1);
        let blocks = rows.div_ceil(per);
        tapes.resize(blocks, MixTape::default());
        let parts: Vec<Vec<f32>> = tapes
            .par_iter_mut()
            .enumerate()
            .with_max_len(1)
            .map(|(b, tape)| {
                let (lo, hi) = (b * per, ((b + 1) * per).min(rows));
                self.forward(p, &q[lo * n..hi * n], &s[lo * sd..hi * sd], hi - lo, tape)
            })
            .collect();
        parts.concat()
    }

    /// [`backward`](Self::backward) of a [`forward_par`](Self::forward_par): the blocks run in
    /// parallel; their parameter gradients are summed in block order.
    pub fn backward_par(
        &self,
        p: &[f32],
        q: &[f32],
        s: &[f32],
        tapes: &mut [MixTape],
        dqtot: &[f32],
    ) -> (Vec<f32>, Vec<f32>) {
        let (n, sd) = (self.cfg.n_agents, self.cfg.state_dim);
        let mut lo = 0;
        let spans: Vec<(usize, usize)> = tapes
            .iter()
            .map(|t| {
                let span = (lo, lo + t.rows);
                lo += t.rows;
                span
            })
            .collect();
        let parts: Vec<(Vec<f32>, Vec<f32>)> = tapes
            .par_iter_mut()
            .zip(spans)
            .with_max_len(1)
            .map(|(tape, (lo, hi))| {
                self.backward(
                    p,
                    &q[lo * n..hi * n],
                    &s[lo * sd..hi * sd],
                    tape,
                    &dqtot[lo..hi],
                )
            })
            .collect();
        let mut g = vec![0.0; self.len];
        let mut dq = Vec::with_capacity(q.len());
        for (gp, dqp) in parts {
            for (a, b) in g.iter_mut().zip(&gp) {
                *a += b;
            }
            dq.extend_from_slice(&dqp);
        }
        (g, dq)
    }

    /// Q_tot of `rows` rows: `q` is rows × n_agents, `s` rows × state_dim.
    pub fn forward(
        &self,
        p: &[f32],
        q: &[f32],
        s: &[f32],
        rows: usize,
        t: &mut MixTape,
    ) -> Vec<f32> {
        let (n, e, h) = (self.cfg.n_agents, self.cfg.embed, self.cfg.hyper_hidden);
        let [l1a, l1b, lfa, lfb, lb1, lva, lvb] = self.layers;
        t.rows = rows;
        let fill = |v: &mut Vec<f32>, len: usize| {
            v.clear();
            v.resize(len, 0.0);
        };
        fill(&mut t.a1, rows * h);
        l1a.forward(p, s, rows, &mut t.a1);
        relu(&mut t.a1);
        fill(&mut t.w1, rows * n * e);
        l1b.forward(p, &t.a1, rows, &mut t.w1);
        fill(&mut t.pre, rows * e);
        lb1.forward(p, s, rows, &mut t.pre);
        for r in 0..rows {
            let pre = &mut t.pre[r * e..(r + 1) * e];
            for a in 0..n {
                let qa = q[r * n + a];
                let w = &t.w1[(r * n + a) * e..(r * n + a + 1) * e];
                for (x, wv) in pre.iter_mut().zip(w) {
                    *x += qa * wv.abs();
                }
            }
        }
        fill(&mut t.hid, rows * e);
        for (hv, x) in t.hid.iter_mut().zip(&t.pre) {
            *hv = if *x > 0.0 { *x } else { x.exp() - 1.0 };
        }
        fill(&mut t.af, rows * h);
        lfa.forward(p, s, rows, &mut t.af);
        relu(&mut t.af);
        fill(&mut t.wf, rows * e);
        lfb.forward(p, &t.af, rows, &mut t.wf);
        fill(&mut t.av, rows * e);
        lva.forward(p, s, rows, &mut t.av);
        relu(&mut t.av);
        let mut v = vec![0.0; rows];
        lvb.forward(p, &t.av, rows, &mut v);
        for r in 0..rows {
            let hid = &t.hid[r * e..(r + 1) * e];
            let wf = &t.wf[r * e..(r + 1) * e];
            v[r] += hid.iter().zip(wf).map(|(a, b)| a * b.abs()).sum::<f32>();
        }
        v
    }

    /// Gradients of `Σ dqtot · Q_tot` for the forward pass in `t`: the parameters' (this
    /// layout) and the agents' values' (rows × n_agents).
    pub fn backward(
        &self,
        p: &[f32],
        q: &[f32],
        s: &[f32],
        t: &mut MixTape,
        dqtot: &[f32],
    ) -> (Vec<f32>, Vec<f32>) {
        let (n, e, h) = (self.cfg.n_agents, self.cfg.embed, self.cfg.hyper_hidden);
        let [l1a, l1b, lfa, lfb, lb1, lva, lvb] = self.layers;
        let rows = t.rows;
        let mut g = vec![0.0; self.len];
        let mut dq = vec![0.0; rows * n];
        let sign = |x: f32| {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        // V: Q_tot += v.2(relu(v.0(s)))
        let mut dav = vec![0.0; rows * e];
        lvb.backward(p, &mut g, &t.av, dqtot, rows, Some(&mut dav));
        for (d, a) in dav.iter_mut().zip(&t.av) {
            if *a <= 0.0 {
                *d = 0.0;
            }
        }
        lva.backward(p, &mut g, s, &dav, rows, None);
        // Q_tot += Σ_e hid·|wf|: d|wf| = dqtot·hid, dhid = dqtot·|wf|
        let mut dwf = vec![0.0; rows * e];
        let mut dpre = vec![0.0; rows * e];
        for r in 0..rows {
            for k in 0..e {
                let i = r * e + k;
                dwf[i] = dqtot[r] * t.hid[i] * sign(t.wf[i]);
                let dhid = dqtot[r] * t.wf[i].abs();
                // elu'(x) = 1 for x > 0, else exp(x) = elu(x) + 1
                dpre[i] = if t.pre[i] > 0.0 {
                    dhid
                } else {
                    dhid * (t.hid[i] + 1.0)
                };
            }
        }
        let mut daf = vec![0.0; rows * h];
        lfb.backward(p, &mut g, &t.af, &dwf, rows, Some(&mut daf));
        for (d, a) in daf.iter_mut().zip(&t.af) {
            if *a <= 0.0 {
                *d = 0.0;
            }
        }
        lfa.backward(p, &mut g, s, &daf, rows, None);
        // pre = b1(s) + Σ_a q_a·|w1_a|
        lb1.backward(p, &mut g, s, &dpre, rows, None);
        t.tmp.clear();
        t.tmp.resize(rows * n * e, 0.0);
        for r in 0..rows {
            let dp = &dpre[r * e..(r + 1) * e];
            for a in 0..n {
                let j = r * n + a;
                let w = &t.w1[j * e..(j + 1) * e];
                let dw = &mut t.tmp[j * e..(j + 1) * e];
                let qa = q[j];
                let mut acc = 0.0;
                for k in 0..e {
                    acc += w[k].abs() * dp[k];
                    dw[k] = qa * dp[k] * sign(w[k]);
                }
                dq[j] = acc;
            }
        }
        let mut da1 = vec![0.0; rows * h];
        l1b.backward(p, &mut g, &t.a1, &t.tmp, rows, Some(&mut da1));
        for (d, a) in da1.iter_mut().zip(&t.a1) {
            if *a <= 0.0 {
                *d = 0.0;
            }
        }
        l1a.backward(p, &mut g, s, &da1, rows, None);
        (g, dq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::mixer::MixerNet;
    use candle_core::Device;
    use rand::{Rng, SeedableRng};

    #[test]
    fn matches_the_candle_mixer_in_values_and_gradients() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let cfg = MixerConfig {
            n_agents: 3,
            state_dim: 7,
            embed: 6,
            hyper_hidden: 5,
        };
        let net = MixerNet::new(cfg, &Device::Cpu, &mut rng).expect("mixer");
        let rows = 40;
        let q: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-3.0..3.0)).collect();
        let st: Vec<f32> = (0..rows * 7).map(|_| rng.random_range(-2.0..2.0)).collect();
        let dq_tot: Vec<f32> = (0..rows).map(|_| rng.random_range(-1.0..1.0)).collect();
        // candle: autograd of Σ dq_tot · Q_tot
        let qv =
            Var::from_tensor(&Tensor::from_vec(q.clone(), (rows, 3), &Device::Cpu).expect("t"))
                .expect("var");
        let s = Tensor::from_vec(st.clone(), (rows, 7), &Device::Cpu).expect("t");
        let qt = net.mixer.forward(qv.as_tensor(), &s).expect("forward");
        let w = Tensor::from_vec(dq_tot.clone(), rows, &Device::Cpu).expect("t");
        let grads = (&qt * &w)
            .expect("mul")
            .sum_all()
            .expect("sum")
            .backward()
            .expect("bwd");
        let want_q: Vec<f32> = qt.to_vec1().expect("v");
        let want_dq: Vec<f32> = grads
            .get(qv.as_tensor())
            .expect("dq")
            .flatten_all()
            .expect("f")
            .to_vec1()
            .expect("v");
        // by hand
        let flat = FlatMixer::new(cfg);
        let p = flat.pack(&net.map).expect("pack");
        let mut tape = MixTape::default();
        let got_q = flat.forward(&p, &q, &st, rows, &mut tape);
        let (g, got_dq) = flat.backward(&p, &q, &st, &mut tape, &dq_tot);
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs()));
        for (a, b) in got_q.iter().zip(&want_q) {
            assert!(close(*a, *b), "Q_tot {a} vs {b}");
        }
        for (a, b) in got_dq.iter().zip(&want_dq) {
            assert!(close(*a, *b), "dQ {a} vs {b}");
        }
        let vars = sorted_vars(&net.map);
        let ours = flat.unpack(&g, &vars).expect("unpack");
        for ((name, var), t) in vars.iter().zip(&ours) {
            let want: Vec<f32> = grads
                .get(var.as_tensor())
                .expect("grad")
                .flatten_all()
                .expect("f")
                .to_vec1()
                .expect("v");
            let got: Vec<f32> = t.flatten_all().expect("f").to_vec1().expect("v");
            assert_eq!(want.len(), got.len(), "{name}");
            for (a, b) in got.iter().zip(&want) {
                assert!(close(*a, *b), "{name}: {a} vs {b}");
            }
        }
        // the row blocks in parallel give the same values and gradients
        let mut tapes = Vec::new();
        let par_q = flat.forward_par(&p, &q, &st, rows, &mut tapes);
        let (par_g, par_dq) = flat.backward_par(&p, &q, &st, &mut tapes, &dq_tot);
        assert_eq!(par_q, got_q);
        assert_eq!(par_dq, got_dq);
        for (a, b) in par_g.iter().zip(&g) {
            assert!(close(*a, *b), "blocked gradient {a} vs {b}");
        }
        // monotonic: every ∂Q_tot/∂Q_a ≥ 0 for a positive upstream gradient
        let (_, dq_pos) = flat.backward(&p, &q, &st, &mut tape, &vec![1.0; rows]);
        assert!(dq_pos.iter().all(|v| *v >= 0.0));
    }
}
