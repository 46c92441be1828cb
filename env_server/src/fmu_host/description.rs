//! The parts of an FMU's modelDescription.xml the server needs (FMI 3.0 Co-Simulation): the
//! library's name, the instantiation token, the default experiment and every variable's name,
//! value reference, type, causality, shape and range. Anything else the FMU declares is read
//! past; a document that is not FMI 3.0 Co-Simulation, or a variable of a type the server
//! cannot serve, is refused with what was found.

use super::error::FmuHostError;

/// The FMI 3.0 types the server serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostType {
    Float32,
    Float64,
    Int32,
    UInt64,
    Boolean,
}

/// `causality` values the server tells apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostCausality {
    Parameter,
    Input,
    Output,
    Other,
}

/// One variable.
#[derive(Debug, Clone, PartialEq)]
pub struct HostVar {
    pub name: String,
    pub vr: u32,
    pub ty: HostType,
    pub causality: HostCausality,
    /// Array dimensions (fixed `start` sizes only); empty for a scalar.
    pub dims: Vec<usize>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl HostVar {
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What the server reads of a model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Description {
    pub model_name: String,
    pub identifier: String,
    pub token: String,
    pub step_size: f64,
    pub stop_time: Option<f64>,
    pub vars: Vec<HostVar>,
}

/// Elements past this many per array dimension product are refused (a hostile description
/// must not make the server allocate without bound).
pub const MAX_ELEMENTS: usize = 1 << 20;

fn bad(m: String) -> FmuHostError {
    FmuHostError::Malformed(m)
}

fn float_attr(n: roxmltree::Node, key: &str) -> Result<Option<f64>, FmuHostError> {
    match n.attribute(key) {
        None => Ok(None),
        Some(s) => s.trim().parse::<f64>().map(Some).map_err(|_| {
            bad(format!(
                "attribute {key}={s:?} of <{}> is not a number",
                n.tag_name().name()
            ))
        }),
    }
}

/// Parses `xml`.
pub fn parse(xml: &str) -> Result<Description, FmuHostError> {
    let doc = roxmltree::Document::parse(xml)
        .map_err(|e| bad(format!("modelDescription.xml is not XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "fmiModelDescription" {
        return Err(bad(format!(
            "the root element is <{}>, not <fmiModelDescription>",
            root.tag_name().name()
        )));
    }
    let version = root.attribute("fmiVersion").unwrap_or("");
    if !version.starts_with("3.") {
        return Err(bad(format!(
            "fmiVersion {version:?}: only FMI 3.0 FMUs are served"
        )));
    }
    let cs = root
        .children()
        .find(|c| c.has_tag_name("CoSimulation"))
        .ok_or_else(|| bad("no <CoSimulation>: only Co-Simulation FMUs are served".into()))?;
    let identifier = cs
        .attribute("modelIdentifier")
        .ok_or_else(|| bad("<CoSimulation> has no modelIdentifier".into()))?;
    if identifier.is_empty()
        || !identifier
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        return Err(bad(format!(
            "modelIdentifier {identifier:?}: letters, digits and '_' only"
        )));
    }
    let experiment = root
        .children()
        .find(|c| c.has_tag_name("DefaultExperiment"));
    let step_size = match experiment {
        Some(e) => float_attr(e, "stepSize")?,
        None => None,
    }
    .ok_or_else(|| bad("no DefaultExperiment stepSize: the server steps by it".into()))?;
    if !(step_size.is_finite() && step_size > 0.0) {
        return Err(bad(format!(
            "DefaultExperiment stepSize {step_size}: positive wanted"
        )));
    }
    let stop_time = match experiment {
        Some(e) => float_attr(e, "stopTime")?,
        None => None,
    };
    let vars_node = root
        .children()
        .find(|c| c.has_tag_name("ModelVariables"))
        .ok_or_else(|| bad("no <ModelVariables>".into()))?;
    let mut vars = Vec::new();
    for v in vars_node.children().filter(|c| c.is_element()) {
        let tag = v.tag_name().name();
        let name = v.attribute("name").unwrap_or("").to_string();
        let causality = match v.attribute("causality").unwrap_or("local") {
            "parameter" => HostCausality::Parameter,
            "input" => HostCausality::Input,
            "output" => HostCausality::Output,
            _ => HostCausality::Other,
        };
        let ty = match tag {
            "Float32" => HostType::Float32,
            "Float64" => HostType::Float64,
            "Int32" => HostType::Int32,
            "UInt64" => HostType::UInt64,
            "Boolean" => HostType::Boolean,
            other => {
                if causality == HostCausality::Other {
                    continue; // a local or independent variable of any type is not served
                }
                return Err(bad(format!(
                    "variable {name:?} is {other}: the server serves Float32, Float64, Int32, UInt64 and Boolean"
                )));
            }
        };
        let vr: u32 = v
            .attribute("valueReference")
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad(format!("variable {name:?} has no valid valueReference")))?;
        let mut dims = Vec::new();
        for d in v.children().filter(|c| c.has_tag_name("Dimension")) {
            let n: usize = d.attribute("start").and_then(|s| s.parse().ok()).ok_or_else(|| {
                bad(format!(
                    "variable {name:?}: a <Dimension> without a fixed start (structural parameters are not served)"
                ))
            })?;
            dims.push(n);
        }
        let n = dims
            .iter()
            .try_fold(1usize, |a, d| a.checked_mul(*d))
            .filter(|n| *n <= MAX_ELEMENTS)
            .ok_or_else(|| bad(format!("variable {name:?}: dimensions {dims:?} too large")))?;
        if n == 0 {
            return Err(bad(format!("variable {name:?}: an empty dimension")));
        }
        vars.push(HostVar {
            name,
            vr,
            ty,
            causality,
            dims,
            min: float_attr(v, "min")?,
            max: float_attr(v, "max")?,
        });
    }
    Ok(Description {
        model_name: root.attribute("modelName").unwrap_or("").to_string(),
        identifier: identifier.to_string(),
        token: root
            .attribute("instantiationToken")
            .unwrap_or("")
            .to_string(),
        step_size,
        stop_time,
        vars,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_fmi2_and_model_exchange() {
        let e = parse(r#"<fmiModelDescription fmiVersion="2.0"/>"#).unwrap_err();
        assert!(e.to_string().contains("only FMI 3.0"), "{e}");
        let e = parse(r#"<fmiModelDescription fmiVersion="3.0"><ModelExchange modelIdentifier="m"/></fmiModelDescription>"#)
            .unwrap_err();
        assert!(e.to_string().contains("Co-Simulation"), "{e}");
        let e = parse("not xml").unwrap_err();
        assert!(e.to_string().contains("not XML"), "{e}");
    }

    #[test]
    fn reads_arrays_and_ranges() {
        let d = parse(
            r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="t">
            <CoSimulation modelIdentifier="m"/><DefaultExperiment stepSize="0.1" stopTime="2"/>
            <ModelVariables>
              <Float64 name="time" valueReference="0" causality="independent"/>
              <Int32 name="a" valueReference="1" causality="input" min="0" max="19" start="1 1"><Dimension start="2"/></Int32>
              <Float32 name="o" valueReference="2" causality="output"><Dimension start="3"/><Dimension start="4"/></Float32>
            </ModelVariables></fmiModelDescription>"#,
        )
        .unwrap();
        assert_eq!(d.identifier, "m");
        assert_eq!(d.vars.len(), 3);
        assert_eq!(d.vars[1].dims, vec![2]);
        assert_eq!(d.vars[1].max, Some(19.0));
        assert_eq!(d.vars[2].len(), 12);
        let e = parse(
            r#"<fmiModelDescription fmiVersion="3.0"><CoSimulation modelIdentifier="../x"/></fmiModelDescription>"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("letters, digits"), "{e}");
    }
}
