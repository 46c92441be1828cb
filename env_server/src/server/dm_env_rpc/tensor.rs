//! dm_env_rpc tensors and specs: building them, reading settings, and checking an action
//! against its spec (type, shape with one inferred dimension, broadcasting, bounds), as
//! docs/dm_env_rpc.md describes.

use dm::tensor::Payload;
use dm::tensor_spec::value::Payload as Bound;
use soccer_proto::dm_env_rpc::v1 as dm;

use crate::server::error::ServerError;

fn shape_of(shape: &[usize]) -> Vec<i32> {
    shape.iter().map(|d| *d as i32).collect()
}

pub fn floats(v: Vec<f32>, shape: &[usize]) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Floats(dm::tensor::FloatArray { array: v })),
        shape: shape_of(shape),
    }
}

pub fn int32s(v: Vec<i32>, shape: &[usize]) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Int32s(dm::tensor::Int32Array { array: v })),
        shape: shape_of(shape),
    }
}

pub fn int64s(v: Vec<i64>, shape: &[usize]) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Int64s(dm::tensor::Int64Array { array: v })),
        shape: shape_of(shape),
    }
}

pub fn bools(v: Vec<bool>, shape: &[usize]) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Bools(dm::tensor::BoolArray { array: v })),
        shape: shape_of(shape),
    }
}

/// Bounds of a spec: one value for every element, or one per element.
#[derive(Debug, Clone)]
pub enum Bounds {
    None,
    Float(Vec<f32>, Vec<f32>),
    Int32(i32, i32),
    Int64(i64),
}

/// A spec of `dtype` with `bounds` (`Int64` is a lower bound only).
pub fn spec(name: &str, shape: &[usize], dtype: dm::DataType, bounds: Bounds) -> dm::TensorSpec {
    let float = |v: Vec<f32>| dm::tensor_spec::Value {
        payload: Some(Bound::Floats(dm::tensor::FloatArray { array: v })),
    };
    let (min, max) = match bounds {
        Bounds::None => (None, None),
        Bounds::Float(lo, hi) => (Some(float(lo)), Some(float(hi))),
        Bounds::Int32(lo, hi) => (
            Some(dm::tensor_spec::Value {
                payload: Some(Bound::Int32s(dm::tensor::Int32Array { array: vec![lo] })),
            }),
            Some(dm::tensor_spec::Value {
                payload: Some(Bound::Int32s(dm::tensor::Int32Array { array: vec![hi] })),
            }),
        ),
        Bounds::Int64(lo) => (
            Some(dm::tensor_spec::Value {
                payload: Some(Bound::Int64s(dm::tensor::Int64Array { array: vec![lo] })),
            }),
            None,
        ),
    };
    dm::TensorSpec {
        name: name.into(),
        shape: shape_of(shape),
        dtype: dtype as i32,
        min,
        max,
    }
}

fn payload_name(p: &Option<Payload>) -> &'static str {
    match p {
        None => "no payload",
        Some(Payload::Floats(_)) => "floats",
        Some(Payload::Doubles(_)) => "doubles",
        Some(Payload::Int8s(_)) => "int8s",
        Some(Payload::Int32s(_)) => "int32s",
        Some(Payload::Int64s(_)) => "int64s",
        Some(Payload::Uint8s(_)) => "uint8s",
        Some(Payload::Uint32s(_)) => "uint32s",
        Some(Payload::Uint64s(_)) => "uint64s",
        Some(Payload::Bools(_)) => "bools",
        Some(Payload::Strings(_)) => "strings",
        Some(Payload::Protos(_)) => "protos",
    }
}

fn bad(m: String) -> ServerError {
    ServerError::InvalidArgument(m)
}

/// The `n` values `t` holds for a tensor of `want` shape: the shape must be `want` once its one
/// negative dimension (if any) is inferred from the element count, and the array holds every
/// element or one to broadcast.
pub fn elements<T: Copy>(
    what: &str,
    values: &[T],
    shape: &[i32],
    want: &[usize],
) -> Result<Vec<T>, ServerError> {
    let n: usize = want.iter().product();
    let variable = shape.iter().filter(|d| **d < 0).count();
    if variable > 1 {
        return Err(bad(format!(
            "{what}: shape {shape:?} has {variable} variable dimensions, at most one may be"
        )));
    }
    let known: usize = shape
        .iter()
        .filter(|d| **d >= 0)
        .map(|d| *d as usize)
        .product();
    let resolved: Vec<usize> = shape
        .iter()
        .map(|d| {
            if *d < 0 {
                values.len().checked_div(known).unwrap_or(0)
            } else {
                *d as usize
            }
        })
        .collect();
    if resolved != want {
        return Err(bad(format!(
            "{what}: shape {shape:?}, the spec's is {want:?}"
        )));
    }
    match values.len() {
        l if l == n => Ok(values.to_vec()),
        1 => Ok(vec![values[0]; n]),
        l => Err(bad(format!(
            "{what}: {l} elements for shape {want:?} ({n}, or 1 to broadcast)"
        ))),
    }
}

/// The float elements of an action of `want` shape; any other element type is refused.
pub fn float_elements(what: &str, t: &dm::Tensor, want: &[usize]) -> Result<Vec<f32>, ServerError> {
    match &t.payload {
        Some(Payload::Floats(a)) => elements(what, &a.array, &t.shape, want),
        p => Err(bad(format!(
            "{what}: the spec's type is FLOAT, the tensor holds {}",
            payload_name(p)
        ))),
    }
}

/// The int32 elements of an action of `want` shape; any other element type is refused.
pub fn int32_elements(what: &str, t: &dm::Tensor, want: &[usize]) -> Result<Vec<i32>, ServerError> {
    match &t.payload {
        Some(Payload::Int32s(a)) => elements(what, &a.array, &t.shape, want),
        p => Err(bad(format!(
            "{what}: the spec's type is INT32, the tensor holds {}",
            payload_name(p)
        ))),
    }
}

/// The one element of a setting (a scalar, or a tensor of one element).
fn one<T: Copy>(key: &str, values: &[T]) -> Result<T, ServerError> {
    match values {
        [v] => Ok(*v),
        _ => Err(bad(format!(
            "setting {key:?}: {} elements, a scalar wanted",
            values.len()
        ))),
    }
}

/// A whole-number setting of any integer type, at least 0.
pub fn setting_u64(key: &str, t: &dm::Tensor) -> Result<u64, ServerError> {
    let v: i128 = match &t.payload {
        Some(Payload::Int32s(a)) => one(key, &a.array)? as i128,
        Some(Payload::Int64s(a)) => one(key, &a.array)? as i128,
        Some(Payload::Uint32s(a)) => one(key, &a.array)? as i128,
        Some(Payload::Uint64s(a)) => one(key, &a.array)? as i128,
        Some(Payload::Int8s(a)) => one(key, &a.array)? as i8 as i128,
        Some(Payload::Uint8s(a)) => one(key, &a.array)? as i128,
        p => {
            return Err(bad(format!(
                "setting {key:?}: an integer wanted, got {}",
                payload_name(p)
            )))
        }
    };
    u64::try_from(v).map_err(|_| bad(format!("setting {key:?}: {v} is negative")))
}

/// A whole-number setting that fits a u32 and is above 0.
pub fn setting_positive_u32(key: &str, t: &dm::Tensor) -> Result<u32, ServerError> {
    match setting_u64(key, t)? {
        0 => Err(bad(format!("setting {key:?}: 0, at least 1 wanted"))),
        v => u32::try_from(v).map_err(|_| bad(format!("setting {key:?}: {v} is too large"))),
    }
}

/// A number setting (floating point, or an integer).
pub fn setting_f32(key: &str, t: &dm::Tensor) -> Result<f32, ServerError> {
    let v = match &t.payload {
        Some(Payload::Floats(a)) => one(key, &a.array)?,
        Some(Payload::Doubles(a)) => one(key, &a.array)? as f32,
        Some(
            Payload::Int32s(_) | Payload::Int64s(_) | Payload::Uint32s(_) | Payload::Uint64s(_),
        ) => setting_u64(key, t)? as f32,
        p => {
            return Err(bad(format!(
                "setting {key:?}: a number wanted, got {}",
                payload_name(p)
            )))
        }
    };
    if !v.is_finite() {
        return Err(bad(format!("setting {key:?}: {v} is not finite")));
    }
    Ok(v)
}

pub fn setting_bool(key: &str, t: &dm::Tensor) -> Result<bool, ServerError> {
    match &t.payload {
        Some(Payload::Bools(a)) => one(key, &a.array),
        p => Err(bad(format!(
            "setting {key:?}: a bool wanted, got {}",
            payload_name(p)
        ))),
    }
}

pub fn setting_str<'a>(key: &str, t: &'a dm::Tensor) -> Result<&'a str, ServerError> {
    match &t.payload {
        Some(Payload::Strings(a)) if a.array.len() == 1 => Ok(&a.array[0]),
        p => Err(bad(format!(
            "setting {key:?}: a string wanted, got {}",
            match p {
                Some(Payload::Strings(a)) => format!("{} strings", a.array.len()),
                p => payload_name(p).to_string(),
            }
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shape_is_matched_broadcast_and_inferred() {
        let want = [5usize];
        assert_eq!(
            elements("a", &[1, 2, 3, 4, 5], &[5], &want).unwrap(),
            vec![1, 2, 3, 4, 5]
        );
        assert_eq!(elements("a", &[7], &[5], &want).unwrap(), vec![7; 5]);
        assert_eq!(
            elements("a", &[1, 2, 3, 4, 5], &[-1], &want).unwrap().len(),
            5
        );
        // an extra dimension, a wrong count, two variable dimensions
        assert!(elements("a", &[1, 2, 3, 4, 5], &[5, 1], &want).is_err());
        assert!(elements("a", &[1, 2, 3], &[5], &want).is_err());
        let want2 = [5usize, 6];
        assert!(elements("a", &[0.0f32; 30], &[-1, -1], &want2).is_err());
        assert_eq!(
            elements("a", &[0.0f32; 30], &[-1, 6], &want2)
                .unwrap()
                .len(),
            30
        );
        assert!(elements("a", &[0.0f32; 30], &[], &want2).is_err());
    }

    #[test]
    fn settings_name_their_key_when_refused() {
        let e = setting_u64("seed", &floats(vec![1.5], &[])).unwrap_err();
        assert!(e.to_string().contains("\"seed\""), "{e}");
        let e = setting_positive_u32("frame_skip", &int64s(vec![0], &[])).unwrap_err();
        assert!(e.to_string().contains("frame_skip"), "{e}");
        assert_eq!(setting_u64("seed", &int64s(vec![7], &[])).unwrap(), 7);
        assert!(setting_u64("seed", &int64s(vec![-7], &[])).is_err());
        assert!(setting_f32("reward.score", &floats(vec![f32::NAN], &[])).is_err());
    }
}
