//! karman: 2D incompressible SPH flow around a circular cylinder, with multi-resolution
//! subdomains, as a co-simulation component (Rust API, C ABI, FMI 2.0 FMU).
//!
//! The step ([`Simulation::step`]) follows the seed paper's §2.1: neighbours → wall boundary →
//! viscous and body forces → density relaxation (K predictor–corrector iterations) → rigid
//! motion of the buffer pairs (§2.2) → force on the cylinder → particle shifting → split and
//! merge in the buffers (§2.2) → inflow/outflow exchange. See `ARCHITECTURE.md`.

// Particle data is struct-of-arrays: index loops over several arrays at once are the idiom.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod boundary;
pub mod diagnostics;
pub mod ffi;
#[cfg(feature = "fmu")]
pub mod fmi2;
pub mod geometry;
pub mod kernel;
pub mod multiresolution;
pub mod output;
pub mod particles;
pub mod run;
pub mod scene;
pub mod solver;
#[cfg(feature = "cli")]
pub mod study;
#[cfg(test)]
mod test_random;

pub use diagnostics::{Force, ProbeValues};

/// The message a panic carried (for the C ABI's and the command line's reports of one).
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}
pub use scene::{Scene, SceneError};
pub use solver::{SimError, Simulation, State, StepReport};
