//! The soccer world's FMI 3.0 entry points (docs/fmi.md): every `fmi3*` symbol, from
//! `fmu::export_fmu!` over `fmu::SoccerModel`.

fmu::export_fmu!(fmu::SoccerModel);
