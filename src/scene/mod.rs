//! Scenes: the whole description of a run as data (TOML with serde).
//!
//! A scene is parsed with unknown keys rejected, then validated once by [`Scene::validate`]; every
//! error names the key at fault and says why. The built-in scenes live in [`builtin`] as
//! commented TOML text, so `karman scene NAME` prints exactly what the solver reads. A scene
//! may start from another (`base = "seed"` or `base = "other.toml"`) and change only what
//! differs ([`base`]).

mod base;
pub mod builtin;
mod overrides;

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

pub use overrides::apply_override;

/// A scene error: the dotted key at fault and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// Dotted path of the key, e.g. `fluid.re`; empty when the error concerns the whole text.
    pub key: String,
    pub message: String,
}

impl SceneError {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        SceneError {
            key: key.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "scene: {}", self.message)
        } else {
            write!(f, "scene key `{}`: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

/// The complete description of a run. Lengths are in cylinder diameters, velocities in units of
/// the free stream, density in units of ρ0 (non-dimensional, see `docs/` and design notes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name shown in outputs and summaries.
    pub name: String,
    pub fluid: Fluid,
    pub domain: Domain,
    pub particles: ParticleSpacing,
    /// The cylinder; absent for scenes without a body (Taylor–Green, Poiseuille).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cylinder: Option<Cylinder>,
    /// The inflow strip; required when `domain.x_boundary = "inflow-outflow"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inflow: Option<Inflow>,
    #[serde(default)]
    pub initial: Initial,
    /// Body force per unit mass (gx, gy) on every fluid particle.
    #[serde(default)]
    pub body_force: [f64; 2],
    pub time: Time,
    #[serde(default)]
    pub solver: Solver,
    /// Multi-resolution: nested buffers around the cylinder, innermost first (empty = one
    /// resolution). Inside the innermost buffer particles have diameter `particles.spacing`;
    /// each buffer outward doubles the particle area (diameter × √2), since a split halves the mass.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub buffers: Vec<Buffer>,
    /// Point probes; each records vorticity, u, v, p every step.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub probes: Vec<Probe>,
    #[serde(default)]
    pub output: Output,
    #[serde(default)]
    pub analysis: Analysis,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    /// Reynolds number Re = U·L/ν with U = `reference_velocity`, L = `reference_length`.
    pub re: f64,
    /// Rest density ρ0.
    #[serde(default = "one")]
    pub density: f64,
    /// Reference velocity U (for Re, Cd, Cl and St).
    #[serde(default = "one")]
    pub reference_velocity: f64,
    /// Reference length L (for Re, Cd, Cl and St); the cylinder diameter is the usual choice.
    #[serde(default = "one")]
    pub reference_length: f64,
}

impl Fluid {
    /// Kinematic viscosity ν = U L / Re.
    pub fn kinematic_viscosity(&self) -> f64 {
        self.reference_velocity * self.reference_length / self.re
    }
}

/// How the x ends of the domain behave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum XBoundary {
    /// Inflow strip at x_min, outflow strip at x_max.
    InflowOutflow,
    Periodic,
}

/// How the y ends of the domain behave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum YBoundary {
    Periodic,
    /// No-slip walls at y_min and y_max (channel).
    Walls,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
    pub x_boundary: XBoundary,
    pub y_boundary: YBoundary,
}

impl Domain {
    pub fn width(&self) -> f64 {
        self.x_max - self.x_min
    }
    pub fn height(&self) -> f64 {
        self.y_max - self.y_min
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpacing {
    /// Particle diameter (lattice spacing) d.
    pub spacing: f64,
    /// Smoothing length over diameter, h = h_factor · d (kernel support 2h).
    #[serde(default = "default_h_factor")]
    pub h_factor: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    pub center: [f64; 2],
    #[serde(default = "one")]
    pub diameter: f64,
    /// Rings of wall particles inside the surface (at least 3, and at least one kernel support).
    #[serde(default = "default_wall_layers")]
    pub wall_layers: usize,
}

impl Cylinder {
    /// The cross-section's area, πD²/4.
    pub fn area(&self) -> f64 {
        0.25 * std::f64::consts::PI * self.diameter * self.diameter
    }
}

/// A buffer between two resolutions (the seed's §2.2): a band of width `width` inside a
/// rectangle with rounded corners. The rectangle is the buffer's boundary with the coarser
/// region; ε, the distance into the buffer, is measured from it (in the corners from the
/// rounded arc); at ε = `width` the buffer meets the finer region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Buffer {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
    /// Buffer width l.
    pub width: f64,
    /// Radius of the rounded corners of the outer rectangle.
    #[serde(default = "one")]
    pub corner_radius: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InflowProfile {
    /// u(y) = u everywhere.
    #[default]
    Uniform,
    /// u(y) = 1.5·u·(1 − η²), η ∈ [−1, 1] across the channel: `u` is the mean velocity.
    Parabolic,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inflow {
    /// Streamwise inflow velocity (mean velocity for the parabolic profile). Must be ≥ 0.
    pub u: f64,
    /// Cross-stream inflow velocity.
    #[serde(default)]
    pub v: f64,
    #[serde(default)]
    pub profile: InflowProfile,
    /// The inflow rises smoothly (half cosine) from 0 to (u, v) over this time; 0 = impulsive.
    #[serde(default)]
    pub ramp_time: f64,
    /// A brief cross-stream pulse that breaks the wake's symmetry, so that vortex shedding
    /// starts at a chosen time instead of whenever round-off grows into it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kick: Option<Kick>,
    /// Offset each lattice row of the inflow strip in x by its own fraction of a spacing
    /// (golden-ratio sequence within ±½ spacing), so that the rows enter the domain one at a
    /// time instead of a whole column at once (a pulse at frequency U/Δx that drives the
    /// domain-wide pressure oscillation).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub staggered_rows: bool,
}

/// Cross-stream pulse added to the inflow: v += v_kick sin²(π (t − start) / duration) for
/// start ≤ t ≤ start + duration (smooth at both ends; it carries net lateral momentum
/// v_kick · duration / 2 into the domain, then none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kick {
    pub v: f64,
    pub start: f64,
    pub duration: f64,
}

impl Kick {
    /// The pulse's cross-stream velocity at time t.
    pub fn velocity(&self, t: f64) -> f64 {
        let s = (t - self.start) / self.duration;
        if (0.0..=1.0).contains(&s) {
            self.v * (std::f64::consts::PI * s).sin().powi(2)
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InitialVelocity {
    /// Fluid at rest.
    #[default]
    Rest,
    /// The inflow velocity everywhere (at the end of its ramp).
    Inflow,
    /// The Taylor–Green vortex u = −cos2πx sin2πy, v = sin2πx cos2πy (domain \[0, 1\]²).
    TaylorGreen,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    #[serde(default)]
    pub velocity: InitialVelocity,
    /// Largest number of packing moves before t = 0 (`geometry/packing.rs`); 0 keeps the
    /// layout's positions (the masses are still made consistent with the rest density).
    #[serde(default = "default_packing_iterations")]
    pub packing_iterations: usize,
    /// The moves stop once every free particle's density error is within this.
    #[serde(default = "default_packing_tolerance")]
    pub packing_tolerance: f64,
}

fn default_packing_iterations() -> usize {
    200
}

fn default_packing_tolerance() -> f64 {
    0.02
}

impl Default for Initial {
    fn default() -> Self {
        Initial {
            velocity: InitialVelocity::default(),
            packing_iterations: default_packing_iterations(),
            packing_tolerance: default_packing_tolerance(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Largest time step; the step is the smallest of this and the stability limits.
    pub dt_max: f64,
    /// End of the run.
    pub t_end: f64,
    /// Courant number for the advective limit dt ≤ cfl·h/|u|max.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
}

/// How the K corrector iterations of the density relaxation are carried out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RelaxationMethod {
    /// GMRES(K) on the step's pressure equation with a two-level preconditioner.
    #[default]
    Gmres,
    /// Plain PCISPH: p += δ (ρ* − ρ_target) each iteration.
    Pcisph,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// Corrector of the density relaxation.
    #[serde(default)]
    pub method: RelaxationMethod,
    /// Density-relaxation iterations K per step (fixed K, the seed's choice: 10).
    #[serde(default = "default_iterations")]
    pub iterations: usize,
    /// If set, iterate until the mean relative density residual is below this value,
    /// at most `max_iterations` times, instead of a fixed K.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Fraction γ of the density error at a step's start that the step removes (the rest of
    /// the relaxation enforces a divergence-free motion); 1 = plain PCISPH.
    #[serde(default = "default_density_relaxation")]
    pub density_relaxation: f64,
    /// Fraction of the previous step's pressure each step's relaxation starts from
    /// (1 = warm start, the default; 0 = pressure built afresh every step, as PCISPH does).
    #[serde(default = "one")]
    pub pressure_memory: f64,
    /// Particle shifting coefficient A (Lind et al. 2012); 0 switches shifting off.
    #[serde(default = "default_shifting")]
    pub shifting: f64,
    /// Largest shift per step, as a fraction of h.
    #[serde(default = "default_max_shift")]
    pub max_shift: f64,
    /// Lind et al.'s (2012) anti-clumping R in the shifting: a pair's share of ∇C weighted by
    /// 1 + R (W_ij / W(Δp))⁴, so that particles closer than their spacing push apart harder
    /// (0 = off, the default; 0.02 measured in docs/validation.md; Lind et al. use 0.2).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub anti_clumping: f64,
    /// A step whose largest relative density error exceeds this is reported as unstable. Local
    /// errors of 15–20 % occur in stable runs where particles crowd at a rear stagnation point.
    #[serde(default = "default_density_error_limit")]
    pub density_error_limit: f64,
    /// Open domains only: balance the streamwise body acceleration f_x (body force minus frame
    /// acceleration) by the hydrostatic pressure ρ0 f_x (x − x_max) instead of letting it
    /// accelerate the fluid (`solver/hydrostatic.rs`). For a far field that does not accelerate
    /// with the frame — an inflow held fixed while the frame accelerates, an open channel under
    /// a streamwise body force. Off for the moving-cylinder recipe (`docs/cosimulation.md`),
    /// where the inflow follows the frame and the fluid accelerates with it.
    #[serde(default)]
    pub hydrostatic_balance: bool,
    /// Open domains: the outlet strip's pressure. `fixed-mean` (the default) gives each outlet
    /// particle the fluid's pressure at the face point of its height minus the mean of those
    /// over the face, so that the level stays 0 on average while a low-pressure vortex core
    /// crosses the face without a jump to 0 (the `fixedMean` outlet of finite-volume codes);
    /// `reference` holds p = 0 on every outlet particle, which failed the fine-only D/d = 20
    /// cylinder run as a core left (docs/stability.md). A periodic box has no outlet.
    #[serde(default)]
    pub outlet_pressure: OutletPressure,
    /// How the pressure gradient and the velocity divergence of the density relaxation are
    /// corrected for the kernel's truncation. `divergence` (the default): each fluid
    /// particle's own correction matrix L_i = (−Σ_j V_j r_ij ⊗ ∇_i W_ij)⁻¹ (Bonet & Lok 1999)
    /// on the divergence in the predicted density, which makes it exact for linear fields
    /// however disordered the particles are, and the perfect lattice's scalar on the pressure
    /// gradient, whose difference form conserves momentum. `lattice`: the scalar on the
    /// gradient only (the solver before 2026-12-23, bitwise). `kernel`: L_i on both. Against
    /// `lattice`, `divergence` takes about a third off the lift's noise in the cylinder wakes
    /// for 1–4 % more mean drag, and keeps a Taylor–Green box's energy within 5 % longer;
    /// `kernel` takes off as much but gains energy in that box once its lattice degenerates
    /// (docs/validation.md, "The kernel gradient correction").
    #[serde(default)]
    pub gradient_correction: GradientCorrection,
    /// What the density relaxation's share γ (ρ_rest − ρⁿ) of the error moves. `velocities`:
    /// one pressure solve for the divergence and the error together, as the seed's
    /// predictor–corrector does; the pressure that removes the error accelerates the fluid and
    /// is part of the force on the cylinder. `positions`: the divergence-free pressure is the
    /// step's pressure and sets the velocities; a second solve for the error's share moves the
    /// particles only (as Hu & Adams 2007 correct the density by the positions), so the
    /// particles' disorder no longer drives pressure noise into the flow and the force, for
    /// the cost of that second solve (docs/validation.md, "The density correction by the
    /// positions").
    #[serde(default)]
    pub density_correction: DensityCorrection,
    /// Iterations of that second solve (`positions` only). It starts from the step's
    /// divergence-free pressure plus the last step's correction (times `pressure_memory`),
    /// which changes little from step to step: 2 iterations leave the density error of 10
    /// started without it (docs/validation.md, "The second solve's warm start").
    #[serde(default = "default_position_iterations")]
    pub position_iterations: usize,
    /// Steps between reorderings of the particles by cell (memory locality; 25 measured
    /// fastest, docs/targets.md). The reordering changes only the order of the sums, so runs
    /// with different intervals differ in round-off alone: a cheap ensemble to see how far
    /// round-off moves a window's mean Cd and Cl amplitude (docs/error-vs-runtime.md).
    #[serde(default = "default_sort_interval")]
    pub sort_interval: u64,
}

/// What the density relaxation's error share moves (`solver.density_correction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DensityCorrection {
    /// One solve: the pressure removes the divergence and the error, and accelerates the fluid.
    #[default]
    Velocities,
    /// Two solves: the divergence-free pressure sets the velocities, the error's moves the
    /// particles only.
    Positions,
}

/// The correction of the relaxation's gradients (`solver.gradient_correction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GradientCorrection {
    /// Each fluid particle's correction matrix for the divergence; the pressure gradient
    /// keeps the lattice's scalar (the difference form, which conserves momentum).
    #[default]
    Divergence,
    /// The square lattice's scalar, for the pressure gradient only.
    Lattice,
    /// Each fluid particle's correction matrix, for the pressure gradient and the divergence.
    Kernel,
}

/// The outlet strip's pressure (`solver.outlet_pressure`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OutletPressure {
    /// The face's pressure profile at the outlet particle's height, minus its mean.
    #[default]
    FixedMean,
    /// p = 0 on every outlet particle.
    Reference,
}

impl Default for Solver {
    fn default() -> Self {
        Solver {
            method: RelaxationMethod::default(),
            iterations: default_iterations(),
            tolerance: None,
            max_iterations: default_max_iterations(),
            density_relaxation: default_density_relaxation(),
            pressure_memory: 1.0,
            shifting: default_shifting(),
            max_shift: default_max_shift(),
            anti_clumping: 0.0,
            density_error_limit: default_density_error_limit(),
            hydrostatic_balance: false,
            outlet_pressure: OutletPressure::default(),
            gradient_correction: GradientCorrection::default(),
            density_correction: DensityCorrection::default(),
            position_iterations: default_position_iterations(),
            sort_interval: default_sort_interval(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Simulated time between VTK frames; 0 = no VTK frames.
    #[serde(default = "default_vtk_interval")]
    pub vtk_interval: f64,
    /// Times at which a vorticity picture is written (the end of the run always gets one).
    #[serde(default)]
    pub snapshots: Vec<f64>,
    /// Colour scale of the vorticity pictures: ±this value.
    #[serde(default = "default_vorticity_range")]
    pub vorticity_range: f64,
    /// Width of the square cells of `mean_fields.csv`, the fields averaged over every step of
    /// the analysis window; 0 = none.
    #[serde(default)]
    pub mean_fields: f64,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            vtk_interval: default_vtk_interval(),
            snapshots: Vec::new(),
            vorticity_range: default_vorticity_range(),
            mean_fields: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Analysis {
    /// Start of the window for St, mean Cd and Cl amplitude; by default, and where it is not
    /// before the run's end, the second half of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
}

fn one() -> f64 {
    1.0
}
fn default_h_factor() -> f64 {
    1.3
}
fn default_wall_layers() -> usize {
    3
}
fn default_cfl() -> f64 {
    0.25
}
fn default_iterations() -> usize {
    10
}
fn default_position_iterations() -> usize {
    2
}
fn default_sort_interval() -> u64 {
    25
}

fn default_max_iterations() -> usize {
    50
}
fn default_density_relaxation() -> f64 {
    0.1
}
fn default_shifting() -> f64 {
    2.0
}
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}
fn default_max_shift() -> f64 {
    0.1
}
fn default_density_error_limit() -> f64 {
    0.5
}
fn default_vtk_interval() -> f64 {
    0.0
}
fn default_vorticity_range() -> f64 {
    5.0
}

impl Scene {
    /// Parse a scene from TOML text (unknown keys rejected) and validate it. A `base` key
    /// starts the scene from a built-in scene or a file (relative to the working folder);
    /// see [`base`].
    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        Scene::from_table(base::resolve(text, Path::new("."), &mut Vec::new(), None)?)
    }

    /// Read a scene from a `.toml` file. A `base` file is looked for beside it; a file that
    /// gives no `name` is named after itself (`cases/fine.toml` runs as `fine`).
    pub fn from_file(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError::new("", format!("cannot read {}: {e}", path.display())))?;
        let mut chain: Vec<_> = path.canonicalize().into_iter().collect();
        let folder = path.parent().unwrap_or(Path::new("."));
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        Scene::from_table(base::resolve(&text, folder, &mut chain, stem)?)
    }

    /// Read a scene's TOML tree (unknown keys rejected) and validate it.
    fn from_table(table: toml::Table) -> Result<Scene, SceneError> {
        let scene = Scene::deserialize(toml::Value::Table(table))
            .map_err(|e| SceneError::new("", e.message()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// A built-in scene by name, or a `.toml` file.
    pub fn load(name_or_path: &str) -> Result<Scene, SceneError> {
        if let Some(text) = builtin::text(name_or_path) {
            return Scene::from_toml(text);
        }
        let path = Path::new(name_or_path);
        if path.exists() {
            return Scene::from_file(path);
        }
        Err(SceneError::new(
            "",
            format!(
                "`{name_or_path}` is neither a built-in scene ({}) nor a file",
                builtin::NAMES.join(", ")
            ),
        ))
    }

    /// The length and speed St = f L / U is made with: the cylinder's diameter (the reference
    /// length without a cylinder) and the reference velocity.
    pub fn strouhal_scales(&self) -> (f64, f64) {
        let length = self
            .cylinder
            .as_ref()
            .map_or(self.fluid.reference_length, |c| c.diameter);
        (length, self.fluid.reference_velocity)
    }

    /// The scene as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// Apply `key.path=value` overrides (the CLI's `--set`), validating the result once.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Scene, SceneError> {
        let mut value = toml::Value::try_from(self).expect("a scene always serialises");
        for text in overrides {
            apply_override(&mut value, text)?;
            // Read back after each override, so an unknown key is named by the override itself.
            if let Err(e) = Scene::deserialize(value.clone()) {
                let key = text
                    .split_once('=')
                    .map_or(text.as_str(), |(k, _)| k.trim());
                return Err(SceneError::new(
                    key,
                    format!("--set {text}: {}", e.message()),
                ));
            }
        }
        let scene = Scene::deserialize(value).map_err(|e| SceneError::new("", e.message()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// Kernel smoothing length of the scene's (finest) particles.
    pub fn smoothing_length(&self) -> f64 {
        self.particles.h_factor * self.particles.spacing
    }

    /// Particle diameter of resolution level k (0 = finest, one level per buffer outward).
    pub fn level_diameter(&self, level: usize) -> f64 {
        self.particles.spacing * std::f64::consts::SQRT_2.powi(level as i32)
    }

    /// Diameter of the particles outside every buffer (the inflow side of the domain).
    pub fn outer_diameter(&self) -> f64 {
        self.level_diameter(self.buffers.len())
    }

    /// Check every value once; the error names the key and says why.
    pub fn validate(&self) -> Result<(), SceneError> {
        let err = |k: &str, m: String| Err(SceneError::new(k, m));
        let finite = |k: &str, v: f64| -> Result<(), SceneError> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SceneError::new(
                    k,
                    format!("must be a finite number, got {v}"),
                ))
            }
        };
        let positive = |k: &str, v: f64| -> Result<(), SceneError> {
            finite(k, v)?;
            if v > 0.0 {
                Ok(())
            } else {
                Err(SceneError::new(k, format!("must be positive, got {v}")))
            }
        };
        let within = |k: &str, v: f64, lo: f64, hi: f64| -> Result<(), SceneError> {
            finite(k, v)?;
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(SceneError::new(
                    k,
                    format!("must be in [{lo}, {hi}], got {v}"),
                ))
            }
        };
        // A number of solver iterations: at least one, and a bound against typos.
        let iteration_count = |k: &str, v: usize| -> Result<(), SceneError> {
            if (1..=1000).contains(&v) {
                Ok(())
            } else {
                err(k, format!("must be in 1..=1000, got {v}"))
            }
        };
        if self.name.trim().is_empty() {
            return err("name", "must not be empty".into());
        }
        positive("fluid.re", self.fluid.re)?;
        positive("fluid.density", self.fluid.density)?;
        positive("fluid.reference_velocity", self.fluid.reference_velocity)?;
        positive("fluid.reference_length", self.fluid.reference_length)?;

        let d = &self.domain;
        for (k, v) in [
            ("domain.x_min", d.x_min),
            ("domain.x_max", d.x_max),
            ("domain.y_min", d.y_min),
            ("domain.y_max", d.y_max),
        ] {
            finite(k, v)?;
        }
        if d.x_max <= d.x_min {
            return err("domain.x_max", format!("must exceed x_min = {}", d.x_min));
        }
        if d.y_max <= d.y_min {
            return err("domain.y_max", format!("must exceed y_min = {}", d.y_min));
        }
        positive("particles.spacing", self.particles.spacing)?;
        positive("particles.h_factor", self.particles.h_factor)?;
        if !(1.0..=2.0).contains(&self.particles.h_factor) {
            return err(
                "particles.h_factor",
                format!(
                    "must lie in [1, 2] (1.3 is usual), got {}",
                    self.particles.h_factor
                ),
            );
        }
        let spacing = self.particles.spacing;
        let support = 2.0 * self.smoothing_length();
        let min_extent = 2.0 * support;
        if d.width() < min_extent || d.height() < min_extent {
            return err(
                "particles.spacing",
                format!(
                    "{spacing} is too coarse for a {} × {} domain: it must span at least two kernel supports (4h) in each direction",
                    d.width(),
                    d.height()
                ),
            );
        }
        let cells = (d.width() / spacing) * (d.height() / spacing);
        if cells > 2.0e7 {
            return err(
                "particles.spacing",
                format!("{spacing} would need {cells:.3e} particles, more than 2·10⁷"),
            );
        }

        match (d.x_boundary, &self.inflow) {
            (XBoundary::InflowOutflow, None) => {
                return err(
                    "inflow",
                    "domain.x_boundary = \"inflow-outflow\" needs an [inflow] table".into(),
                )
            }
            (XBoundary::Periodic, Some(_)) => {
                return err(
                    "inflow",
                    "an [inflow] table needs domain.x_boundary = \"inflow-outflow\"".into(),
                )
            }
            _ => {}
        }
        if let Some(inflow) = &self.inflow {
            finite("inflow.u", inflow.u)?;
            finite("inflow.v", inflow.v)?;
            if inflow.u < 0.0 {
                return err(
                    "inflow.u",
                    format!(
                        "must be ≥ 0 (reversed inflow is not supported), got {}",
                        inflow.u
                    ),
                );
            }
            finite("inflow.ramp_time", inflow.ramp_time)?;
            if inflow.ramp_time < 0.0 {
                return err("inflow.ramp_time", "must be ≥ 0".into());
            }
            if inflow.profile == InflowProfile::Parabolic && d.y_boundary != YBoundary::Walls {
                return err(
                    "inflow.profile",
                    "a parabolic profile needs walls at y (domain.y_boundary = \"walls\")".into(),
                );
            }
            if inflow.profile == InflowProfile::Parabolic && inflow.v != 0.0 {
                return err("inflow.v", "must be 0 between channel walls".into());
            }
            if let Some(kick) = &inflow.kick {
                finite("inflow.kick.v", kick.v)?;
                finite("inflow.kick.start", kick.start)?;
                finite("inflow.kick.duration", kick.duration)?;
                if kick.start < 0.0 {
                    return err(
                        "inflow.kick.start",
                        format!("must be ≥ 0, got {}", kick.start),
                    );
                }
                if kick.duration <= 0.0 {
                    return err(
                        "inflow.kick.duration",
                        format!("must be > 0, got {}", kick.duration),
                    );
                }
                if d.y_boundary == YBoundary::Walls {
                    return err(
                        "inflow.kick",
                        "a cross-stream pulse needs a periodic y (domain.y_boundary = \"periodic\")"
                            .into(),
                    );
                }
            }
        }
        if self.initial.velocity == InitialVelocity::Inflow && self.inflow.is_none() {
            return err(
                "initial.velocity",
                "\"inflow\" needs an [inflow] table".into(),
            );
        }
        if self.initial.velocity == InitialVelocity::TaylorGreen
            && (d.x_boundary != XBoundary::Periodic || d.y_boundary != YBoundary::Periodic)
        {
            return err(
                "initial.velocity",
                "\"taylor-green\" needs a domain periodic in x and y".into(),
            );
        }
        finite("initial.packing_tolerance", self.initial.packing_tolerance)?;
        if self.initial.packing_tolerance <= 0.0 {
            return err(
                "initial.packing_tolerance",
                format!("must be > 0, got {}", self.initial.packing_tolerance),
            );
        }
        if self.initial.packing_iterations > 100_000 {
            return err(
                "initial.packing_iterations",
                format!(
                    "must be at most 100000, got {}",
                    self.initial.packing_iterations
                ),
            );
        }
        finite("body_force[0]", self.body_force[0])?;
        finite("body_force[1]", self.body_force[1])?;

        if let Some(c) = &self.cylinder {
            finite("cylinder.center[0]", c.center[0])?;
            finite("cylinder.center[1]", c.center[1])?;
            positive("cylinder.diameter", c.diameter)?;
            let r = 0.5 * c.diameter;
            let margin = r + support;
            if c.center[0] - margin < d.x_min
                || c.center[0] + margin > d.x_max
                || c.center[1] - margin < d.y_min
                || c.center[1] + margin > d.y_max
            {
                return err(
                    "cylinder.center",
                    format!(
                        "the cylinder (diameter {}) must lie inside the domain with one kernel support ({support}) to spare",
                        c.diameter
                    ),
                );
            }
            if c.wall_layers < 3 {
                return err(
                    "cylinder.wall_layers",
                    format!("must be ≥ 3, got {}", c.wall_layers),
                );
            }
            if (c.wall_layers as f64) * spacing < support * 0.999 {
                return err(
                    "cylinder.wall_layers",
                    format!(
                        "{} layers of spacing {spacing} are thinner than one kernel support {support} (use at least {})",
                        c.wall_layers,
                        (support / spacing * 0.999).ceil()
                    ),
                );
            }
            if c.diameter < 4.0 * spacing {
                return err(
                    "particles.spacing",
                    format!(
                        "{spacing} resolves the cylinder (diameter {}) with fewer than 4 particles",
                        c.diameter
                    ),
                );
            }
        }

        self.validate_buffers()?;

        positive("time.dt_max", self.time.dt_max)?;
        positive("time.t_end", self.time.t_end)?;
        positive("time.cfl", self.time.cfl)?;
        if self.time.cfl > 1.0 {
            return err("time.cfl", format!("must be ≤ 1, got {}", self.time.cfl));
        }
        let s = &self.solver;
        iteration_count("solver.iterations", s.iterations)?;
        if let Some(tol) = s.tolerance {
            positive("solver.tolerance", tol)?;
            iteration_count("solver.max_iterations", s.max_iterations)?;
        }
        iteration_count("solver.position_iterations", s.position_iterations)?;
        if !(1..=100_000).contains(&s.sort_interval) {
            return err(
                "solver.sort_interval",
                format!("must be in 1..=100000 steps, got {}", s.sort_interval),
            );
        }
        within("solver.density_relaxation", s.density_relaxation, 0.0, 1.0)?;
        within("solver.pressure_memory", s.pressure_memory, 0.0, 1.0)?;
        finite("solver.shifting", s.shifting)?;
        if s.shifting < 0.0 {
            return err("solver.shifting", "must be ≥ 0".into());
        }
        within("solver.max_shift", s.max_shift, 0.0, 0.5)?;
        within("solver.anti_clumping", s.anti_clumping, 0.0, 1.0)?;
        positive("solver.density_error_limit", s.density_error_limit)?;
        if s.hydrostatic_balance && d.x_boundary != XBoundary::InflowOutflow {
            return err(
                "solver.hydrostatic_balance",
                "needs an open domain (domain.x_boundary = \"inflow-outflow\"): a periodic box \
                 has no outlet to hold the hydrostatic pressure's level"
                    .into(),
            );
        }

        for (i, p) in self.probes.iter().enumerate() {
            finite(&format!("probes[{i}].x"), p.x)?;
            finite(&format!("probes[{i}].y"), p.y)?;
            if p.x < d.x_min || p.x > d.x_max || p.y < d.y_min || p.y > d.y_max {
                return err(
                    &format!("probes[{i}]"),
                    format!("({}, {}) lies outside the domain", p.x, p.y),
                );
            }
            if let Some(c) = &self.cylinder {
                let r = ((p.x - c.center[0]).powi(2) + (p.y - c.center[1]).powi(2)).sqrt();
                if r < 0.5 * c.diameter {
                    return err(
                        &format!("probes[{i}]"),
                        format!("({}, {}) lies inside the cylinder", p.x, p.y),
                    );
                }
            }
        }
        finite("output.vtk_interval", self.output.vtk_interval)?;
        if self.output.vtk_interval < 0.0 {
            return err("output.vtk_interval", "must be ≥ 0 (0 = no frames)".into());
        }
        for (i, &t) in self.output.snapshots.iter().enumerate() {
            finite(&format!("output.snapshots[{i}]"), t)?;
            if t < 0.0 {
                return err(&format!("output.snapshots[{i}]"), "must be ≥ 0".into());
            }
        }
        positive("output.vorticity_range", self.output.vorticity_range)?;
        finite("output.mean_fields", self.output.mean_fields)?;
        if self.output.mean_fields < 0.0 {
            return err(
                "output.mean_fields",
                "must be ≥ 0 (a cell width; 0 = no mean fields)".into(),
            );
        }
        let cells = (self.domain.x_max - self.domain.x_min)
            * (self.domain.y_max - self.domain.y_min)
            / self.output.mean_fields.powi(2);
        if self.output.mean_fields > 0.0 && cells > 1e7 {
            return err(
                "output.mean_fields",
                format!(
                    "{} is {cells:.3e} cells over the domain; at most 1e7",
                    self.output.mean_fields
                ),
            );
        }
        if let Some(start) = self.analysis.start {
            finite("analysis.start", start)?;
            if start < 0.0 {
                return err("analysis.start", "must be ≥ 0".into());
            }
        }
        Ok(())
    }
}

impl Scene {
    /// Buffers: each a proper band inside the domain, nested with a region of its own level
    /// between neighbours, the cylinder inside the finest region.
    fn validate_buffers(&self) -> Result<(), SceneError> {
        use crate::multiresolution::RoundedRect;
        let d = &self.domain;
        let h_factor = self.particles.h_factor;
        let mut inner: Option<RoundedRect> = None;
        for (k, b) in self.buffers.iter().enumerate() {
            let key = |f: &str| format!("buffers[{k}].{f}");
            for (f, v) in [
                ("x_min", b.x_min),
                ("x_max", b.x_max),
                ("y_min", b.y_min),
                ("y_max", b.y_max),
                ("width", b.width),
                ("corner_radius", b.corner_radius),
            ] {
                if !v.is_finite() {
                    return Err(SceneError::new(
                        key(f),
                        format!("must be a finite number, got {v}"),
                    ));
                }
            }
            if b.x_max <= b.x_min || b.y_max <= b.y_min {
                return Err(SceneError::new(
                    key("x_max"),
                    "the buffer's rectangle must have x_max > x_min and y_max > y_min",
                ));
            }
            let (w, h) = (b.x_max - b.x_min, b.y_max - b.y_min);
            if b.width <= 0.0 {
                return Err(SceneError::new(
                    key("width"),
                    format!("must be positive (l > 0), got {}", b.width),
                ));
            }
            // A level's region must be at least one kernel support of its particles wide.
            let fine_support = 2.0 * h_factor * self.level_diameter(k);
            let coarse_support = 2.0 * h_factor * self.level_diameter(k + 1);
            if 2.0 * b.width + fine_support > w.min(h) {
                return Err(SceneError::new(
                    key("width"),
                    format!(
                        "a buffer {} wide leaves no finer region (one kernel support, {fine_support:.3}, at least) inside a {w} × {h} rectangle",
                        b.width
                    ),
                ));
            }
            if b.corner_radius < 0.0 || b.corner_radius > 0.5 * w.min(h) {
                return Err(SceneError::new(
                    key("corner_radius"),
                    format!(
                        "must be in [0, {}] (half the rectangle's shorter side), got {}",
                        0.5 * w.min(h),
                        b.corner_radius
                    ),
                ));
            }
            for (f, inside) in [
                ("x_min", b.x_min - coarse_support >= d.x_min),
                ("x_max", b.x_max + coarse_support <= d.x_max),
                ("y_min", b.y_min - coarse_support >= d.y_min),
                ("y_max", b.y_max + coarse_support <= d.y_max),
            ] {
                if !inside {
                    return Err(SceneError::new(
                        key(f),
                        format!(
                            "the buffer [{}, {}] × [{}, {}] must lie inside the domain with one kernel support of its coarse particles ({coarse_support:.3}) to spare",
                            b.x_min, b.x_max, b.y_min, b.y_max
                        ),
                    ));
                }
            }
            let outline = RoundedRect {
                x_min: b.x_min,
                x_max: b.x_max,
                y_min: b.y_min,
                y_max: b.y_max,
                corner_radius: b.corner_radius,
            };
            if let Some(prev) = inner {
                // The previous (finer) buffer's rectangle lies in this buffer's fine side, with
                // one kernel support of level k in between.
                let corners = [
                    (prev.x_min, prev.y_min),
                    (prev.x_min, prev.y_max),
                    (prev.x_max, prev.y_min),
                    (prev.x_max, prev.y_max),
                ];
                if corners
                    .iter()
                    .any(|&(x, y)| outline.depth(x, y) < b.width + fine_support)
                {
                    return Err(SceneError::new(
                        key("x_min"),
                        format!(
                            "buffers[{}] must lie inside this buffer's fine side with one kernel support ({fine_support:.3}) to spare: buffers are listed innermost first",
                            k - 1
                        ),
                    ));
                }
            } else if let Some(c) = &self.cylinder {
                let r = 0.5 * c.diameter;
                let need = b.width + r + fine_support;
                if outline.depth(c.center[0], c.center[1]) < need {
                    return Err(SceneError::new(
                        key("x_min"),
                        format!(
                            "the cylinder must lie in the finest region, one kernel support ({fine_support:.3}) from the buffer's fine side"
                        ),
                    ));
                }
            }
            inner = Some(outline);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_scene_parses_and_validates() {
        for name in builtin::NAMES {
            let scene = Scene::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&scene.name, name);
            // Round trip through TOML keeps the scene.
            assert_eq!(Scene::from_toml(&scene.to_toml()).unwrap(), scene);
        }
    }

    #[test]
    fn unknown_keys_are_rejected_and_named() {
        let text = builtin::text("taylor-green")
            .unwrap()
            .replace("[fluid]", "[fluid]\nviscosity = 1");
        let e = Scene::from_toml(&text).unwrap_err();
        assert!(e.to_string().contains("viscosity"), "{e}");
    }

    #[test]
    fn negative_reynolds_number_is_named() {
        let scene = Scene::load("re100-compact").unwrap();
        let e = scene.with_overrides(&["fluid.re=-5".into()]).unwrap_err();
        assert_eq!(e.key, "fluid.re");
        assert!(e.message.contains("positive"));
    }

    #[test]
    fn kick_is_a_smooth_pulse_and_its_bad_values_are_named() {
        let kick = Kick {
            v: 0.2,
            start: 5.0,
            duration: 2.0,
        };
        assert_eq!(kick.velocity(4.99), 0.0);
        assert_eq!(kick.velocity(7.01), 0.0);
        assert!((kick.velocity(6.0) - 0.2).abs() < 1e-15);
        assert!((kick.velocity(5.5) - 0.1).abs() < 1e-12);
        let scene = Scene::load("re100-compact").unwrap();
        for (set, key) in [
            ("inflow.kick.duration=0.0", "inflow.kick.duration"),
            ("inflow.kick.start=-1.0", "inflow.kick.start"),
            ("inflow.kick.v=nan", "inflow.kick.v"),
        ] {
            let e = scene.with_overrides(&[set.into()]).unwrap_err();
            assert!(e.to_string().contains(key), "{set}: {e}");
        }
        let e = scene
            .with_overrides(&["domain.y_boundary=\"walls\"".into()])
            .unwrap_err();
        assert_eq!(e.key, "inflow.kick", "{e}");
    }

    #[test]
    fn bad_packing_values_are_named() {
        let scene = Scene::load("seed").unwrap();
        for set in [
            "initial.packing_tolerance=0.0",
            "initial.packing_tolerance=-0.1",
            "initial.packing_tolerance=nan",
            "initial.packing_iterations=100001",
        ] {
            let e = scene.with_overrides(&[set.into()]).unwrap_err();
            let key = set.split('=').next().unwrap();
            assert_eq!(e.key, key, "{set}: {e}");
        }
        let ok = scene
            .with_overrides(&["initial.packing_iterations=0".into()])
            .unwrap();
        assert_eq!(ok.initial.packing_iterations, 0);
    }

    #[test]
    fn overrides_change_values_and_reject_unknown_keys() {
        let scene = Scene::load("seed-single").unwrap();
        let s = scene
            .with_overrides(&["time.t_end=3".into(), "inflow.u=0.5".into()])
            .unwrap();
        assert_eq!(s.time.t_end, 3.0);
        assert_eq!(s.inflow.as_ref().unwrap().u, 0.5);
        let e = scene.with_overrides(&["no.such.key=1".into()]).unwrap_err();
        assert!(e.to_string().contains("no.such.key"), "{e}");
    }

    #[test]
    fn anti_clumping_outside_zero_to_one_is_named() {
        let scene = Scene::load("seed-single").unwrap();
        let s = scene
            .with_overrides(&["solver.anti_clumping=0.02".into()])
            .unwrap();
        assert_eq!(s.solver.anti_clumping, 0.02);
        assert!(s.to_toml().contains("anti_clumping = 0.02"));
        assert!(!scene.to_toml().contains("anti_clumping"));
        for bad in ["-0.1", "1.5", "nan"] {
            let e = scene
                .with_overrides(&[format!("solver.anti_clumping={bad}")])
                .unwrap_err();
            assert_eq!(e.key, "solver.anti_clumping", "{e}");
        }
    }

    #[test]
    fn hydrostatic_balance_needs_an_open_domain() {
        let open = Scene::load("seed-single").unwrap();
        assert!(open
            .with_overrides(&["solver.hydrostatic_balance=true".into()])
            .is_ok());
        let e = Scene::load("poiseuille")
            .unwrap()
            .with_overrides(&["solver.hydrostatic_balance=true".into()])
            .unwrap_err();
        assert_eq!(e.key, "solver.hydrostatic_balance", "{e}");
    }

    #[test]
    fn outlet_pressure_is_fixed_mean_unless_set() {
        assert_eq!(
            Scene::load("seed").unwrap().solver.outlet_pressure,
            OutletPressure::FixedMean
        );
        let set = |value: &str| {
            Scene::load("seed")
                .unwrap()
                .with_overrides(&[format!("solver.outlet_pressure={value}")])
        };
        assert_eq!(
            set("\"reference\"").unwrap().solver.outlet_pressure,
            OutletPressure::Reference
        );
        let e = set("\"zero\"").unwrap_err();
        assert_eq!(e.key, "solver.outlet_pressure", "{e}");
    }

    #[test]
    fn gradient_correction_is_the_divergence_unless_set() {
        let scene = Scene::load("seed").unwrap();
        assert_eq!(
            scene.solver.gradient_correction,
            GradientCorrection::Divergence
        );
        assert!(scene
            .to_toml()
            .contains("gradient_correction = \"divergence\""));
        let set =
            |value: &str| scene.with_overrides(&[format!("solver.gradient_correction={value}")]);
        for (value, expected) in [
            ("\"lattice\"", GradientCorrection::Lattice),
            ("\"kernel\"", GradientCorrection::Kernel),
            ("\"divergence\"", GradientCorrection::Divergence),
        ] {
            let changed = set(value).unwrap();
            assert_eq!(changed.solver.gradient_correction, expected);
            // The printed scene reads back as the same choice.
            assert!(changed
                .to_toml()
                .contains(&format!("gradient_correction = {value}")));
        }
        let e = set("\"none\"").unwrap_err();
        assert_eq!(e.key, "solver.gradient_correction", "{e}");
    }

    #[test]
    fn density_correction_moves_the_velocities_unless_set() {
        let scene = Scene::load("seed").unwrap();
        assert_eq!(
            scene.solver.density_correction,
            DensityCorrection::Velocities
        );
        let set =
            |value: &str| scene.with_overrides(&[format!("solver.density_correction={value}")]);
        for (value, expected) in [
            ("\"positions\"", DensityCorrection::Positions),
            ("\"velocities\"", DensityCorrection::Velocities),
        ] {
            let changed = set(value).unwrap();
            assert_eq!(changed.solver.density_correction, expected);
            assert!(changed
                .to_toml()
                .contains(&format!("density_correction = {value}")));
        }
        let e = set("\"pressure\"").unwrap_err();
        assert_eq!(e.key, "solver.density_correction", "{e}");
        // The second solve's iterations: 2 unless set, at least one.
        assert_eq!(scene.solver.position_iterations, 2);
        let iterations =
            |value: &str| scene.with_overrides(&[format!("solver.position_iterations={value}")]);
        let changed = iterations("5").unwrap();
        assert_eq!(changed.solver.position_iterations, 5);
        assert!(changed.to_toml().contains("position_iterations = 5"));
        for bad in ["0", "1001"] {
            let e = iterations(bad).unwrap_err();
            assert_eq!(e.key, "solver.position_iterations", "{e}");
        }
        // The reordering interval: 25 steps unless set, at least one.
        assert_eq!(scene.solver.sort_interval, 25);
        let interval =
            |value: &str| scene.with_overrides(&[format!("solver.sort_interval={value}")]);
        let changed = interval("7").unwrap();
        assert_eq!(changed.solver.sort_interval, 7);
        assert!(changed.to_toml().contains("sort_interval = 7"));
        for bad in ["0", "100001", "-3", "2.5"] {
            let e = interval(bad).unwrap_err();
            assert_eq!(e.key, "solver.sort_interval", "{e}");
        }
    }

    #[test]
    fn cylinder_outside_domain_is_refused() {
        let scene = Scene::load("seed-single").unwrap();
        let e = scene
            .with_overrides(&["cylinder.center=[100.0, 0.0]".into()])
            .unwrap_err();
        assert_eq!(e.key, "cylinder.center");
    }

    #[test]
    fn probe_inside_cylinder_is_refused() {
        let scene = Scene::load("seed-single").unwrap();
        let e = scene
            .with_overrides(&["probes=[{x=0.1, y=0.0}]".into()])
            .unwrap_err();
        assert_eq!(e.key, "probes[0]");
    }

    #[test]
    fn mean_fields_cells_are_validated_with_their_key() {
        let scene = Scene::load("re100-compact").unwrap();
        for bad in ["-0.5", "nan", "1e-4"] {
            let e = scene
                .with_overrides(&[format!("output.mean_fields={bad}")])
                .unwrap_err();
            assert_eq!(e.key, "output.mean_fields", "{bad}: {e}");
        }
        let ok = scene
            .with_overrides(&["output.mean_fields=0.25".into()])
            .unwrap();
        assert_eq!(ok.output.mean_fields, 0.25);
    }

    #[test]
    fn buffers_are_validated_with_their_key() {
        let seed = Scene::load("seed").unwrap();
        let bad = |set: &str| seed.with_overrides(&[set.into()]).unwrap_err();
        assert_eq!(bad("buffers[0].width=0").key, "buffers[0].width");
        assert_eq!(bad("buffers[0].width=3.5").key, "buffers[0].width");
        assert_eq!(bad("buffers[0].x_max=19.9").key, "buffers[0].x_max");
        assert_eq!(
            bad("buffers[0].corner_radius=-1").key,
            "buffers[0].corner_radius"
        );
        // The cylinder must lie in the finest region.
        let e = bad("cylinder.center=[-2.5, 0.0]");
        assert_eq!(e.key, "buffers[0].x_min");
        assert!(e.message.contains("cylinder"), "{e}");
        // Nested buffers are listed innermost first, with room for a region between them.
        let outer = "buffers=[{x_min=-3.0, x_max=7.0, y_min=-3.0, y_max=3.0, width=1.0}, \
                     {x_min=-5.0, x_max=10.0, y_min=-4.45, y_max=4.45, width=1.0}]";
        let nested = seed.with_overrides(&[outer.into()]).unwrap();
        assert!((nested.outer_diameter() - 0.2).abs() < 1e-15);
        let swapped = "buffers=[{x_min=-5.0, x_max=10.0, y_min=-4.45, y_max=4.45, width=1.0}, \
                       {x_min=-3.0, x_max=7.0, y_min=-3.0, y_max=3.0, width=1.0}]";
        assert_eq!(bad(swapped).key, "buffers[1].x_min");
    }
}
