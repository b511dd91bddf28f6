//! What a run measures: the force on the cylinder, point probes, and spectra (Strouhal number).

mod forces;
mod probes;
pub mod spectrum;
pub mod window;

pub use forces::{cylinder_force, Force};
pub use probes::{probe_values, ProbeValues};
