//! Named tensors: what the learners save their weights and optimizer moments into and load them
//! from, and what the store writes to disk as safetensors (below both, so that neither points up).

use std::collections::HashMap;

use candle_core::{Device, Tensor};

/// Named tensors of a checkpoint.
#[derive(Debug, Default)]
pub struct TensorDict(pub HashMap<String, Tensor>);

impl TensorDict {
    pub fn put_vec(&mut self, name: impl Into<String>, v: &[f32]) -> crate::Result<()> {
        self.0
            .insert(name.into(), Tensor::from_slice(v, v.len(), &Device::Cpu)?);
        Ok(())
    }

    pub fn put(&mut self, name: impl Into<String>, t: &Tensor) {
        self.0.insert(name.into(), t.clone());
    }

    pub fn get(&self, name: &str) -> crate::Result<&Tensor> {
        self.0
            .get(name)
            .ok_or_else(|| crate::Error::Tensors(format!("tensor `{name}` is missing")))
    }

    /// A flat f32 vector of the expected length.
    pub fn get_vec(&self, name: &str, len: usize) -> crate::Result<Vec<f32>> {
        let v: Vec<f32> = self.get(name)?.flatten_all()?.to_vec1()?;
        if v.len() != len {
            return Err(crate::Error::Tensors(format!(
                "tensor `{name}` has {} values, this network needs {len}",
                v.len()
            )));
        }
        Ok(v)
    }
}
