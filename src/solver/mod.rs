//! The simulation: state, the step, and the co-simulation controls (inflow, frame acceleration).

mod band_lu;
mod bonet1999_gradient_correction;
mod coarse;
pub mod hydrostatic;
mod lind2012_shifting;
mod morris1997_viscosity;
pub mod pcisph;
mod time_step;
mod vectors;

use crate::boundary::adami2012_walls::interaction_velocities;
use crate::boundary::cylinder_contact::{push_out_of_body, Body, Contacts};
use crate::boundary::open_strips::{OpenStrips, OutletFace, StripExchange};
use crate::diagnostics::{cylinder_force, probe_values, Force, ProbeValues};
use crate::geometry::{
    build_initial_particles, pack, GridBounds, Layout, NeighbourSearch, Packing, PackingReport,
    PairTable, Periodicity, SearchGrid,
};
use crate::multiresolution::rigid_pairs::{move_pair, PairMotion};
use crate::multiresolution::split_merge::{self, pair_members, BufferExchange};
use crate::multiresolution::{BufferTotals, Regions};
use crate::particles::{Kind, Particles};
use crate::scene::{InitialVelocity, Scene, SceneError, XBoundary};
use hydrostatic::HydrostaticPressure;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

pub use pcisph::Relaxation;

/// Why a simulation could not be made or advanced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Scene(#[from] SceneError),
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The step went unstable; the state is left at the start of that step.
    #[error("unstable at t = {time:.6}: {cause}")]
    Unstable { time: f64, cause: String },
}

/// Constants derived once from the scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    /// Physical density ρ0 (for coefficients).
    pub rho0: f64,
    /// Rest density the solver holds the summation density to: ρ0 times the kernel sum of a
    /// perfect lattice (≈ 1.0105 for Wendland C2 with h = 1.3 d). Without it the lattice itself
    /// would read as 1 % compressed and build up a spurious pressure.
    pub rho_rest: f64,
    /// Kinematic viscosity ν.
    pub nu: f64,
    /// The Morris operator's error on a perfect lattice, corrected: exact / discrete Laplacian
    /// of a quadratic field (≈ 1.05 for h = 1.3 d; see `morris1997_viscosity`).
    pub viscous_lattice_correction: f64,
    /// The difference-form pressure gradient's error on a perfect lattice, corrected (≈ 1.048
    /// for h = 1.3 d; see `pcisph::pressure_lattice_correction`).
    pub pressure_lattice_correction: f64,
    /// Scene body force (gx, gy).
    pub body_force: [f64; 2],
    /// Reference velocity, length (diameter) for coefficients and St.
    pub u_ref: f64,
    pub l_ref: f64,
    pub h_min: f64,
    pub h_max: f64,
}

impl Parameters {
    /// Body acceleration of the fluid in the cylinder's frame: f = g − a_frame.
    pub fn body_acceleration(&self, frame: [f64; 2]) -> [f64; 2] {
        [self.body_force[0] - frame[0], self.body_force[1] - frame[1]]
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    pub dt: f64,
    pub relaxation: Relaxation,
    pub force: Force,
    pub exchange: StripExchange,
    pub buffers: BufferExchange,
    /// Fluid particles the contact rule put back on the cylinder's surface, and the momentum
    /// it took from them (part of `force`).
    pub contacts: Contacts,
}

/// Wall time spent in each stage of the step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    pub neighbours: Duration,
    pub walls: Duration,
    pub viscosity: Duration,
    pub relaxation: Duration,
    pub shifting: Duration,
    /// Rigid pair motion plus split and merge (zero without buffers).
    pub split_merge: Duration,
    pub open_boundaries: Duration,
    pub diagnostics: Duration,
}

/// Running totals over the run (mass bookkeeping, iteration counts).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RunTotals {
    pub steps: u64,
    pub mass_initial: f64,
    pub mass_in: f64,
    pub mass_out: f64,
    pub particles_entered: u64,
    pub particles_left: u64,
    pub backflow_removed: u64,
    /// Outlet-strip particles that flowed back into the domain and became fluid again
    /// (`boundary::open_strips`): inflow through the outlet, as when a vortex pair leaves.
    #[serde(default)]
    pub outlet_reentered: u64,
    /// Fluid particles put back on the cylinder's surface by the contact rule
    /// (`boundary::cylinder_contact`); rare in ordinary runs (9 in the `seed` case's 10,000 steps).
    #[serde(default)]
    pub wall_contacts: u64,
    pub iterations: u64,
    pub max_density_error: f64,
    pub fluid_particle_steps: u64,
    /// Splits, merges and the rules' counts of the multi-resolution buffers.
    pub buffers: BufferTotals,
}

/// Scratch memory of the step: owned by the simulation, never part of its state.
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    pub neighbours: NeighbourSearch,
    /// Interacting pairs at the step's start.
    pub pairs: PairTable,
    /// Summation density at the step's start.
    pub rho_start: Vec<f64>,
    /// The volumes m/ρ of the step's start (every step), and each fluid particle's kernel
    /// gradient correction (only with `solver.gradient_correction = "kernel"` or
    /// `"divergence"`).
    pub start_volume: Vec<f64>,
    pub gradient_correction: Vec<bonet1999_gradient_correction::Correction>,
    /// The step's pressure operator.
    pub operator: pcisph::SparseOperator,
    /// Coarse level of the pressure preconditioner.
    pub coarse: coarse::CoarseLevel,
    /// The corrector's Krylov vectors, kept between steps.
    pub krylov: pcisph::KrylovVectors,
    /// Predicted positions and velocities of the density relaxation.
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub vxs: Vec<f64>,
    pub vys: Vec<f64>,
    pub rho_star: Vec<f64>,
    /// ρ_target − ρⁿ: the density change the step asks for.
    pub target_change: Vec<f64>,
    /// Its share γ (ρ_rest − ρⁿ) of the starting density error.
    pub error_share: Vec<f64>,
    pub residual: Vec<f64>,
    pub p: Vec<f64>,
    /// The divergence-free solve's results (`solver.density_correction = "positions"`).
    pub divergence_free: pcisph::DivergenceFree,
    /// The step's boundary particles (walls and strips), whose pressure is extrapolated from
    /// the fluid's in each of the corrector's dozen evaluations: a few per cent of the
    /// particles, so those passes skip the fluid.
    pub boundary: Vec<u32>,
    /// Their extrapolated pressures, in the order of `boundary`.
    pub boundary_values: Vec<f64>,
    pub p_boundary: Vec<f64>,
    /// The fluid at each outlet particle's face point (`solver.outlet_pressure`).
    pub outlet_face: OutletFace,
    /// Non-pressure and pressure accelerations.
    pub anp: Vec<[f64; 2]>,
    pub ap: Vec<[f64; 2]>,
    /// Part of the viscous acceleration due to wall particles (viscous force on the body).
    pub av_wall: Vec<[f64; 2]>,
    /// Velocity each particle presents to its neighbours (walls: Adami's no-slip velocity).
    pub interaction_velocity: Vec<[f64; 2]>,
    /// Each particle as the viscous sum reads it (`morris1997_viscosity`).
    pub viscous_neighbour: Vec<morris1997_viscosity::Neighbour>,
    /// Shift (dx, dy) and velocity correction (du, dv) of each particle.
    pub shift: Vec<[f64; 4]>,
    pub vorticity: Vec<f64>,
    /// Volume m/ρ of each particle, for the shifting's gradients.
    pub volume: Vec<f64>,
    /// Members of each split/merge pair (index pairs), and the members whose partner is
    /// missing, found at the rigid-motion stage for the rest of the step.
    pub pair_members: Vec<[u32; 2]>,
    pub pair_orphans: Vec<u32>,
}

/// The part of a simulation that evolves: enough to continue a run bitwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub particles: Particles,
    pub time: f64,
    pub inflow: [f64; 2],
    pub frame_acceleration: [f64; 2],
    pub totals: RunTotals,
    pub last_force: Force,
    /// The bulk-flow acceleration of the last step, and the streamwise inflow it brought the
    /// fluid to ([`Simulation::bulk_flow_acceleration`]).
    #[serde(default)]
    pub bulk_acceleration: f64,
    #[serde(default)]
    pub bulk_inflow: f64,
}

/// A 2D incompressible SPH simulation of one scene.
pub struct Simulation {
    scene: Scene,
    params: Parameters,
    layout: Layout,
    periodicity: Periodicity,
    prototype_sum: f64,
    open: Option<OpenStrips>,
    /// Buffers between resolutions; empty for a single-resolution scene (no split/merge stage).
    regions: Regions,
    particles: Particles,
    time: f64,
    /// Target inflow (u, v), before the scene's start-up ramp.
    inflow: [f64; 2],
    /// Acceleration of the cylinder's frame; the fluid feels −a.
    frame_acceleration: [f64; 2],
    totals: RunTotals,
    last_force: Force,
    /// The uniform streamwise acceleration that keeps the fluid's mean velocity at the inflow's
    /// this step (0 without an inflow and outflow).
    bulk_acceleration: f64,
    /// The streamwise inflow the bulk acceleration has brought the fluid to: the inflow at the
    /// end of the last step, less what is left of a jump.
    bulk_inflow: f64,
    stage_times: StageTimes,
    workspace: Workspace,
    /// What the initial packing did.
    packing: PackingReport,
}

/// Time constant of the bulk flow's pull towards the inflow, in D/U
/// ([`Simulation::bulk_flow_acceleration`]).
const BULK_RELAXATION_TIMES: f64 = 1.0;

/// Run `f` on a thread of the current rayon pool. A step makes some six hundred parallel loops;
/// each one started from a thread outside the pool (a CLI's main thread, an FMU importer's)
/// hands its work to the pool and sleeps until it is done, two futex calls and a wake-up every
/// time. Started on a worker, the loops split inline and the idle workers steal: one hand-over
/// per call instead. Measured on `seed` (`strace -c`, `karman run`): 1,310 futex calls per step
/// from the main thread before, 18 after; 1,000 steps on 2 threads 29–32 s before, 24–27 s after.
fn on_worker_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        f()
    } else {
        rayon::scope(|_| f())
    }
}

impl Simulation {
    /// Build the particles and the stages the scene needs (validated first).
    pub fn new(scene: &Scene) -> Result<Simulation, SimError> {
        scene.validate()?;
        let (mut particles, layout, pairs) = build_initial_particles(scene);
        let h = scene.smoothing_length();
        let params = Parameters {
            rho0: scene.fluid.density,
            rho_rest: scene.fluid.density
                * pcisph::lattice_density_factor(scene.particles.h_factor),
            nu: scene.fluid.kinematic_viscosity(),
            viscous_lattice_correction: morris1997_viscosity::lattice_correction(
                scene.particles.h_factor,
            ),
            pressure_lattice_correction: pcisph::pressure_lattice_correction(
                scene.particles.h_factor,
            ),
            body_force: scene.body_force,
            u_ref: scene.fluid.reference_velocity,
            l_ref: scene.fluid.reference_length,
            h_min: h,
            h_max: scene.particles.h_factor * scene.outer_diameter(),
        };
        let inflow = scene.inflow.as_ref().map_or([0.0; 2], |f| [f.u, f.v]);
        let open = (scene.domain.x_boundary == XBoundary::InflowOutflow).then(|| {
            OpenStrips::new(
                scene.domain.x_min,
                scene.domain.x_max,
                layout.strip_depth,
                scene.domain.y_min,
                scene.domain.y_max,
                scene.inflow.as_ref().map(|f| f.profile).unwrap_or_default(),
            )
        });
        let dom = &scene.domain;
        // The layout's lattices made into one fluid at rest density before t = 0.
        let packing = pack(
            &mut particles,
            SearchGrid {
                h_max: params.h_max,
                bounds: layout.bounds,
                periodicity: layout.periodicity,
            },
            GridBounds {
                x_min: dom.x_min,
                x_max: dom.x_max,
                y_min: dom.y_min,
                y_max: dom.y_max,
            },
            params.rho_rest,
            Packing {
                iterations: scene.initial.packing_iterations,
                tolerance: scene.initial.packing_tolerance,
            },
        );
        particles.rho.iter_mut().for_each(|r| *r = params.rho_rest);
        for i in 0..particles.len() {
            if particles.kind[i] != Kind::Fluid {
                continue;
            }
            let (x, y) = (particles.x[i], particles.y[i]);
            let [u, v] = match scene.initial.velocity {
                InitialVelocity::Rest => [0.0, 0.0],
                InitialVelocity::Inflow => {
                    open.as_ref().map_or(inflow, |o| o.velocity_at(y, inflow))
                }
                InitialVelocity::TaylorGreen => {
                    let tau = 2.0 * std::f64::consts::PI;
                    let (sx, sy) = (
                        (x - dom.x_min) / dom.width(),
                        (y - dom.y_min) / dom.height(),
                    );
                    let u0 = scene.fluid.reference_velocity;
                    [
                        -u0 * (tau * sx).cos() * (tau * sy).sin(),
                        u0 * (tau * sx).sin() * (tau * sy).cos(),
                    ]
                }
            };
            particles.vx[i] = u;
            particles.vy[i] = v;
        }
        let mut sim = Simulation {
            params,
            periodicity: layout.periodicity,
            prototype_sum: pcisph::prototype_gradient_sum(scene.particles.h_factor),
            layout,
            open,
            time: 0.0,
            inflow,
            frame_acceleration: [0.0; 2],
            totals: RunTotals {
                mass_initial: particles.mass_of(Kind::Fluid),
                buffers: BufferTotals {
                    next_pair_id: pairs + 1,
                    ..Default::default()
                },
                ..Default::default()
            },
            regions: Regions::from_scene(scene),
            particles,
            last_force: Force::default(),
            bulk_acceleration: 0.0,
            bulk_inflow: 0.0,
            stage_times: StageTimes::default(),
            workspace: Workspace::default(),
            packing,
            scene: scene.clone(),
        };
        let ramped = sim.ramped_inflow();
        if let Some(open) = &sim.open {
            open.impose_inflow(&mut sim.particles, ramped);
        }
        // The bulk flow starts where the fluid is: at rest, or at the inflow.
        if scene.initial.velocity == InitialVelocity::Inflow {
            sim.bulk_inflow = ramped[0];
        }
        Ok(sim)
    }

    /// Advance one step of the stable size (capped by the scene's Δt): the seed's §2.1.
    pub fn step(&mut self) -> Result<StepReport, SimError> {
        on_worker_thread(|| {
            let dt = self.stable_time_step();
            self.step_with(dt, dt)
        })
    }

    /// Advance one step of size `dt`, at most the stable step `stable_dt`.
    fn step_with(&mut self, dt: f64, stable_dt: f64) -> Result<StepReport, SimError> {
        let t0 = Instant::now();
        let reordered = self.find_neighbours();
        let strip_velocities = self.strip_velocities();
        let bulk_before = (self.bulk_acceleration, self.bulk_inflow);
        (self.bulk_acceleration, self.bulk_inflow) = self.bulk_flow_acceleration(dt, stable_dt);
        self.prescribe_strip_velocities();
        let t1 = Instant::now();
        self.extrapolate_wall_velocity();
        let t2 = Instant::now();
        self.viscous_and_body_forces();
        let t3 = Instant::now();
        let relaxation = self.relax_density(dt, stable_dt);
        if let Err(e) = self.check_stability(&relaxation) {
            // Up to here the step changed only the particles' order, the strips' velocities
            // and the bulk acceleration: undo them, so the state is exactly that of the
            // step's start.
            self.restore_strip_velocities(&strip_velocities);
            (self.bulk_acceleration, self.bulk_inflow) = bulk_before;
            if let Some(order) = reordered {
                self.particles.unpermute(&order);
            }
            return Err(e);
        }
        let contacts = self.keep_fluid_out_of_cylinder();
        let t4 = Instant::now();
        self.move_pairs_rigidly(dt);
        let t5 = Instant::now();
        let force = self.commit_relaxed_state(dt, contacts.impulse);
        let t6 = Instant::now();
        self.shift_particles(dt);
        let t7 = Instant::now();
        let buffers = self.split_and_merge();
        let t8 = Instant::now();
        let exchange = self.exchange_open_boundaries();
        let t9 = Instant::now();
        self.time += dt;
        self.totals.wall_contacts += contacts.count as u64;
        self.record_totals(&relaxation, &exchange);
        let st = &mut self.stage_times;
        st.neighbours += t1 - t0;
        st.walls += t2 - t1;
        st.viscosity += t3 - t2;
        st.relaxation += (t4 - t3) + (t6 - t5);
        st.split_merge += (t5 - t4) + (t8 - t7);
        st.shifting += t7 - t6;
        st.open_boundaries += t9 - t8;
        Ok(StepReport {
            dt,
            relaxation,
            force,
            exchange,
            buffers,
            contacts,
        })
    }

    /// Advance exactly `duration` in steps no larger than the stable step; the end time is
    /// `start + duration` exactly (no drift from summing step sizes). On an unstable step the
    /// error is returned and the state is that at the start of the failed step. A duration
    /// that is not finite and > 0 is refused (as `karman_step` and `fmi2DoStep` refuse it).
    pub fn advance(&mut self, duration: f64) -> Result<Vec<StepReport>, SimError> {
        if !duration.is_finite() || duration <= 0.0 {
            return Err(SimError::InvalidArgument(format!(
                "duration must be finite and > 0, got {duration}"
            )));
        }
        on_worker_thread(|| self.advance_to(self.time + duration))
    }

    /// [`Self::advance`] once its duration is checked, on a worker thread.
    fn advance_to(&mut self, target: f64) -> Result<Vec<StepReport>, SimError> {
        let mut reports = Vec::new();
        loop {
            let remaining = target - self.time;
            if remaining <= 1e-12 * target.abs().max(1.0) {
                break;
            }
            let stable = self.stable_time_step();
            // Full stable steps, then the remainder (a remainder above the stable step by
            // rounding only is one step). Even shares of h would make every sub-step short,
            // and a short step relaxes the density error less per unit time; the remainder's
            // force is that of a full step (see `relax_density`).
            let dt = if remaining <= stable * (1.0 + 1e-12) {
                remaining
            } else {
                stable
            };
            reports.push(self.step_with(dt, stable)?);
        }
        self.time = target;
        Ok(reports)
    }

    /// Inflow strip: the prescribed inflow; outflow strip: extrapolated from the fluid.
    fn prescribe_strip_velocities(&mut self) {
        let inflow = self.ramped_inflow();
        if let Some(open) = &mut self.open {
            open.impose_inflow(&mut self.particles, inflow);
            open.extrapolate_outflow(
                &mut self.particles,
                self.periodicity,
                inflow[0],
                &mut self.workspace.outlet_face,
            );
        }
    }

    /// Velocities of the inflow and outflow strips' particles (by index), which
    /// [`Self::prescribe_strip_velocities`] overwrites.
    fn strip_velocities(&self) -> Vec<(usize, f64, f64)> {
        let ps = &self.particles;
        (0..ps.len())
            .filter(|&i| matches!(ps.kind[i], Kind::Inlet | Kind::Outlet))
            .map(|i| (i, ps.vx[i], ps.vy[i]))
            .collect()
    }

    fn restore_strip_velocities(&mut self, saved: &[(usize, f64, f64)]) {
        for &(i, vx, vy) in saved {
            self.particles.vx[i] = vx;
            self.particles.vy[i] = vy;
        }
    }

    /// The step's pairs at its start positions (the pair table).
    /// Returns the reordering of the particles when this step sorted them.
    fn find_neighbours(&mut self) -> Option<Vec<u32>> {
        let grid = SearchGrid {
            h_max: self.params.h_max,
            bounds: self.layout.bounds,
            periodicity: self.periodicity,
        };
        let mut reordered = None;
        if self.totals.steps % self.scene.solver.sort_interval == 0 {
            // Reorder by cell for memory locality; the order is a function of the positions
            // alone, so a restored state replays bitwise.
            let ps = &self.particles;
            let neighbours = &mut self.workspace.neighbours;
            let order = neighbours.order_by_cell(&ps.x, &ps.y, &ps.h, grid).to_vec();
            self.particles.permute(&order);
            reordered = Some(order);
        }
        let ps = &self.particles;
        let ws = &mut self.workspace;
        ws.neighbours
            .build(&ps.x, &ps.y, &ps.h, grid, &mut ws.pairs);
        reordered
    }

    /// The body acceleration the fluid feels: all of it, but for the streamwise part that
    /// `solver.hydrostatic_balance` gives to the hydrostatic pressure (`hydrostatic.rs`).
    fn unbalanced_body_acceleration(&self) -> [f64; 2] {
        let f = self.params.body_acceleration(self.frame_acceleration);
        let streamwise = if self.balancing_outlet().is_some() {
            0.0
        } else {
            f[0]
        };
        [streamwise + self.bulk_acceleration, f[1]]
    }

    /// The uniform streamwise acceleration of the bulk flow this step: the inflow's own change
    /// since the last step, plus a slow pull of the fluid's mean velocity towards the inflow's.
    /// It is the domain-long pressure gradient of the bulk flow, given to the fluid as the body
    /// acceleration it is rather than left to the pressure solve.
    ///
    /// Between a prescribed inflow and an outlet whose flux matches it, continuity fixes the
    /// flux through every cross-section at u_in H, so the fluid's mean streamwise velocity is
    /// u_in H L / A_fluid at every instant; when u_in changes (the start-up ramp, a master's
    /// `inflow_u`), the whole column must accelerate at once. The pressure solve's K iterations
    /// build that mode only over many steps (its residual fell by 1.2–3× in 10 iterations at
    /// D/d = 20): from a start at rest density (the initial packing) the fluid stayed at 0.01 U
    /// while the inflow ramped to 0.19 U, piled up at the inlet and failed at t = 0.47.
    /// * The inflow's own change over the step, u_in(t + Δt) − u_in(t), is known exactly and is
    ///   given in full: the same acceleration whatever the step's size.
    /// * A jump a master made between steps (`inflow_u`) is given at the rate of one stable step,
    ///   so the whole column follows it within Δt_stable, as an incompressible fluid must, and
    ///   a communication step of 10⁻⁹ reads no 1/h force.
    /// * The pull, (ū_target − ū)/τ with τ = [`BULK_RELAXATION_TIMES`] × D/U, takes out a drift.
    ///   It is slow on purpose: the mean velocity jitters by ±0.3 % from step to step (the
    ///   pressure solve, the strips), and pulled back within one step (τ = Δt) that jitter
    ///   became a Froude–Krylov force of ±0.5 in Cd.
    ///
    /// Its pressure, p_b = −ρ0 a (x − x_max), is reported with the rest (`hydrostatic_pressure`),
    /// and the cylinder feels its Froude–Krylov force.
    /// Returns the acceleration and the inflow the fluid is brought to by it.
    fn bulk_flow_acceleration(&self, dt: f64, stable_dt: f64) -> (f64, f64) {
        if self.open.is_none() || self.scene.inflow.is_none() || dt <= 0.0 {
            return (0.0, self.bulk_inflow);
        }
        let ps = &self.particles;
        let (mut mass, mut momentum) = (0.0, 0.0);
        for i in 0..ps.len() {
            if ps.kind[i] == Kind::Fluid {
                mass += ps.mass[i];
                momentum += ps.mass[i] * ps.vx[i];
            }
        }
        if mass <= 0.0 {
            return (0.0, self.bulk_inflow);
        }
        let dom = &self.scene.domain;
        let area = dom.width() * dom.height();
        let body = self.scene.cylinder.as_ref().map_or(0.0, |c| c.area());
        let ratio = area / (area - body);
        let (u_now, u_end) = (
            self.ramped_inflow()[0],
            self.ramped_inflow_at(self.time + dt)[0],
        );
        let jump_rate = (u_now - self.bulk_inflow) / dt.max(stable_dt);
        let brought_to = u_end + (jump_rate * dt - (u_now - self.bulk_inflow));
        let tau = BULK_RELAXATION_TIMES * self.params.l_ref / self.params.u_ref;
        let change = ((u_end - u_now) / dt + jump_rate) * ratio;
        let pull = (u_now * ratio - momentum / mass) / tau.max(dt);
        (change + pull, brought_to)
    }

    /// The outlet that holds the hydrostatic pressure's level, when `solver.hydrostatic_balance`
    /// is on (the scene's validation allows it in open domains only).
    fn balancing_outlet(&self) -> Option<&OpenStrips> {
        self.open
            .as_ref()
            .filter(|_| self.scene.solver.hydrostatic_balance)
    }

    /// The known linear part of the pressure, which the particles do not carry (p' = p − p_h):
    /// the bulk flow's (−ρ0 a_b (x − x_max), [`Self::bulk_flow_acceleration`]) and, under
    /// `solver.hydrostatic_balance`, the one that balances the streamwise body acceleration.
    pub fn hydrostatic_pressure(&self) -> HydrostaticPressure {
        let Some(open) = &self.open else {
            return HydrostaticPressure::default();
        };
        // The fluid's density ρ0 (mass per area), not the summation density at rest.
        let balanced = match self.balancing_outlet() {
            Some(_) => self.params.body_acceleration(self.frame_acceleration)[0],
            None => 0.0,
        };
        HydrostaticPressure {
            gradient: self.params.rho0 * (balanced - self.bulk_acceleration),
            x_ref: open.x_max,
        }
    }

    /// Adami: the no-slip velocity each wall particle shows the fluid.
    fn extrapolate_wall_velocity(&mut self) {
        interaction_velocities(
            &self.particles,
            &self.workspace.pairs,
            &mut self.workspace.interaction_velocity,
        );
    }

    /// Morris viscosity plus body force and frame acceleration, at the step's start.
    fn viscous_and_body_forces(&mut self) {
        let body = self.unbalanced_body_acceleration();
        morris1997_viscosity::non_pressure_acceleration(
            &mut self.workspace,
            &self.particles,
            self.params.nu * self.params.viscous_lattice_correction,
            self.params.rho_rest,
            body,
        );
    }

    /// Refuse a step whose relaxation left NaN, a density error beyond the scene's bound,
    /// or speeds far beyond the flow's scale; the particles are still those of the step's start.
    fn check_stability(&self, r: &Relaxation) -> Result<(), SimError> {
        let unstable = |cause: String| {
            Err(SimError::Unstable {
                time: self.time,
                cause,
            })
        };
        if !r.max_error.is_finite() {
            return unstable("density became NaN or infinite".into());
        }
        if r.max_error > self.scene.solver.density_error_limit {
            // Where: the particle with the largest predicted density error.
            let (ps, ws, rest) = (&self.particles, &self.workspace, self.params.rho_rest);
            let worst = (0..ps.len())
                .filter(|&i| ps.kind[i] == Kind::Fluid)
                .max_by(|&a, &b| {
                    let e = |i: usize| (ws.rho_star[i] - rest).abs();
                    e(a).total_cmp(&e(b))
                });
            let at = worst.map_or(String::new(), |i| {
                format!(" at ({:.3}, {:.3})", ps.x[i], ps.y[i])
            });
            return unstable(format!(
                "density error {:.3}{at} exceeds solver.density_error_limit = {}",
                r.max_error, self.scene.solver.density_error_limit
            ));
        }
        let ws = &self.workspace;
        let limit = 50.0 * self.params.u_ref.max(self.inflow[0].hypot(self.inflow[1]));
        let ps = &self.particles;
        // The first fluid particle (in index order) that fails, found in parallel.
        // Squared speeds: no hypot per particle. An overflowing square is +inf, above the limit.
        let limit2 = limit * limit;
        let finite = |i: usize| {
            ws.vxs[i].is_finite()
                && ws.vys[i].is_finite()
                && ws.xs[i].is_finite()
                && ws.ys[i].is_finite()
        };
        let fails = |i: usize| !finite(i) || ws.vxs[i] * ws.vxs[i] + ws.vys[i] * ws.vys[i] > limit2;
        let first = (0..ps.len())
            .into_par_iter()
            .find_first(|&i| ps.kind[i] == Kind::Fluid && fails(i));
        if let Some(i) = first {
            // The particle failed one of the two tests above; say which.
            if !finite(i) {
                return unstable(format!(
                    "fluid particle at ({:.3}, {:.3}) got a non-finite velocity or position",
                    ps.x[i], ps.y[i]
                ));
            }
            let speed = ws.vxs[i].hypot(ws.vys[i]);
            return unstable(format!(
                "fluid particle at ({:.3}, {:.3}) reached speed {speed:.3e}, beyond 50 × the reference speed",
                ps.x[i], ps.y[i]
            ));
        }
        Ok(())
    }

    /// The seed's §2.2: each pair in a buffer moves as one rigid body (translation and rotation)
    /// instead of as two free particles; its separation and diameter follow its depth ε.
    fn move_pairs_rigidly(&mut self, dt: f64) {
        if self.regions.is_empty() {
            return;
        }
        let (pairs, orphans) = pair_members(&self.particles);
        let ws = &mut self.workspace;
        let ps = &mut self.particles;
        let mut motion = PairMotion {
            x: &ps.x,
            y: &ps.y,
            mass: &ps.mass,
            spin: &ps.spin,
            span: &ps.pair_span,
            xs: &mut ws.xs,
            ys: &mut ws.ys,
            vxs: &mut ws.vxs,
            vys: &mut ws.vys,
        };
        let mut spins = Vec::with_capacity(pairs.len());
        for &[a, b] in &pairs {
            let (a, b) = (a as usize, b as usize);
            let zone = &self.regions.buffers[ps.level[a] as usize];
            let per = self.periodicity;
            spins.push(move_pair(
                &mut motion,
                a,
                b,
                zone,
                self.params.rho0,
                dt,
                per,
            ));
        }
        for (&[a, b], spin) in pairs.iter().zip(spins) {
            ps.spin[a as usize] = spin;
            ps.spin[b as usize] = spin;
        }
        ws.pair_members = pairs;
        ws.pair_orphans = orphans;
    }

    /// The seed's §2.2: split coarse particles entering a buffer, release pairs at its fine
    /// side, pair fine particles in it, merge pairs at its coarse side.
    fn split_and_merge(&mut self) -> BufferExchange {
        if self.regions.is_empty() {
            return BufferExchange::default();
        }
        let ctx = split_merge::Context {
            regions: &self.regions,
            h_factor: self.scene.particles.h_factor,
            periodicity: self.periodicity,
        };
        let ws = &self.workspace;
        split_merge::exchange(
            &mut self.particles,
            &ws.pairs,
            (&ws.pair_members, &ws.pair_orphans),
            ctx,
            &mut self.totals.buffers,
        )
    }

    /// A fluid particle the relaxation would leave inside the cylinder goes back onto its
    /// surface, without its velocity into the body (a safety net that ordinary runs rarely use).
    fn keep_fluid_out_of_cylinder(&mut self) -> Contacts {
        let Some(c) = &self.scene.cylinder else {
            return Contacts::default();
        };
        let body = Body {
            center: c.center,
            radius: 0.5 * c.diameter,
        };
        let ws = &mut self.workspace;
        push_out_of_body(
            &self.particles,
            body,
            self.periodicity,
            [&mut ws.xs, &mut ws.ys, &mut ws.vxs, &mut ws.vys],
        )
    }

    /// Write the relaxed end-of-step state into the particles; returns the force on the
    /// cylinder, which includes the momentum `contact_impulse` the contact rule took from the
    /// fluid in this step and the Froude–Krylov force of the hydrostatic pressure (the bulk
    /// flow's, and a balanced body force's).
    fn commit_relaxed_state(&mut self, dt: f64, contact_impulse: [f64; 2]) -> Force {
        let hydrostatic = self.hydrostatic_pressure();
        let ws = &self.workspace;
        let ps = &mut self.particles;
        let kind = &ps.kind;
        let fields = (
            &mut ps.vx[..],
            &mut ps.vy[..],
            &mut ps.rho[..],
            &mut ps.apx[..],
            &mut ps.apy[..],
            &mut ps.x[..],
            &mut ps.y[..],
            &mut ps.p[..],
        );
        fields
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (vx, vy, rho, apx, apy, x, y, p))| {
                if kind[i] == Kind::Fluid {
                    *vx = ws.vxs[i];
                    *vy = ws.vys[i];
                    *rho = ws.rho_star[i];
                    *apx = ws.ap[i][0];
                    *apy = ws.ap[i][1];
                }
                if kind[i] != Kind::Wall {
                    *x = ws.xs[i];
                    *y = ws.ys[i];
                }
                *p = ws.p[i];
            });
        let correction = &ws.divergence_free.correction;
        if correction.len() == ps.len() {
            ps.p_density.copy_from_slice(correction);
        }
        let force = match &self.scene.cylinder {
            Some(c) => cylinder_force(
                ps,
                c,
                self.scene.particles.spacing,
                &ws.av_wall,
                [
                    contact_impulse[0] / dt + hydrostatic.froude_krylov_force(c.area()),
                    contact_impulse[1] / dt,
                ],
                self.params.rho0,
                self.params.u_ref,
            ),
            None => Force::default(),
        };
        self.last_force = force;
        force
    }

    /// Vorticity for every particle, then the shifting of the fluid (Lind et al. 2012).
    fn shift_particles(&mut self, dt: f64) {
        // The gradients use the end-of-step velocities.
        let ps = &self.particles;
        self.workspace
            .interaction_velocity
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, v)| {
                if ps.kind[i] != Kind::Wall {
                    *v = [ps.vx[i], ps.vy[i]];
                }
            });
        let s = lind2012_shifting::Shifting {
            coefficient: self.scene.solver.shifting,
            max_shift: self.scene.solver.max_shift,
            dt,
            rho0: self.params.rho_rest,
            reference_speed: self.params.u_ref,
            anti_clumping: self.scene.solver.anti_clumping,
            h_factor: self.scene.particles.h_factor,
        };
        lind2012_shifting::vorticity_and_shift(&mut self.workspace, &self.particles, s);
        // A pair shifts as one body: both members take the mean of their shifts.
        for &[a, b] in &self.workspace.pair_members {
            let (a, b) = (a as usize, b as usize);
            let shift = &mut self.workspace.shift;
            let mean: [f64; 4] = std::array::from_fn(|c| 0.5 * (shift[a][c] + shift[b][c]));
            shift[a] = mean;
            shift[b] = mean;
        }
        let ws = &self.workspace;
        let per = self.periodicity;
        let shifting = s.coefficient > 0.0;
        let ps = &mut self.particles;
        let kind = &ps.kind;
        (
            &mut ps.x[..],
            &mut ps.y[..],
            &mut ps.vx[..],
            &mut ps.vy[..],
            &mut ps.vorticity[..],
        )
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (x, y, vx, vy, vorticity))| {
                *vorticity = ws.vorticity[i];
                if kind[i] == Kind::Fluid && shifting {
                    let [sx, sy, du, dv] = ws.shift[i];
                    (*x, *y) = per.wrap(*x + sx, *y + sy);
                    *vx += du;
                    *vy += dv;
                }
            });
    }

    fn exchange_open_boundaries(&mut self) -> StripExchange {
        match &mut self.open {
            Some(open) => {
                open.exchange(&mut self.particles, self.params.rho_rest, self.periodicity)
            }
            None => StripExchange::default(),
        }
    }

    fn record_totals(&mut self, r: &Relaxation, ex: &StripExchange) {
        let t = &mut self.totals;
        t.steps += 1;
        t.iterations += r.iterations as u64;
        t.max_density_error = t.max_density_error.max(r.max_error);
        t.mass_in += ex.mass_in;
        t.mass_out += ex.mass_out;
        t.particles_entered += ex.entered as u64;
        t.particles_left += ex.left as u64;
        t.backflow_removed += ex.backflow_removed as u64;
        t.outlet_reentered += ex.reentered as u64;
        t.fluid_particle_steps += self.particles.count(Kind::Fluid) as u64;
    }

    // ---- co-simulation controls -------------------------------------------------------------

    /// Set the inflow velocity (u, v) from now on (the scene's start-up ramp still applies
    /// until its end). u must be ≥ 0: the inflow strip cannot reverse.
    pub fn set_inflow(&mut self, u: f64, v: f64) -> Result<(), SimError> {
        if !u.is_finite() || !v.is_finite() {
            return Err(SimError::InvalidArgument(format!(
                "inflow ({u}, {v}) is not finite"
            )));
        }
        if self.open.is_none() {
            return Err(SimError::InvalidArgument(
                "this scene has no inflow (domain.x_boundary is periodic)".into(),
            ));
        }
        if u < 0.0 {
            return Err(SimError::InvalidArgument(format!(
                "inflow u = {u} < 0: reversed inflow is not supported"
            )));
        }
        let limit = 100.0 * self.params.u_ref;
        if u.hypot(v) > limit {
            return Err(SimError::InvalidArgument(format!(
                "inflow speed {} exceeds 100 × the reference velocity",
                u.hypot(v)
            )));
        }
        self.inflow = [u, v];
        Ok(())
    }

    /// Set the acceleration (ax, ay) of the cylinder's frame: every fluid particle feels −(ax, ay).
    /// With `set_inflow(U − V_c)` this moves the cylinder with velocity V_c(t).
    pub fn set_frame_acceleration(&mut self, ax: f64, ay: f64) -> Result<(), SimError> {
        if !ax.is_finite() || !ay.is_finite() {
            return Err(SimError::InvalidArgument(format!(
                "frame acceleration ({ax}, {ay}) is not finite"
            )));
        }
        self.frame_acceleration = [ax, ay];
        Ok(())
    }

    /// The inflow at the current time, after the start-up ramp and with the scene's cross-stream
    /// kick (if any) added.
    pub fn ramped_inflow(&self) -> [f64; 2] {
        self.ramped_inflow_at(self.time)
    }

    /// The inflow at time `t` with the present target (u, v).
    fn ramped_inflow_at(&self, t: f64) -> [f64; 2] {
        let inflow = self.scene.inflow.as_ref();
        let ramp = inflow.map_or(0.0, |f| f.ramp_time);
        let factor = if ramp > 0.0 && t < ramp {
            0.5 * (1.0 - (std::f64::consts::PI * t / ramp).cos())
        } else {
            1.0
        };
        let kick = inflow
            .and_then(|f| f.kick.as_ref())
            .map_or(0.0, |k| k.velocity(t));
        [self.inflow[0] * factor, self.inflow[1] * factor + kick]
    }

    // ---- state --------------------------------------------------------------------------------

    /// A copy of the evolving state.
    pub fn save_state(&self) -> State {
        State {
            particles: self.particles.clone(),
            time: self.time,
            inflow: self.inflow,
            frame_acceleration: self.frame_acceleration,
            totals: self.totals,
            last_force: self.last_force,
            bulk_acceleration: self.bulk_acceleration,
            bulk_inflow: self.bulk_inflow,
        }
    }

    /// Continue from a saved state (of a simulation of the same scene).
    pub fn restore_state(&mut self, state: &State) {
        self.particles = state.particles.clone();
        self.time = state.time;
        self.inflow = state.inflow;
        self.frame_acceleration = state.frame_acceleration;
        self.totals = state.totals;
        self.last_force = state.last_force;
        self.bulk_acceleration = state.bulk_acceleration;
        self.bulk_inflow = state.bulk_inflow;
        // Scratch memory only: every step rebuilds what it needs from the state.
        self.workspace = Workspace::default();
    }

    // ---- read-outs ----------------------------------------------------------------------------

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn parameters(&self) -> &Parameters {
        &self.params
    }
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    /// Mutable particles, to set up initial fields in tests and studies. Changing the number of
    /// particles or their kinds breaks the bookkeeping; change values only.
    pub fn particles_mut(&mut self) -> &mut Particles {
        &mut self.particles
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn inflow(&self) -> [f64; 2] {
        self.inflow
    }
    pub fn frame_acceleration(&self) -> [f64; 2] {
        self.frame_acceleration
    }
    /// Force on the cylinder at the end of the last step (zero without a cylinder).
    pub fn force(&self) -> Force {
        self.last_force
    }
    /// What the initial packing did (`geometry/packing.rs`).
    pub fn packing(&self) -> &PackingReport {
        &self.packing
    }
    pub fn totals(&self) -> &RunTotals {
        &self.totals
    }
    pub fn stage_times(&self) -> &StageTimes {
        &self.stage_times
    }
    pub fn fluid_count(&self) -> usize {
        self.particles.count(Kind::Fluid)
    }
    /// Current fluid mass.
    pub fn fluid_mass(&self) -> f64 {
        self.particles.mass_of(Kind::Fluid)
    }
    /// Interacting pairs of the last step (self pairs included): the pair table, within the
    /// pair's support h_i + h_j, that the step's loops run over.
    pub fn interacting_pairs(&self) -> usize {
        self.workspace.pairs.len()
    }

    /// Vorticity, velocity and pressure at a point by Shepard interpolation over the fluid (the
    /// pressure with its hydrostatic part, exact at the point).
    pub fn probe(&self, x: f64, y: f64) -> ProbeValues {
        let mut values = probe_values(
            &self.particles,
            self.periodicity,
            self.params.h_max,
            x,
            y,
            None,
        );
        values.p += self.hydrostatic_pressure().at(x);
        values
    }

    /// Values at the scene's probes.
    pub fn probes(&self) -> Vec<ProbeValues> {
        self.scene
            .probes
            .iter()
            .map(|p| self.probe(p.x, p.y))
            .collect()
    }

    #[cfg(feature = "cli")]
    pub(crate) fn periodicity(&self) -> Periodicity {
        self.periodicity
    }

    #[cfg(feature = "cli")]
    pub(crate) fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The buffers between resolutions (empty for a single-resolution scene).
    pub fn regions(&self) -> &Regions {
        &self.regions
    }

    fn max_speed(&self) -> f64 {
        let ps = &self.particles;
        (0..ps.len())
            .into_par_iter()
            .filter(|&i| ps.kind[i] != Kind::Wall)
            .map(|i| ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i])
            .reduce(|| 0.0, f64::max)
            .sqrt()
    }
}
