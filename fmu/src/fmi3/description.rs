//! modelDescription.xml written from a model's `ModelInfo` and variables, the same list the
//! instance checks values against (FMI 3.0, section 2.4). Plain string writing: the document
//! is small and every attribute value is escaped.

use std::fmt::Write;

use super::model::{Model, ModelInfo};
use super::variable::{Causality, VarSpec, VarType};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn number(ty: VarType, v: f64) -> String {
    match ty {
        VarType::Boolean => (if v != 0.0 { "true" } else { "false" }).into(),
        VarType::Int32 | VarType::UInt64 => format!("{}", v as i64),
        VarType::Float32 | VarType::Float64 => format!("{v:?}"),
    }
}

fn variable(out: &mut String, vr: usize, v: &VarSpec) {
    let _ = write!(
        out,
        "    <{} name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
        v.ty.xml_name(),
        esc(&v.name),
        esc(&v.description),
        v.causality.xml_name(),
        v.variability.xml_name()
    );
    if v.ty != VarType::Boolean {
        if let Some(lo) = v.min {
            let _ = write!(out, " min=\"{}\"", number(v.ty, lo));
        }
        if let Some(hi) = v.max {
            let _ = write!(out, " max=\"{}\"", number(v.ty, hi));
        }
    }
    if matches!(v.causality, Causality::Parameter | Causality::Input) {
        let s = number(v.ty, v.start.unwrap_or(0.0));
        let all = vec![s; v.len().max(1)].join(" ");
        let _ = write!(out, " start=\"{all}\"");
    }
    if v.dims.is_empty() {
        out.push_str("/>\n");
    } else {
        out.push_str(">\n");
        for d in &v.dims {
            let _ = writeln!(out, "      <Dimension start=\"{d}\"/>");
        }
        let _ = writeln!(out, "    </{}>", v.ty.xml_name());
    }
}

/// modelDescription.xml of `M`.
pub fn model_description<M: Model>() -> String {
    description(&M::info(), &M::variables())
}

/// modelDescription.xml of a model with `info` and `vars`.
pub fn description(info: &ModelInfo, vars: &[VarSpec]) -> String {
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{}\" description=\"{}\" \
         instantiationToken=\"{}\" generationTool=\"fmu crate (docs/fmi.md)\" \
         variableNamingConvention=\"flat\">",
        esc(info.model_name),
        esc(info.description),
        esc(info.token)
    );
    let _ = writeln!(
        out,
        "  <CoSimulation modelIdentifier=\"{}\" canHandleVariableCommunicationStepSize=\"true\" \
         canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" hasEventMode=\"false\" \
         fixedInternalStepSize=\"{:?}\"/>",
        esc(info.identifier),
        info.step_size
    );
    let _ = writeln!(
        out,
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"{:?}\" stepSize=\"{:?}\"/>",
        info.stop_time, info.step_size
    );
    out.push_str("  <ModelVariables>\n");
    for (vr, v) in vars.iter().enumerate() {
        variable(&mut out, vr, v);
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i)
        .collect();
    for vr in &outputs {
        let _ = writeln!(out, "    <Output valueReference=\"{vr}\"/>");
    }
    for vr in &outputs {
        let _ = writeln!(out, "    <InitialUnknown valueReference=\"{vr}\"/>");
    }
    out.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    out
}

/// The variables as a Markdown table (docs/fmi.md).
pub fn variables_markdown(vars: &[VarSpec]) -> String {
    let mut out = String::from(
        "| vr | name | type | causality | shape | range | start | meaning |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (vr, v) in vars.iter().enumerate() {
        let range = match (v.min, v.max) {
            (Some(lo), Some(hi)) => format!("{}..{}", number(v.ty, lo), number(v.ty, hi)),
            _ => String::new(),
        };
        let start = match v.causality {
            Causality::Parameter | Causality::Input => number(v.ty, v.start.unwrap_or(0.0)),
            _ => String::new(),
        };
        let _ = writeln!(
            out,
            "| {vr} | `{}` | {} | {} | {} | {range} | {start} | {} |",
            v.name,
            v.ty.xml_name(),
            v.causality.xml_name(),
            v.shape_text(),
            v.description.replace('|', "\\|")
        );
    }
    out
}
