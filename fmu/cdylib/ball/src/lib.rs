//! The bouncing ball's FMI 3.0 entry points (docs/fmi.md): every `fmi3*` symbol, from
//! `fmu::export_fmu!` over `fmu::BouncingBall`.

fmu::export_fmu!(fmu::BouncingBall);
