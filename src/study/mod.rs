//! Studies: many runs of the solver whose figures answer one question.
//!
//! * [`error_vs_time`]: a resolution ladder, single- and multi-resolution, at Re = 100 and
//!   1000 — the error of St, mean Cd and Cl amplitude against the wall time it cost.
//! * [`stability`]: stiff and extreme cases, each with a stated expectation and the outcome
//!   measured.

pub mod error_vs_time;
pub mod stability;

use std::path::Path;

/// Relative error |value − reference| / |reference|; `None` if either is missing.
pub fn relative_error(value: Option<f64>, reference: Option<f64>) -> Option<f64> {
    match (value, reference) {
        (Some(v), Some(r)) if r != 0.0 && v.is_finite() && r.is_finite() => {
            Some((v - r).abs() / r.abs())
        }
        _ => None,
    }
}

/// Write a text file whole (through a temporary file), naming it in the error.
fn write_text(path: &Path, text: &str) -> Result<(), String> {
    crate::output::write_atomically(path, |f| f.write_all(text.as_bytes()))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
