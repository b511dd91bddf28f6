//! What a run measures: the force on the cylinder, point probes, spectra (Strouhal number) and
//! time-averaged fields.

mod forces;
pub mod mean_fields;
mod probes;
pub mod spectrum;
pub mod wake_figures;
pub mod window;

pub use forces::{cylinder_force, on_outer_ring, Force};
pub use probes::{probe_values, ProbeValues};
