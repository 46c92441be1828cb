//! The monotonic hypernetwork mixer (QMIX-style, docs/trainer.md) in candle: |W| from
//! hypernetworks conditioned on the global state, so ∂Q_tot/∂Q_a ≥ 0.

use candle_core::{DType, Device, Result, Tensor, Var};
use candle_nn::{Linear, Module, VarBuilder, VarMap};
use rand::Rng;

/// Sizes of a mixer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixerConfig {
    pub n_agents: usize,
    pub state_dim: usize,
    pub embed: usize,
    pub hyper_hidden: usize,
}

/// Q_tot = elu(q·|W1(s)| + b1(s))·|W_f(s)| + V(s).
#[derive(Debug)]
pub struct QMixer {
    pub cfg: MixerConfig,
    hyper_w1: (Linear, Linear),
    hyper_wf: (Linear, Linear),
    hyper_b1: Linear,
    v: (Linear, Linear),
}

fn linear(inp: usize, out: usize, vb: VarBuilder) -> Result<Linear> {
    candle_nn::linear(inp, out, vb)
}

impl QMixer {
    pub fn new(cfg: MixerConfig, vb: VarBuilder) -> Result<QMixer> {
        let (s, h, e, n) = (cfg.state_dim, cfg.hyper_hidden, cfg.embed, cfg.n_agents);
        Ok(QMixer {
            cfg,
            hyper_w1: (
                linear(s, h, vb.pp("hyper_w1.0"))?,
                linear(h, e * n, vb.pp("hyper_w1.2"))?,
            ),
            hyper_wf: (
                linear(s, h, vb.pp("hyper_w_final.0"))?,
                linear(h, e, vb.pp("hyper_w_final.2"))?,
            ),
            hyper_b1: linear(s, e, vb.pp("hyper_b1"))?,
            v: (linear(s, e, vb.pp("v.0"))?, linear(e, 1, vb.pp("v.2"))?),
        })
    }

    /// qs: (rows, n_agents), states: (rows, state_dim) → (rows,)
    pub fn forward(&self, qs: &Tensor, states: &Tensor) -> Result<Tensor> {
        let rows = qs.dim(0)?;
        let (n, e) = (self.cfg.n_agents, self.cfg.embed);
        let w1 = self
            .hyper_w1
            .1
            .forward(&self.hyper_w1.0.forward(states)?.relu()?)?
            .abs()?
            .reshape((rows, n, e))?;
        let b1 = self.hyper_b1.forward(states)?.reshape((rows, 1, e))?;
        // Batched (1×n)·(n×e) products as broadcast multiply and sum: candle's batched matmul
        // over thousands of tiny matrices is slow on the CPU.
        let hidden = qs
            .reshape((rows, n, 1))?
            .broadcast_mul(&w1)?
            .sum(1)?
            .reshape((rows, 1, e))?;
        let hidden = hidden.broadcast_add(&b1)?.elu(1.0)?.reshape((rows, e))?;
        let wf = self
            .hyper_wf
            .1
            .forward(&self.hyper_wf.0.forward(states)?.relu()?)?
            .abs()?;
        let v = self
            .v
            .1
            .forward(&self.v.0.forward(states)?.relu()?)?
            .reshape(rows)?;
        (hidden * wf)?.sum(1)? + v
    }
}

/// The variables of `map`, sorted by name (a VarMap's own order is a hash order).
pub fn sorted_vars(map: &VarMap) -> Vec<(String, Var)> {
    let data = map.data().lock().map(|d| {
        d.iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect::<Vec<_>>()
    });
    let mut vars = data.unwrap_or_default();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars
}

/// Re-initialises every variable of `map` from `rng` (PyTorch's uniform ±1/√fan_in): candle's
/// own initialisers cannot be seeded on the CPU.
pub fn seeded_init(map: &VarMap, rng: &mut impl Rng) -> Result<()> {
    for (name, var) in sorted_vars(map) {
        let dims = var.dims().to_vec();
        let fan_in = if name.ends_with("weight") && dims.len() == 2 {
            dims[1]
        } else {
            0
        };
        // a bias takes the fan-in of its weight: find it from the sibling's shape
        let fan_in = if fan_in > 0 {
            fan_in
        } else {
            let w = name.trim_end_matches("bias").to_string() + "weight";
            sorted_vars(map)
                .iter()
                .find(|(n, _)| *n == w)
                .map(|(_, v)| v.dims()[1])
                .unwrap_or(1)
        };
        let bound = 1.0 / (fan_in as f32).sqrt();
        let n: usize = dims.iter().product();
        let data: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
        var.set(&Tensor::from_vec(data, dims.as_slice(), var.device())?)?;
    }
    Ok(())
}

/// Copies every variable of `src` into the same-named variable of `dst`.
pub fn copy_vars(src: &VarMap, dst: &VarMap) -> Result<()> {
    let dst_vars = sorted_vars(dst);
    for ((sn, sv), (dn, dv)) in sorted_vars(src).iter().zip(dst_vars.iter()) {
        debug_assert_eq!(sn, dn);
        dv.set(sv.as_tensor())?;
    }
    Ok(())
}

/// A mixer with its own variables (online or target).
pub struct MixerNet {
    pub map: VarMap,
    pub mixer: QMixer,
}

impl std::fmt::Debug for MixerNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MixerNet")
            .field("cfg", &self.mixer.cfg)
            .finish_non_exhaustive()
    }
}

impl MixerNet {
    pub fn new(cfg: MixerConfig, device: &Device, rng: &mut impl Rng) -> Result<MixerNet> {
        let map = VarMap::new();
        let vb = VarBuilder::from_varmap(&map, DType::F32, device);
        let mixer = QMixer::new(cfg, vb)?;
        seeded_init(&map, rng)?;
        Ok(MixerNet { map, mixer })
    }
}

/// Adam (no weight decay) over candle variables, with moments that a checkpoint can hold
/// (candle-nn's AdamW keeps its moments private).
#[derive(Debug, Clone)]
pub struct TensorAdam {
    pub lr: f64,
    pub t: u64,
    pub m: Vec<Tensor>,
    pub v: Vec<Tensor>,
}

impl TensorAdam {
    pub fn new(vars: &[Var], lr: f64) -> Result<TensorAdam> {
        let m = vars
            .iter()
            .map(|v| v.as_tensor().zeros_like())
            .collect::<Result<Vec<_>>>()?;
        Ok(TensorAdam {
            lr,
            t: 0,
            v: m.clone(),
            m,
        })
    }

    /// One step with gradients `grads[i]` for `vars[i]`, each scaled by `scale`.
    pub fn step(&mut self, vars: &[Var], grads: &[Tensor], scale: f64) -> Result<()> {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
        self.t += 1;
        let c1 = 1.0 - b1.powi(self.t as i32);
        let c2 = 1.0 - b2.powi(self.t as i32);
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            let g = (g * scale)?;
            self.m[i] = ((&self.m[i] * b1)? + (&g * (1.0 - b1))?)?;
            self.v[i] = ((&self.v[i] * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let update = ((&self.m[i] / c1)? / ((&self.v[i] / c2)?.sqrt()? + eps)?)?;
            var.set(&(var.as_tensor() - (update * self.lr)?)?)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mixer_is_monotonic_in_every_agent_q() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let cfg = MixerConfig {
            n_agents: 5,
            state_dim: 7,
            embed: 8,
            hyper_hidden: 8,
        };
        let net = MixerNet::new(cfg, &Device::Cpu, &mut rng).expect("mixer");
        let rows = 200;
        let qs: Vec<f32> = (0..rows * 5)
            .map(|_| rng.random_range(-10.0..10.0))
            .collect();
        let st: Vec<f32> = (0..rows * 7).map(|_| rng.random_range(-2.0..2.0)).collect();
        let qs = Var::from_tensor(&Tensor::from_vec(qs, (rows, 5), &Device::Cpu).expect("t"))
            .expect("var");
        let st = Tensor::from_vec(st, (rows, 7), &Device::Cpu).expect("t");
        let qtot = net.mixer.forward(qs.as_tensor(), &st).expect("forward");
        let grads = qtot.sum_all().expect("sum").backward().expect("backward");
        let g: Vec<f32> = grads
            .get(qs.as_tensor())
            .expect("grad")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("vec");
        assert!(g.iter().all(|v| *v >= 0.0), "a negative ∂Q_tot/∂Q_a");
        assert!(g.iter().any(|v| *v > 0.0));
    }

    #[test]
    fn seeded_init_is_reproducible() {
        let cfg = MixerConfig {
            n_agents: 3,
            state_dim: 4,
            embed: 4,
            hyper_hidden: 4,
        };
        let a = MixerNet::new(
            cfg,
            &Device::Cpu,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        )
        .expect("mixer");
        let b = MixerNet::new(
            cfg,
            &Device::Cpu,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        )
        .expect("mixer");
        for ((_, x), (_, y)) in sorted_vars(&a.map).iter().zip(sorted_vars(&b.map).iter()) {
            let x: Vec<f32> = x.flatten_all().expect("f").to_vec1().expect("v");
            let y: Vec<f32> = y.flatten_all().expect("f").to_vec1().expect("v");
            assert_eq!(x, y);
        }
    }
}
