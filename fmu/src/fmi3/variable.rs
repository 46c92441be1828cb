//! A model's variables as plain data: what `modelDescription.xml` declares and what the
//! instance checks every get and set against (type, causality, shape, range), and the values
//! themselves (`Store`, one buffer a variable, indexed by value reference).

use serde::{Deserialize, Serialize};

/// The FMI 3.0 types the models here use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Float32,
    Float64,
    Int32,
    UInt64,
    Boolean,
}

impl VarType {
    /// The element name in modelDescription.xml.
    pub fn xml_name(self) -> &'static str {
        match self {
            VarType::Float32 => "Float32",
            VarType::Float64 => "Float64",
            VarType::Int32 => "Int32",
            VarType::UInt64 => "UInt64",
            VarType::Boolean => "Boolean",
        }
    }
}

/// `causality`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Independent,
}

impl Causality {
    pub fn xml_name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Independent => "independent",
        }
    }
}

/// `variability`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn xml_name(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// One variable. Its value reference is its index in the model's list.
#[derive(Debug, Clone, PartialEq)]
pub struct VarSpec {
    pub name: String,
    pub description: String,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    /// Array dimensions (FMI 3.0 `<Dimension start=..>`); empty for a scalar.
    pub dims: Vec<usize>,
    /// Declared range, checked on every set (integers and floats).
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Start value of every element (parameters and inputs; outputs start as the model
    /// computes them at initialisation).
    pub start: Option<f64>,
}

impl VarSpec {
    pub fn new(name: &str, ty: VarType, causality: Causality, description: &str) -> VarSpec {
        let variability = match (causality, ty) {
            (Causality::Parameter, _) => Variability::Fixed,
            (Causality::Independent, _) => Variability::Continuous,
            (_, VarType::Float32 | VarType::Float64) => Variability::Continuous,
            _ => Variability::Discrete,
        };
        VarSpec {
            name: name.into(),
            description: description.into(),
            ty,
            causality,
            variability,
            dims: Vec::new(),
            min: None,
            max: None,
            start: None,
        }
    }

    pub fn dims(mut self, dims: &[usize]) -> VarSpec {
        self.dims = dims.to_vec();
        self
    }

    pub fn range(mut self, min: f64, max: f64) -> VarSpec {
        self.min = Some(min);
        self.max = Some(max);
        self
    }

    pub fn start(mut self, v: f64) -> VarSpec {
        self.start = Some(v);
        self
    }

    pub fn discrete(mut self) -> VarSpec {
        self.variability = Variability::Discrete;
        self
    }

    /// Number of scalar elements.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `[5,46]` or `scalar`, for messages and docs.
    pub fn shape_text(&self) -> String {
        if self.dims.is_empty() {
            "scalar".into()
        } else {
            let d: Vec<String> = self.dims.iter().map(|d| d.to_string()).collect();
            format!("[{}]", d.join(","))
        }
    }
}

/// One variable's values (row-major for arrays).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Buf {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    U64(Vec<u64>),
    Bool(Vec<bool>),
}

/// Every variable's values, indexed by value reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Store {
    pub bufs: Vec<Buf>,
}

impl Store {
    /// Buffers of the right type and size, at each variable's start value (0 without one).
    pub fn new(vars: &[VarSpec]) -> Store {
        let bufs = vars
            .iter()
            .map(|v| {
                let n = v.len();
                let s = v.start.unwrap_or(0.0);
                match v.ty {
                    VarType::Float32 => Buf::F32(vec![s as f32; n]),
                    VarType::Float64 => Buf::F64(vec![s; n]),
                    VarType::Int32 => Buf::I32(vec![s as i32; n]),
                    VarType::UInt64 => Buf::U64(vec![s as u64; n]),
                    VarType::Boolean => Buf::Bool(vec![s != 0.0; n]),
                }
            })
            .collect();
        Store { bufs }
    }

    pub fn f32(&self, vr: usize) -> &[f32] {
        match &self.bufs[vr] {
            Buf::F32(v) => v,
            _ => &[],
        }
    }

    pub fn f64(&self, vr: usize) -> &[f64] {
        match &self.bufs[vr] {
            Buf::F64(v) => v,
            _ => &[],
        }
    }

    pub fn i32(&self, vr: usize) -> &[i32] {
        match &self.bufs[vr] {
            Buf::I32(v) => v,
            _ => &[],
        }
    }

    pub fn u64(&self, vr: usize) -> &[u64] {
        match &self.bufs[vr] {
            Buf::U64(v) => v,
            _ => &[],
        }
    }

    pub fn bool(&self, vr: usize) -> &[bool] {
        match &self.bufs[vr] {
            Buf::Bool(v) => v,
            _ => &[],
        }
    }

    pub fn f32_mut(&mut self, vr: usize) -> &mut [f32] {
        match &mut self.bufs[vr] {
            Buf::F32(v) => v,
            _ => &mut [],
        }
    }

    pub fn f64_mut(&mut self, vr: usize) -> &mut [f64] {
        match &mut self.bufs[vr] {
            Buf::F64(v) => v,
            _ => &mut [],
        }
    }

    pub fn i32_mut(&mut self, vr: usize) -> &mut [i32] {
        match &mut self.bufs[vr] {
            Buf::I32(v) => v,
            _ => &mut [],
        }
    }

    pub fn bool_mut(&mut self, vr: usize) -> &mut [bool] {
        match &mut self.bufs[vr] {
            Buf::Bool(v) => v,
            _ => &mut [],
        }
    }
}
