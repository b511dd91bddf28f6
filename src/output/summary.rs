//! `summary.json`: the figures of a run. Values that could not be measured are `null`, never NaN.

use crate::geometry::PackingReport;
use crate::multiresolution::BufferTotals;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scene: String,
    /// "ok", or "failed" with `error` saying why.
    pub status: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    pub re: f64,
    /// Time reached (the requested end unless the run failed).
    pub t_end: f64,
    pub steps: u64,
    pub wall_seconds: f64,
    pub threads: usize,
    pub particles_mean: f64,
    pub particles_final: usize,
    pub particle_steps_per_second: f64,
    /// Start of the analysis window for St, mean Cd and Cl amplitude.
    pub analysis_start: f64,
    pub strouhal_probe: Option<f64>,
    pub strouhal_lift: Option<f64>,
    pub cd_mean: Option<f64>,
    /// √2 × rms of Cl about its mean over the analysis window.
    pub cl_amplitude: Option<f64>,
    /// rms of Cl above 3× the shedding frequency over the rms at and below it.
    pub cl_high_frequency_ratio: Option<f64>,
    pub mean_iterations: f64,
    /// The pressure equation's residual after a step's corrector iterations over before them
    /// (`solver.csv`'s last two columns), mean over the steps after the first: GMRES(10) takes
    /// it to 0.05–0.25 in the scenes measured; near 1 the corrector is not keeping up.
    #[serde(default)]
    pub mean_solve_reduction: Option<f64>,
    pub max_density_error: f64,
    pub mean_density_error: f64,
    pub mass_initial: f64,
    pub mass_in: f64,
    pub mass_out: f64,
    pub mass_final: f64,
    pub particles_entered: u64,
    pub particles_left: u64,
    pub backflow_removed: u64,
    /// Outlet particles that flowed back into the domain (inflow through the outlet).
    pub outlet_reentered: u64,
    /// Fluid particles the contact rule put back on the cylinder's surface.
    pub wall_contacts: u64,
    pub dt_mean: f64,
    pub vtk_frames: usize,
    pub stage_seconds: StageSeconds,
    /// What the packing before t = 0 did (`initial.packing_iterations`).
    #[serde(default)]
    pub packing: PackingReport,
    /// Splits, merges and the counts of the buffers' rules (multi-resolution scenes only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub buffers: Option<BufferTotals>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    pub neighbours: f64,
    pub walls: f64,
    pub viscosity: f64,
    pub relaxation: f64,
    pub shifting: f64,
    /// Rigid pair motion, split and merge (0 without buffers).
    pub split_merge: f64,
    pub open_boundaries: f64,
    pub output: f64,
}
