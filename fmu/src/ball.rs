//! A bouncing ball with a thrust input: the small, non-soccer FMU the server hosting is tested
//! with (docs/fmi.md). Height and velocity integrate with 1 ms semi-implicit Euler steps; at
//! the floor the velocity turns over, scaled by the restitution `e`.

use serde::{Deserialize, Serialize};

use crate::fmi3::{Causality, FmuError, Model, ModelInfo, StepEnd, Store, VarSpec, VarType};

const DT: f64 = 1e-3;

/// Value references.
const G: usize = 1;
const E: usize = 2;
const H0: usize = 3;
const THRUST: usize = 4;
const H: usize = 5;
const V: usize = 6;
const BOUNCES: usize = 7;

/// The ball.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BouncingBall {
    g: f64,
    e: f64,
    h: f64,
    v: f64,
    bounces: i32,
}

impl BouncingBall {
    fn write(&self, store: &mut Store) {
        store.f64_mut(H)[0] = self.h;
        store.f64_mut(V)[0] = self.v;
        store.i32_mut(BOUNCES)[0] = self.bounces;
    }
}

impl Model for BouncingBall {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "bouncing_ball",
            identifier: "bouncing_ball",
            token: "{5ec0c3e7-0002-4b0b-8a11-ba11ba11ba11}",
            description: "A bouncing ball with an upward thrust input (docs/fmi.md)",
            step_size: 0.01,
            stop_time: 3.0,
        }
    }

    fn variables() -> Vec<VarSpec> {
        use Causality::*;
        use VarType::*;
        vec![
            VarSpec::new("time", Float64, Independent, "time in seconds"),
            VarSpec::new("g", Float64, Parameter, "gravity (m/s2)")
                .range(0.0, 100.0)
                .start(9.81),
            VarSpec::new("e", Float64, Parameter, "coefficient of restitution")
                .range(0.0, 1.0)
                .start(0.7),
            VarSpec::new("h0", Float64, Parameter, "initial height (m)")
                .range(0.0, 100.0)
                .start(1.0),
            VarSpec::new("thrust", Float64, Input, "upward acceleration (m/s2)")
                .range(-20.0, 20.0)
                .start(0.0),
            VarSpec::new("h", Float64, Output, "height (m)"),
            VarSpec::new("v", Float64, Output, "velocity (m/s)"),
            VarSpec::new("bounces", Int32, Output, "bounces so far"),
        ]
    }

    fn start(store: &mut Store) -> Result<Self, FmuError> {
        let b = BouncingBall {
            g: store.f64(G)[0],
            e: store.f64(E)[0],
            h: store.f64(H0)[0],
            v: 0.0,
            bounces: 0,
        };
        b.write(store);
        Ok(b)
    }

    fn do_step(&mut self, store: &mut Store, _t: f64, h: f64) -> Result<StepEnd, FmuError> {
        let a = store.f64(THRUST)[0] - self.g;
        let n = (h / DT).ceil().max(1.0) as u64;
        if n > 10_000_000 {
            return Err(FmuError::Step(format!(
                "communicationStepSize {h}: at most 10000 s a step"
            )));
        }
        let dt = h / n as f64;
        for _ in 0..n {
            self.v += a * dt;
            self.h += self.v * dt;
            if self.h <= 0.0 && self.v < 0.0 {
                self.h = 0.0;
                self.v *= -self.e;
                self.bounces += 1;
            }
        }
        self.write(store);
        Ok(StepEnd {
            advanced: h,
            terminate: false,
            early: false,
        })
    }

    fn save(&self) -> Vec<u8> {
        bincode::serialize(self).unwrap_or_default()
    }

    fn load(bytes: &[u8], _store: &Store) -> Result<Self, FmuError> {
        let b: BouncingBall = bincode::deserialize(bytes)
            .map_err(|e| FmuError::Snapshot(format!("corrupt ball state: {e}")))?;
        if ![b.g, b.e, b.h, b.v].iter().all(|x| x.is_finite()) {
            return Err(FmuError::Snapshot(
                "a ball state with a non-finite number".into(),
            ));
        }
        Ok(b)
    }
}
