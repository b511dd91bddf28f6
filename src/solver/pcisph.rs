//! Density relaxation by prediction and correction (the seed's §2.1; PCISPH of Solenthaler &
//! Pajarola 2009): from the step's start, predict the velocity and move the particles, take the
//! density there, raise the pressure by the density error, recompute the pressure acceleration,
//! and move again from the step's *start* positions — K times (the seed's K = 10), or until the
//! mean residual is below a tolerance.
//!
//! Choices made here, each for a measured reason (see `docs/validation.md`):
//! * Split: viscosity and body force are computed first, at the step's start (PCISPH's order),
//!   so the pressure is relaxed with them included.
//! * The density at the moved positions is the first-order expansion of the summation density
//!   about the step's start, ρ*_i = ρⁿ_i + Δt Σ_j m_j (v*_i − v*_j) · ∇_i W_ij, with the kernel
//!   terms of the step's start. Re-summing at the moved positions adds the second-order change
//!   of the summation density under shear of the particle lattice, an artefact as large as the
//!   physical pressure signal that wrecked a Taylor–Green vortex within 30 steps.
//! * The target is ρ_target = ρⁿ + γ (ρ_rest − ρⁿ): each step removes the fraction γ of the
//!   density error it starts with, and otherwise asks for a divergence-free motion. A step
//!   shorter than the stable one (s = Δt/Δt_stable < 1, a co-simulation step's remainder)
//!   removes s² γ of the error and keeps the share 1 − s of its starting compression rate: its
//!   pressure, and the force on the cylinder, are those of a full step whatever Δt.
//! * Corrector (`solver.method`): by default the K iterations are GMRES iterations on the
//!   step's pressure equation Δt² ρ_i ∇·(∇p/ρ)_i = ρ_target,i − ρ*_i(p = 0) (compact SPH
//!   Laplacian, two-level preconditioner in `coarse.rs`); `"pcisph"` keeps the plain corrector
//!   p += δ (ρ_target − ρ*) with the PCISPH stiffness δ, at half the prototype value (the
//!   prototype assumes only particle i moves while its neighbours move too; the full value
//!   over-corrects and, at K = 30, diverges). Plain PCISPH leaves the long pressure waves to
//!   later steps, where they ring (Cd swinging 0.6–6 in the seed's domain).
//! * The pressure force is the difference form −Σ_j m_j/(ρ_i ρ_j) (p_j − p_i) ∇_i W_ij: a
//!   uniform pressure exerts no force, so the negative pressure of the wake cannot pull
//!   particles together (tensile instability).
//! * Gradient correction (`solver.gradient_correction`): by default the divergence in the
//!   predicted density carries each fluid particle's kernel gradient correction L_i
//!   (`bonet1999_gradient_correction.rs`): on disordered particles the uncorrected divergence
//!   reads a divergence-free shear as a compression, and the pressure that removes it is noise
//!   that the force on the cylinder carries. The pressure gradient keeps the perfect lattice's
//!   scalar on the difference form, which conserves momentum; `"kernel"` corrects it by L_i
//!   too (as much less noise, but a Taylor–Green box gains energy), and `"lattice"` corrects
//!   neither (bitwise the solver before 2026-12-23).
//! * Density correction (`solver.density_correction`): by default the one solve's pressure
//!   removes the divergence and the error's share γ together, and moves the fluid with both.
//!   `"positions"` solves for the divergence alone (the step's pressure and velocities), then
//!   again with the error's share added, keeping only that solve's positions: the correction
//!   moves the particles without accelerating the fluid, and the lift's noise falls to a third
//!   at Re = 100 for one more solve on the same operator (docs/validation.md).

use crate::geometry::ROWS_PER_CHUNK;
use crate::kernel::WendlandC2;
use crate::particles::{Kind, Particles};
use rayon::prelude::*;

use super::bonet1999_gradient_correction as kgc;
use super::vectors::{axpy, axpy_then_dot, copy_into, masked_dot, masked_sum, scale_into};
use super::{Simulation, Workspace};
use crate::scene::{DensityCorrection, GradientCorrection, OutletPressure, RelaxationMethod};

/// Σ_j |∇W_ij|² + |Σ_j ∇W_ij|² over a full square-lattice neighbourhood of spacing 1 with
/// h = h_factor (the prototype particle of PCISPH). For spacing d the sums scale as d⁻⁶, which
/// gives the stiffness δ = d² / (2 Δt² S) used in [`stiffness`].
pub fn prototype_gradient_sum(h_factor: f64) -> f64 {
    let reach = (2.0 * h_factor).ceil() as i64 + 1;
    let (mut sum_sq, mut gx, mut gy) = (0.0, 0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            if i == 0 && j == 0 {
                continue;
            }
            let (x, y) = (i as f64, j as f64);
            let g = WendlandC2::grad_over_r((x * x + y * y).sqrt(), h_factor);
            sum_sq += g * g * (x * x + y * y);
            gx += g * x;
            gy += g * y;
        }
    }
    sum_sq + gx * gx + gy * gy
}

/// Σ_j W_ij d² over a perfect square lattice (self included) with h = h_factor · d.
pub fn lattice_density_factor(h_factor: f64) -> f64 {
    let reach = (2.0 * h_factor).ceil() as i64 + 1;
    let mut sum = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            sum += WendlandC2::w(((i * i + j * j) as f64).sqrt(), h_factor);
        }
    }
    sum
}

/// The pressure acceleration's error on a perfect lattice, corrected: the exact over the
/// discrete gradient of a linear pressure field, ρ0 / (ρ_i L) with L = −Σ_j V_j x_j² (1/r) dW/dr
/// the kernel's moment and V_j = d² ρ0 / ρ_j the volumes the solver's densities give (≈ 1.048
/// for h = 1.3 d). Without it the fluid feels 0.954 of ∇p: the pressure of a resting column
/// read 4.8 % too steep, and every pressure the solver reported — the force on the cylinder's
/// pressure part with it — 4.8 % too large for the flow it drives.
pub fn pressure_lattice_correction(h_factor: f64) -> f64 {
    let reach = (2.0 * h_factor).ceil() as i64 + 1;
    let mut moment = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            let r2 = (i * i + j * j) as f64;
            if r2 > 0.0 {
                moment -= WendlandC2::grad_over_r(r2.sqrt(), h_factor) * (i * i) as f64;
            }
        }
    }
    // Unit spacing and mass: ρ_i = ρ_j = the lattice's kernel sum.
    let density = lattice_density_factor(h_factor);
    density * density / moment
}

/// PCISPH stiffness δ for a particle of diameter d (mass ρ0 d²): p += δ (ρ* − ρ0), with the
/// pressure acceleration's lattice correction c (the density responds c times as strongly).
#[inline(always)]
pub fn stiffness(d: f64, dt: f64, prototype_sum: f64, correction: f64) -> f64 {
    0.5 * d * d / (2.0 * dt * dt * prototype_sum * correction)
}

/// What evaluating a pressure field in this step depends on besides the particles.
#[derive(Debug, Clone, Copy)]
struct StepConstants {
    dt: f64,
    rho_rest: f64,
    /// The body acceleration the fluid feels (`Simulation::unbalanced_body_acceleration`).
    body: [f64; 2],
    /// The bulk flow's streamwise acceleration, which the inflow strip shares with the fluid
    /// (`Simulation::bulk_flow_acceleration`): the strip is no wall the fluid is pressed against.
    bulk: f64,
    /// The pressure acceleration's lattice correction ([`pressure_lattice_correction`]).
    correction: f64,
    /// Each fluid particle's own correction (`ws.gradient_correction`) of the pressure gradient,
    /// instead of the lattice's scalar (`"kernel"`).
    kernel_gradient: bool,
    /// The same correction of the divergence in the predicted density (`"divergence"`, the
    /// default, and `"kernel"`).
    kernel_divergence: bool,
    /// ρ_rest / ρ0: the summation density reads the resting lattice ρ_rest = 1.0105 ρ0 (the
    /// lattice's kernel sum), while the fluid's inertia is its mass per area, ρ0.
    rest_over_rho0: f64,
    /// `solver.outlet_pressure = "fixed-mean"`: the outlet's pressure follows the face's.
    outlet_fixed_mean: bool,
}

/// What one relaxation did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Relaxation {
    /// Corrector iterations (of both solves with `solver.density_correction = "positions"`).
    pub iterations: usize,
    /// Mean |ρ* − ρ_target| / ρ_rest at the last iteration (what the tolerance is tested on).
    pub residual: f64,
    /// Mean and largest |ρ* − ρ0| / ρ0 over the fluid at the last iteration.
    pub mean_error: f64,
    pub max_error: f64,
    /// The step's pressure equation (of the step's pressure, the first solve with `"positions"`)
    /// before and after its iterations: the rms of its residual over the fluid relative to
    /// ρ_rest. The corrector's convergence; for GMRES the compact-Laplacian system it solves,
    /// whose pressure then moves the particles through the full SPH pressure force, so
    /// `residual` (the density's) has a floor of that difference that this one does not.
    pub solve_initial_residual: f64,
    pub solve_final_residual: f64,
}

impl Simulation {
    /// Relax the density: leaves the predicted end-of-step positions, velocities, density and
    /// pressure in the workspace (`xs, ys, vxs, vys, rho_star, p, ap`); the particles are not
    /// touched, so a step found unstable afterwards leaves the state at the step's start.
    pub(super) fn relax_density(&mut self, dt: f64, stable_dt: f64) -> Relaxation {
        let body = self.unbalanced_body_acceleration();
        let ps = &self.particles;
        let ws = &mut self.workspace;
        let n = ps.len();
        let rho_rest = self.params.rho_rest;
        ws.boundary.clear();
        ws.boundary
            .extend((0..n as u32).filter(|&i| ps.kind[i as usize] != Kind::Fluid));
        ws.p.clear();
        ws.ap.clear();
        let memory = self.scene.solver.pressure_memory;
        if memory > 0.0 {
            // Start from (a fraction of) the last step's pressure and pressure acceleration.
            ws.p.extend(ps.p.iter().map(|&p| memory * p));
            ws.ap.extend(
                ps.apx
                    .iter()
                    .zip(&ps.apy)
                    .map(|(&x, &y)| [memory * x, memory * y]),
            );
        } else {
            // PCISPH proper: the pressure is built up afresh in every step.
            ws.p.resize(n, 0.0);
            ws.ap.resize(n, [0.0; 2]);
        }
        // In a closed or periodic box the mean density cannot change: relax toward it.
        let closed = self.open.is_none();
        // A step of the stable Δt removes the share γ of the density error it starts with and
        // the whole compression rate of its starting velocity. A shorter one (a co-simulation
        // step's remainder, s = Δt / Δt_stable) removes s² γ of the error and s of the rate: the
        // pressure of a full step, acting for Δt, so the force on the cylinder does not depend
        // on the step's length. Removing all of it in a short step takes a pressure growing as
        // 1/Δt² and 1/Δt: with that, Cd read 2.45 after a step of 0.01, 1.63 after 0.0075, −56
        // after 0.002, and a step of 1e-9 went unstable.
        let share = (dt / stable_dt).min(1.0);
        let gamma = self.scene.solver.density_relaxation * share * share;
        // `solver.density_correction = "positions"`: the first solve asks for the divergence
        // alone, and the error's share γ comes in a second one that only moves the particles.
        let by_positions =
            self.scene.solver.density_correction == DensityCorrection::Positions && gamma > 0.0;
        let reference = set_density_targets(ws, ps, rho_rest, closed);
        if !by_positions {
            add_error_share(ws, ps, gamma, reference);
        }
        set_start_volumes(ws, ps);
        let correction = self.params.pressure_lattice_correction;
        let (kernel_gradient, kernel_divergence) = match self.scene.solver.gradient_correction {
            GradientCorrection::Lattice => (false, false),
            GradientCorrection::Kernel => (true, true),
            GradientCorrection::Divergence => (false, true),
        };
        // The gradient is corrected only where the divergence is too (`"kernel"`): the
        // divergence's flag decides whether the matrices are made.
        if kernel_divergence {
            // The lattice's scalar without its density factor, which the acceleration applies
            // apart (`pressure_acceleration`): on a perfect lattice it is L_i.
            set_gradient_corrections(ws, ps, correction * self.params.rho0 / rho_rest);
        }
        if share < 1.0 {
            keep_compression(ws, ps, dt * (1.0 - share), kernel_divergence);
        }
        let (iterations, tolerance) = match self.scene.solver.tolerance {
            Some(tol) => (self.scene.solver.max_iterations, Some(tol)),
            None => (self.scene.solver.iterations, None),
        };
        let constants = StepConstants {
            dt,
            rho_rest,
            body,
            bulk: self.bulk_acceleration,
            correction,
            kernel_gradient,
            kernel_divergence,
            rest_over_rho0: rho_rest / self.params.rho0,
            outlet_fixed_mean: self.scene.solver.outlet_pressure == OutletPressure::FixedMean,
        };
        let method = self.scene.solver.method;
        if method == RelaxationMethod::Gmres {
            let b = self.layout.bounds;
            // Cells about twelve spacings of their own particles wide, at most about a
            // thousand: at 250 cells of one size, a 50 × 32 D domain's cells were 25 spacings
            // of D/10 and 50 of D/20 wide, and GMRES(10) took a long-wave residual down by only
            // a third a step; with some nested layouts it grew step after step into a
            // domain-wide oscillation (docs/validation.md, "The coarse cells").
            let reach = WendlandC2::SUPPORT * self.params.h_max;
            let spacing = self.scene.particles.spacing;
            ws.coarse.aggregate(ps, b, self.periodicity, spacing, reach);
        }
        let prototype_sum = self.prototype_sum;
        // `again`: the step's second solve, on the operator the first one built.
        let solve = |ws: &mut Workspace, again: bool, iterations: usize| match method {
            RelaxationMethod::Pcisph => {
                let mut report = Relaxation::default();
                for k in 1..=iterations {
                    evaluate(ws, ps, constants);
                    if k == 1 {
                        report.solve_initial_residual = rms_residual(ws, ps, rho_rest);
                    }
                    // p_i += δ_i (ρ*_i − ρ_target,i)
                    for i in 0..n {
                        if ps.kind[i] == Kind::Fluid {
                            ws.p[i] -= stiffness(ps.diameter[i], dt, prototype_sum, correction)
                                * ws.residual[i];
                        }
                    }
                    if closed {
                        remove_mean_pressure(&mut ws.p, ps);
                    }
                    let (residual, mean, max) = density_errors(ws, ps, rho_rest);
                    report = Relaxation {
                        iterations: k,
                        residual,
                        mean_error: mean,
                        max_error: max,
                        ..report
                    };
                    if tolerance.is_some_and(|tol| residual < tol) {
                        break;
                    }
                }
                report
            }
            RelaxationMethod::Gmres => {
                gmres(ws, ps, constants, closed, iterations, tolerance, again)
            }
        };
        ws.divergence_free.correction.clear();
        let mut report = solve(ws, false, iterations);
        evaluate(ws, ps, constants);
        if method == RelaxationMethod::Pcisph {
            // The plain corrector's equation is the density's itself.
            report.solve_final_residual = rms_residual(ws, ps, rho_rest);
        }
        if by_positions {
            // The divergence-free solve's pressure, acceleration and velocities are the step's;
            // the second solve adds the error's share to the targets, and only its positions
            // are kept. Both solves' iterations are counted.
            let DivergenceFree { vx, vy, p, ap, .. } = &mut ws.divergence_free;
            copy_into(vx, &ws.vxs);
            copy_into(vy, &ws.vys);
            copy_into(p, &ws.p);
            ap.clear();
            ap.extend_from_slice(&ws.ap);
            add_error_share(ws, ps, gamma, reference);
            // It starts from the divergence-free pressure plus the last step's correction: the
            // density error, and so the pressure that removes its share, changes little from
            // one step to the next.
            for i in 0..n {
                if ps.kind[i] == Kind::Fluid {
                    ws.p[i] += memory * ps.p_density[i];
                }
            }
            let second = self.scene.solver.position_iterations;
            // The step's pressure is the first solve's: its residuals are the ones reported.
            report.iterations += solve(ws, true, second).iterations;
            evaluate(ws, ps, constants);
            let kept = &mut ws.divergence_free;
            kept.correction.clear();
            kept.correction
                .extend(ws.p.iter().zip(&kept.p).map(|(full, div)| full - div));
        }
        let (residual, mean, max) = density_errors(ws, ps, rho_rest);
        let report = Relaxation {
            residual,
            mean_error: mean,
            max_error: max,
            ..report
        };
        move_from_start(ws, ps, dt, self.periodicity);
        if by_positions {
            let kept = &mut ws.divergence_free;
            std::mem::swap(&mut ws.vxs, &mut kept.vx);
            std::mem::swap(&mut ws.vys, &mut kept.vy);
            std::mem::swap(&mut ws.p, &mut kept.p);
            std::mem::swap(&mut ws.ap, &mut kept.ap);
        }
        report
    }
}

/// The divergence-free solve's results, held while the second solve of
/// `solver.density_correction = "positions"` finds the step's positions.
#[derive(Debug, Clone, Default)]
pub(crate) struct DivergenceFree {
    vx: Vec<f64>,
    vy: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<[f64; 2]>,
    /// The second solve's pressure less the first's, for the next step's warm start (empty
    /// when the step made no second solve).
    pub(crate) correction: Vec<f64>,
}

/// The corrector as a Krylov method: the K corrector iterations are GMRES(K) iterations (Saad &
/// Schultz 1986) on the step's pressure equation, right-preconditioned by the two-level
/// preconditioner (coarse cells solved directly, plus a Jacobi sweep). It converges the
/// long-wavelength pressure modes that plain PCISPH (a Richardson iteration) leaves to the
/// following steps — the domain-long inflow-to-outflow mode among them, whose lag otherwise
/// rings as a pressure wave — and, unlike BiCGSTAB (tried first), its residual never grows, so
/// a hard step cannot return a pressure worse than its warm start.
fn gmres(
    ws: &mut Workspace,
    ps: &Particles,
    constants: StepConstants,
    closed: bool,
    iterations: usize,
    tolerance: Option<f64>,
    operator_ready: bool,
) -> Relaxation {
    let StepConstants {
        dt, rho_rest, body, ..
    } = constants;
    let n = ps.len();
    // The step's vectors come from the workspace and go back to it: the solve allocates
    // nothing once the first steps have sized them (they were 6.4 MB a step in `seed`).
    let mut kv = std::mem::take(&mut ws.krylov);
    kv.fluid.clear();
    kv.fluid.extend(ps.kind.iter().map(|&k| k == Kind::Fluid));
    let KrylovVectors {
        fluid,
        rhs,
        f_zero,
        r,
        z,
        w,
        zero_pressure,
        basis,
        directions,
        hess,
        cs,
        sn,
        g,
        y,
    } = &mut kv;
    let fluid: &[bool] = fluid;
    let fluid_count = fluid.iter().filter(|&&f| f).count().max(1) as f64;
    let dot = |a: &[f64], b: &[f64]| masked_dot(a, b, fluid);
    // Right-hand side: the density residual with no pressure at all, r(0) = ρ_target − ρ*(0).
    zero_pressure.clear();
    zero_pressure.resize(n, 0.0);
    let x0 = std::mem::replace(&mut ws.p, std::mem::take(zero_pressure));
    if operator_ready {
        // The step's second solve: its targets are the first's plus the error's share, and
        // r(0) changes by just that (the first solve's right-hand side is still here).
        for i in 0..n {
            if fluid[i] {
                rhs[i] += ws.error_share[i];
            }
        }
    } else {
        if body == [0.0; 2] {
            // No pressure and no body force for the walls to extrapolate: no pressure
            // acceleration.
            ws.ap.clear();
            ws.ap.resize(n, [0.0; 2]);
            predict_velocities(ws, ps, dt);
            predict_density(ws, ps, dt, rho_rest, constants.kernel_divergence);
        } else {
            evaluate(ws, ps, constants);
        }
        copy_into(rhs, &ws.residual);
    }
    if closed {
        // A closed box cannot change its volume: only the zero-mean part of the residual can
        // be removed (the operator's range), the rest is left to the density relaxation γ.
        let mean = masked_sum(rhs, fluid) / fluid_count;
        for i in 0..n {
            if fluid[i] {
                rhs[i] -= mean;
            }
        }
    }
    let rhs: &[f64] = rhs;
    // Operator: the density change a pressure field makes, Δt² ρ_i ∇·(∇p/ρ)_i, with the compact
    // SPH Laplacian; boundary pressures follow the fluid's by extrapolation (affine, so
    // A y = F(y) − F(0)).
    // A second solve in the same step (`solver.density_correction = "positions"`) has the
    // same operator, F(0) and coarse factors: only its right-hand side is new.
    if !operator_ready {
        set_laplacian_coefficients(ws, ps, dt, constants.correction);
        pressure_laplacian(ws, ps, constants, f_zero, |_, f| f);
    }
    let f_zero: &[f64] = f_zero;
    // The Jacobi diagonal, summed as the operator was built: held apart while `apply` borrows
    // the workspace, and put back with the coarse level at the end.
    let jacobi = std::mem::take(&mut ws.operator.diagonal);
    let diagonal: &[f64] = &jacobi;
    if !operator_ready {
        let Workspace {
            coarse, operator, ..
        } = &mut *ws;
        coarse.factorise(ps, operator, closed);
    }
    let coarse = std::mem::take(&mut ws.coarse);
    let apply = |ws: &mut Workspace, y: &[f64], out: &mut Vec<f64>| {
        ws.p.resize(n, 0.0);
        ws.p.par_iter_mut().zip(y).for_each(|(p, &y)| *p = y);
        // In a closed box the constant pressure is in the operator's null space: a slight
        // shift of the diagonal makes the system regular without changing its other modes.
        let shift = if closed { 1e-6 } else { 0.0 };
        pressure_laplacian(ws, ps, constants, out, |i, f| {
            if fluid[i] {
                f - f_zero[i] + shift * diagonal[i] * y[i]
            } else {
                0.0
            }
        });
    };
    // Two-level preconditioner, additive: the coarse correction plus a Jacobi sweep on the same
    // vector, z = z_c + D⁻¹ v. The multiplicative form z_c + D⁻¹ (v − A z_c) converges a little
    // faster per iteration but costs a second operator product: in `seed` (t = 5 and t = 30)
    // its 10th residual was 1.2–1.3× lower, the step's density residual the same to four
    // digits, Cd within 0.001, for 11.6 % more instructions per step.
    // Both parts in one pass over the particles.
    let precondition = |v: &[f64], out: &mut Vec<f64>| {
        let cells = coarse.correction(v);
        out.resize(n, 0.0);
        out.par_iter_mut().enumerate().for_each(|(i, o)| {
            *o = 0.0;
            if let Some(cells) = &cells {
                *o += coarse.prolongated(cells, i);
            }
            if fluid[i] && diagonal[i] != 0.0 {
                *o += v[i] / diagonal[i];
            }
        });
    };
    let mut x = x0;
    apply(ws, &x, r);
    r.par_iter_mut().enumerate().for_each(|(i, r)| {
        *r = if fluid[i] { rhs[i] - *r } else { 0.0 };
    });
    // GMRES(K) with right preconditioning: the residual norm never grows, so a hard step can
    // only converge less, never return a worse pressure than it started from.
    let norm = |v: &[f64]| dot(v, v).sqrt();
    let beta = norm(r);
    // basis[..=k] and directions[..k] are the live vectors; the rest are kept for later steps.
    basis.resize_with(basis.len().max(iterations + 1), Vec::new);
    directions.resize_with(directions.len().max(iterations), Vec::new);
    hess.resize_with(hess.len().max(iterations + 1), Vec::new);
    for row in hess.iter_mut() {
        row.clear();
        row.resize(iterations, 0.0);
    }
    for v in [&mut *cs, &mut *sn, &mut *y] {
        v.clear();
        v.resize(iterations, 0.0);
    }
    g.clear();
    g.resize(iterations + 1, 0.0);
    g[0] = beta;
    let mut done = 0;
    let target = tolerance.map(|tol| tol * rho_rest * fluid_count.sqrt());
    if beta > 0.0 && beta.is_finite() {
        scale_into(&mut basis[0], 1.0 / beta, r);
        for k in 0..iterations {
            if target.is_some_and(|t| g[k].abs() < t) {
                break;
            }
            precondition(&basis[k], z);
            apply(ws, z, w);
            std::mem::swap(&mut directions[k], z);
            // Modified Gram–Schmidt, each projection's removal fused with the next one's dot
            // product (one pass over w for both, the same arithmetic), the last with |w|².
            let mut h = dot(w, &basis[0]);
            for m in 0..=k {
                hess[m][k] = h;
                let next = (m < k).then(|| &basis[m + 1][..]);
                h = axpy_then_dot(w, -h, &basis[m], next, fluid);
            }
            let h_next = h.sqrt();
            hess[k + 1][k] = h_next;
            // Previous Givens rotations, then a new one that zeroes hess[k+1][k].
            for m in 0..k {
                let (a, b) = (hess[m][k], hess[m + 1][k]);
                hess[m][k] = cs[m] * a + sn[m] * b;
                hess[m + 1][k] = -sn[m] * a + cs[m] * b;
            }
            let (a, b) = (hess[k][k], hess[k + 1][k]);
            let rr = a.hypot(b);
            if rr == 0.0 || !rr.is_finite() {
                break;
            }
            cs[k] = a / rr;
            sn[k] = b / rr;
            hess[k][k] = rr;
            hess[k + 1][k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            done = k + 1;
            if debug_residuals() {
                eprintln!(
                    "gmres {}: |r| {:.3e} (from {beta:.3e})",
                    k + 1,
                    g[k + 1].abs()
                );
            }
            if h_next <= 1e-300 {
                break;
            }
            scale_into(&mut basis[k + 1], 1.0 / h_next, w);
        }
        // Back substitution for the update coefficients.
        for m in (0..done).rev() {
            let mut acc = g[m];
            for l in m + 1..done {
                acc -= hess[m][l] * y[l];
            }
            y[m] = acc / hess[m][m];
        }
        for (m, z) in directions.iter().take(done).enumerate() {
            if y[m].is_finite() {
                axpy(&mut x, y[m], z);
            }
        }
        if closed {
            remove_mean_pressure(&mut x, ps);
        }
    }
    // |r| relative to ρ_rest, as an rms over the fluid.
    let scale = rho_rest * fluid_count.sqrt();
    let last = if done == 0 { beta } else { g[done].abs() };
    let (solve_initial_residual, solve_final_residual) = if beta.is_finite() {
        (beta / scale, last / scale)
    } else {
        (f64::INFINITY, f64::INFINITY)
    };
    // The pressure buffer the solve worked in is kept for the next step's zero start.
    *zero_pressure = std::mem::replace(&mut ws.p, x);
    ws.krylov = kv;
    ws.coarse = coarse;
    ws.operator.diagonal = jacobi;
    Relaxation {
        iterations: done,
        solve_initial_residual,
        solve_final_residual,
        ..Relaxation::default()
    }
}

/// `KARMAN_DEBUG` set: GMRES prints its residual after every iteration (a diagnostic for solver
/// work, read once per process rather than in the iteration loop).
fn debug_residuals() -> bool {
    static DEBUG: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DEBUG.get_or_init(|| std::env::var_os("KARMAN_DEBUG").is_some())
}

/// The vectors of the GMRES corrector, kept in the workspace between steps so that a step
/// allocates none of them.
#[derive(Debug, Clone, Default)]
pub(crate) struct KrylovVectors {
    fluid: Vec<bool>,
    rhs: Vec<f64>,
    /// The boundary extrapolation's part of the operator, F(0).
    f_zero: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
    /// The pressure buffer the operator is applied in, zeroed at the solve's start.
    zero_pressure: Vec<f64>,
    basis: Vec<Vec<f64>>,
    /// The preconditioned basis vectors, z_k = M⁻¹ v_k (right preconditioning).
    directions: Vec<Vec<f64>>,
    /// The Hessenberg matrix, its Givens rotations, the rotated residual and the update.
    hess: Vec<Vec<f64>>,
    cs: Vec<f64>,
    sn: Vec<f64>,
    g: Vec<f64>,
    y: Vec<f64>,
}

/// k_ij = Δt² ρ_i m_j 8/(ρ_i + ρ_j)² r_ij·∇_iW_ij / (r_ij² + 0.01 h_ij²): the pair coefficients
/// of F_i = Δt² ρ_i ∇·(∇p/ρ)_i = Σ_j k_ij (p_i − p_j), the compact SPH Laplacian of Cummins &
/// Rudman 1999. Its stencil is compact, so unlike the divergence of the pressure gradient it
/// has no checkerboard null space for a Krylov solver to fill. Computed once per step, straight
/// into the sparse matrix the corrector applies.
fn set_laplacian_coefficients(ws: &mut Workspace, ps: &Particles, dt: f64, correction: f64) {
    let Workspace {
        pairs,
        rho_start,
        operator,
        ..
    } = ws;
    let rho_start: &[f64] = rho_start;
    // Fluid rows only. Each keeps its pair-table row whole: the self pair (and a split pair's
    // coincident members) get k = 0 from r_ij = 0, and every other pair k_ij ≠ 0, since ∇W is
    // non-zero within the kernel's support.
    let fluid_row = |i: usize| ps.kind[i] == Kind::Fluid;
    // The diagonal: the neighbours whose pressure does not follow p_i (fluid and the
    // Dirichlet outlet; walls and inlet extrapolate it).
    let in_diagonal = |j: usize| matches!(ps.kind[j], Kind::Fluid | Kind::Outlet);
    let coefficient = |i: usize, q: &crate::geometry::Pair| -> f64 {
        let j = q.j as usize;
        let r2 = q.dx() * q.dx() + q.dy() * q.dy();
        let hij = 0.5 * (ps.h[i] + ps.h[j]);
        let rs = rho_start[i] + rho_start[j];
        // One division per pair.
        correction * dt * dt * rho_start[i] * ps.mass[j] * 8.0 * q.g() * r2
            / (rs * rs * (r2 + 0.01 * hij * hij))
    };
    operator.build(ps.len(), pairs, fluid_row, in_diagonal, coefficient);
}

/// out_i = finish(i, F_i), F_i = Σ_j k_ij (p_i − p_j) for the fluid, after extrapolating the
/// boundary pressures from `ws.p`: what the solve does with the product is done in the same
/// pass over the particles.
fn pressure_laplacian(
    ws: &mut Workspace,
    ps: &Particles,
    c: StepConstants,
    out: &mut Vec<f64>,
    finish: impl Fn(usize, f64) -> f64 + Sync,
) {
    extrapolate_boundary_pressure(ws, ps, c);
    out.resize(ps.len(), 0.0);
    ws.operator.apply(&ws.p, out, finish);
}

/// The pressure operator as a sparse matrix in compressed rows (u32 column, f32 coefficient):
/// it is applied some forty times per step, and this is a sixth of the pair table's memory
/// traffic.
#[derive(Debug, Clone, Default)]
pub(crate) struct SparseOperator {
    /// Row i is `cols[c][rows[i][0]..rows[i][1]]` (and `vals` alike), c = i / ROWS_PER_CHUNK:
    /// the pair table's chunks, so that each task fills its rows in one pass, without a
    /// counting pass and a serial running sum over all rows first.
    cols: Vec<Vec<u32>>,
    vals: Vec<Vec<f32>>,
    rows: Vec<[u32; 2]>,
    row_sum: Vec<f64>,
    /// Σ_j k_ij over each row's neighbours j that `in_diagonal` names (the Jacobi sweep's
    /// diagonal), summed as the row is built, while it is in cache.
    pub(crate) diagonal: Vec<f64>,
}

impl SparseOperator {
    /// The rows `has_row` of the pair table, each with its pairs' `coefficient` (the other rows
    /// empty), in parallel by chunk of rows. A row is two `extend`s of its pair-table row: no
    /// per-pair filter or capacity check, no row sum carried through memory (4.1 → 2.6 ms a
    /// step of `seed` on one thread, for 4 % more entries in the products). The row's sum and
    /// its diagonal (the entries whose column `in_diagonal` names) are read back from it while
    /// it is still in cache.
    fn build(
        &mut self,
        n: usize,
        pairs: &crate::geometry::PairTable,
        has_row: impl Fn(usize) -> bool + Sync,
        in_diagonal: impl Fn(usize) -> bool + Sync,
        coefficient: impl Fn(usize, &crate::geometry::Pair) -> f64 + Sync,
    ) {
        let chunks = n.div_ceil(ROWS_PER_CHUNK);
        self.cols.resize_with(chunks, Vec::new);
        self.vals.resize_with(chunks, Vec::new);
        self.rows.resize(n, [0; 2]);
        self.row_sum.resize(n, 0.0);
        self.diagonal.resize(n, 0.0);
        self.cols
            .par_iter_mut()
            .zip(self.vals.par_iter_mut())
            .zip(self.rows.par_chunks_mut(ROWS_PER_CHUNK))
            .zip(self.row_sum.par_chunks_mut(ROWS_PER_CHUNK))
            .zip(self.diagonal.par_chunks_mut(ROWS_PER_CHUNK))
            .enumerate()
            .for_each(|(c, ((((cols, vals), rows), sums), diagonals))| {
                cols.clear();
                vals.clear();
                let rows = rows.iter_mut().zip(sums).zip(diagonals);
                for (l, ((row, sum), diagonal)) in rows.enumerate() {
                    let i = c * ROWS_PER_CHUNK + l;
                    let first = cols.len();
                    if has_row(i) {
                        let row_pairs = pairs.of(i);
                        cols.extend(row_pairs.iter().map(|q| q.j));
                        vals.extend(row_pairs.iter().map(|q| coefficient(i, q) as f32));
                    }
                    *sum = vals[first..].iter().map(|&k| k as f64).sum();
                    *diagonal = cols[first..]
                        .iter()
                        .zip(&vals[first..])
                        .filter(|(&j, _)| in_diagonal(j as usize))
                        .map(|(_, &k)| k as f64)
                        .sum();
                    *row = [first as u32, cols.len() as u32];
                }
            });
    }

    /// Row i: its columns and coefficients.
    #[inline(always)]
    pub(crate) fn row(&self, i: usize) -> (&[u32], &[f32]) {
        let [s, e] = self.rows[i];
        let (c, s, e) = (i / ROWS_PER_CHUNK, s as usize, e as usize);
        (&self.cols[c][s..e], &self.vals[c][s..e])
    }

    /// out_i = finish(i, Σ_j k_ij (p_i − p_j)), the sum as p_i Σ_j k_ij − Σ_j k_ij p_j.
    fn apply(&self, p: &[f64], out: &mut [f64], finish: impl Fn(usize, f64) -> f64 + Sync) {
        out.par_iter_mut().enumerate().for_each(|(i, f)| {
            let (cols, vals) = self.row(i);
            let mut acc = 0.0;
            for (&j, &k) in cols.iter().zip(vals) {
                acc += k as f64 * p[j as usize];
            }
            *f = finish(i, p[i] * self.row_sum[i] - acc);
        });
    }
}

/// v*_i = vⁿ_i + Δt (a_np + a_p) for the fluid; strips keep their prescribed velocity, walls
/// are at rest.
fn predict_velocities(ws: &mut Workspace, ps: &Particles, dt: f64) {
    let Workspace {
        vxs, vys, anp, ap, ..
    } = ws;
    let n = ps.len();
    vxs.resize(n, 0.0);
    vys.resize(n, 0.0);
    (&mut *vxs, &mut *vys)
        .into_par_iter()
        .enumerate()
        .for_each(|(i, (vx, vy))| match ps.kind[i] {
            Kind::Fluid => {
                *vx = ps.vx[i] + dt * (anp[i][0] + ap[i][0]);
                *vy = ps.vy[i] + dt * (anp[i][1] + ap[i][1]);
            }
            Kind::Wall => (*vx, *vy) = (0.0, 0.0),
            Kind::Inlet | Kind::Outlet => (*vx, *vy) = (ps.vx[i], ps.vy[i]),
        });
}

/// x^{n+1} = xⁿ + Δt v* for everything but walls, wrapped into the periodic box.
fn move_from_start(ws: &mut Workspace, ps: &Particles, dt: f64, per: crate::geometry::Periodicity) {
    let Workspace {
        xs, ys, vxs, vys, ..
    } = ws;
    let n = ps.len();
    xs.resize(n, 0.0);
    ys.resize(n, 0.0);
    (&mut *xs, &mut *ys)
        .into_par_iter()
        .enumerate()
        .for_each(|(i, (x, y))| {
            if ps.kind[i] == Kind::Wall {
                (*x, *y) = (ps.x[i], ps.y[i]);
            } else if ps.kind[i] == Kind::Outlet {
                (*x, *y) = per.wrap(ps.x[i] + dt * vxs[i], ps.y[i]);
            } else {
                (*x, *y) = per.wrap(ps.x[i] + dt * vxs[i], ps.y[i] + dt * vys[i]);
            }
        });
}

/// Summation density at the step's start, ρⁿ_i = Σ_j m_j W_ij, and the step's target change
/// without the error's share, 0 (a divergence-free motion). Returns the density the error is
/// measured against: ρ_rest, or in a closed or periodic box the fluid's mean.
fn set_density_targets(ws: &mut Workspace, ps: &Particles, rho_rest: f64, closed: bool) -> f64 {
    let Workspace {
        pairs,
        rho_start,
        target_change,
        ..
    } = ws;
    let n = ps.len();
    rho_start.resize(n, rho_rest);
    target_change.clear();
    target_change.resize(n, 0.0);
    rho_start.par_iter_mut().enumerate().for_each(|(i, rs)| {
        *rs = if ps.kind[i] == Kind::Fluid {
            pairs.summation_density(i, &ps.mass)
        } else {
            rho_rest
        };
    });
    if !closed {
        return rho_rest;
    }
    let (mut sm, mut sr) = (0.0, 0.0);
    for i in 0..n {
        if ps.kind[i] == Kind::Fluid {
            sm += ps.mass[i];
            sr += ps.mass[i] * rho_start[i];
        }
    }
    if sm > 0.0 {
        sr / sm
    } else {
        rho_rest
    }
}

/// The error's share in the target change: ρ_target − ρⁿ += γ (reference − ρⁿ) for the fluid.
fn add_error_share(ws: &mut Workspace, ps: &Particles, gamma: f64, reference: f64) {
    let Workspace {
        rho_start,
        target_change,
        error_share,
        ..
    } = ws;
    error_share.resize(ps.len(), 0.0);
    (&*rho_start, &mut *target_change, &mut *error_share)
        .into_par_iter()
        .enumerate()
        .for_each(|(i, (&rho_n, t, share))| {
            *share = 0.0;
            if ps.kind[i] == Kind::Fluid {
                *share = gamma * (reference - rho_n);
                *t += *share;
            }
        });
}

/// The volumes V_j = m_j/ρⁿ_j of the step's start (boundary particles at the rest density),
/// taken once per particle for the pair sums that weigh by them.
fn set_start_volumes(ws: &mut Workspace, ps: &Particles) {
    let Workspace {
        rho_start,
        start_volume,
        ..
    } = ws;
    start_volume.clear();
    start_volume.par_extend(
        ps.mass
            .par_iter()
            .zip(rho_start.par_iter())
            .map(|(&m, &rho)| m / rho),
    );
}

/// Each fluid particle's kernel gradient correction L_i from the start's volumes
/// (`solver.gradient_correction = "kernel"` or `"divergence"`); where M_i is not safely
/// invertible, and for boundary particles, the perfect lattice's L, `lattice`.
fn set_gradient_corrections(ws: &mut Workspace, ps: &Particles, lattice: f64) {
    let Workspace {
        pairs,
        start_volume,
        gradient_correction,
        ..
    } = ws;
    let n = ps.len();
    let volume: &[f64] = start_volume;
    gradient_correction.clear();
    gradient_correction.par_extend((0..n).into_par_iter().map(|i| {
        let own = (ps.kind[i] == Kind::Fluid)
            .then(|| kgc::correction_matrix(pairs.of(i), volume, lattice))
            .flatten();
        own.unwrap_or(kgc::isotropic(lattice))
    }));
}

/// The compression rate dρ_i/dt of fluid particle i at the velocities `u` (u_i = `ui`): with the
/// kernel correction ρ_i L_i-corrected −∇·u ([`kgc::compression`]), else the time derivative of
/// the summation density, Σ_j m_j (u_i − u_j) · ∇_i W_ij.
#[inline(always)]
fn compression_rate(
    ws: &Workspace,
    ps: &Particles,
    i: usize,
    kernel_divergence: bool,
    ui: [f64; 2],
    u: impl Fn(usize) -> [f64; 2],
) -> f64 {
    let pairs = ws.pairs.of(i);
    if kernel_divergence {
        return ws.rho_start[i]
            * kgc::compression(pairs, &ws.start_volume, ws.gradient_correction[i], ui, u);
    }
    let mut rate = 0.0;
    for q in pairs {
        let j = q.j as usize;
        let [uj, vj] = u(j);
        rate += ps.mass[j] * q.g() * ((ui[0] - uj) * q.dx() + (ui[1] - vj) * q.dy());
    }
    rate
}

/// Let a short step keep part of the starting velocity's compression rate: the target moves by
/// `span` dρ_i/dt at vⁿ ([`compression_rate`]; fluid particles).
fn keep_compression(ws: &mut Workspace, ps: &Particles, span: f64, kernel_divergence: bool) {
    let mut target_change = std::mem::take(&mut ws.target_change);
    let ws_ref = &*ws;
    // The velocities of `predict_velocities` without this step's accelerations.
    let v = |j: usize| match ps.kind[j] {
        Kind::Wall => [0.0, 0.0],
        _ => [ps.vx[j], ps.vy[j]],
    };
    target_change.par_iter_mut().enumerate().for_each(|(i, t)| {
        if ps.kind[i] == Kind::Fluid {
            *t += span * compression_rate(ws_ref, ps, i, kernel_divergence, v(i), v);
        }
    });
    ws.target_change = target_change;
}

/// ρ*_i = ρⁿ_i + Δt dρ_i/dt at v* ([`compression_rate`]) for the fluid, and the residual
/// r_i = ρ_target,i − ρ*_i (0 for boundary particles).
fn predict_density(
    ws: &mut Workspace,
    ps: &Particles,
    dt: f64,
    rho_rest: f64,
    kernel_divergence: bool,
) {
    let n = ps.len();
    let mut rho_star = std::mem::take(&mut ws.rho_star);
    let mut residual = std::mem::take(&mut ws.residual);
    rho_star.resize(n, rho_rest);
    residual.resize(n, 0.0);
    let ws_ref = &*ws;
    let v = |j: usize| [ws_ref.vxs[j], ws_ref.vys[j]];
    (&mut rho_star[..], &mut residual[..])
        .into_par_iter()
        .enumerate()
        .for_each(|(i, (rho, res))| {
            if ps.kind[i] != Kind::Fluid {
                *rho = rho_rest;
                *res = 0.0;
                return;
            }
            let rate = compression_rate(ws_ref, ps, i, kernel_divergence, v(i), v);
            *rho = ws_ref.rho_start[i] + dt * rate;
            // As a difference of changes, not of densities: in a step of 1e-9 the changes are
            // ~1e-18 of ρ, below its rounding.
            *res = ws_ref.target_change[i] - dt * rate;
        });
    ws.rho_star = rho_star;
    ws.residual = residual;
}

/// Mean |ρ* − ρ_target|, mean |ρ* − ρ_rest| and max |ρ* − ρ_rest| over the fluid, relative to
/// ρ_rest (sequential sums: independent of the thread count).
fn density_errors(ws: &Workspace, ps: &Particles, rho_rest: f64) -> (f64, f64, f64) {
    let (mut res, mut mean, mut max, mut count) = (0.0, 0.0, 0.0f64, 0usize);
    for i in 0..ps.len() {
        if ps.kind[i] == Kind::Fluid {
            let e = ((ws.rho_star[i] - rho_rest) / rho_rest).abs();
            res += ws.residual[i].abs() / rho_rest;
            mean += e;
            max = max.max(e);
            count += 1;
        }
    }
    let c = count.max(1) as f64;
    (res / c, mean / c, max)
}

/// The rms of the density residual ρ_target − ρ* over the fluid, relative to ρ_rest
/// (a sequential sum: independent of the thread count).
fn rms_residual(ws: &Workspace, ps: &Particles, rho_rest: f64) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..ps.len() {
        if ps.kind[i] == Kind::Fluid {
            sum += ws.residual[i] * ws.residual[i];
            count += 1;
        }
    }
    (sum / count.max(1) as f64).sqrt() / rho_rest
}

/// Evaluate the step for the fluid pressures in `ws.p`: boundary pressures, pressure
/// acceleration, predicted velocities, predicted density and its residual.
fn evaluate(ws: &mut Workspace, ps: &Particles, c: StepConstants) {
    extrapolate_boundary_pressure(ws, ps, c);
    pressure_acceleration(ws, ps, c);
    predict_velocities(ws, ps, c.dt);
    predict_density(ws, ps, c.dt, c.rho_rest, c.kernel_divergence);
}

/// Without an outlet nothing fixes the level of the pressure: a closed or periodic box cannot
/// change its volume, so any mean density error would raise all pressures together, step after
/// step, and the symmetric pressure force turns a large uniform pressure into noise on a
/// disordered set of particles. The level is fixed at a zero (mass-weighted) mean instead.
fn remove_mean_pressure(p: &mut [f64], ps: &Particles) {
    let (mut sm, mut sp) = (0.0, 0.0);
    for i in 0..ps.len() {
        if ps.kind[i] == Kind::Fluid {
            sm += ps.mass[i];
            sp += ps.mass[i] * p[i];
        }
    }
    if sm > 0.0 {
        let mean = sp / sm;
        for (i, pi) in p.iter_mut().enumerate() {
            if ps.kind[i] == Kind::Fluid {
                *pi -= mean;
            }
        }
    }
}

/// Pressure of the boundary particles from their fluid neighbours (Adami et al. 2012):
/// p_b = (Σ_f p_f W_bf + f · Σ_f ρ_f r_bf W_bf) / Σ_f W_bf, with f the body acceleration of the
/// fluid in the cylinder's frame. Walls and the inlet get this zero-gradient (hydrostatically
/// corrected) pressure, the outlet the face's pressure profile less its mean
/// (`OutletFace::fixed_mean_pressure`; or the reference pressure 0); a boundary particle with no fluid
/// neighbour gets 0. Linear in the fluid pressures, as the corrector's operator needs.
fn extrapolate_boundary_pressure(ws: &mut Workspace, ps: &Particles, c: StepConstants) {
    let body = c.body;
    let Workspace {
        pairs,
        rho_start,
        p,
        boundary,
        boundary_values,
        p_boundary,
        outlet_face,
        ..
    } = ws;
    let fluid_p: &[f64] = p;
    boundary_values.resize(boundary.len(), 0.0);
    boundary_values
        .par_iter_mut()
        .zip(boundary.par_iter())
        .for_each(|(pb, &i)| {
            let i = i as usize;
            *pb = match ps.kind[i] {
                // The outlet (the list holds no fluid): the face's pressure less its mean
                // (below), or with `solver.outlet_pressure = "reference"` the reference
                // pressure 0.
                Kind::Outlet | Kind::Fluid => 0.0,
                Kind::Wall | Kind::Inlet => {
                    let (mut sw, mut sp, mut srx, mut sry) = (0.0, 0.0, 0.0, 0.0);
                    for q in pairs.of(i) {
                        let j = q.j as usize;
                        if ps.kind[j] != Kind::Fluid {
                            continue;
                        }
                        sw += q.w();
                        sp += fluid_p[j] * q.w();
                        srx += rho_start[j] * q.dx() * q.w();
                        sry += rho_start[j] * q.dy() * q.w();
                    }
                    // The inflow strip accelerates with the bulk flow: only the rest presses on it.
                    let fx = if ps.kind[i] == Kind::Inlet {
                        body[0] - c.bulk
                    } else {
                        body[0]
                    };
                    if sw > 0.0 {
                        (sp + fx * srx + body[1] * sry) / sw
                    } else {
                        0.0
                    }
                }
            };
        });
    p_boundary.resize(ps.len(), 0.0);
    for (&i, &pb) in boundary.iter().zip(boundary_values.iter()) {
        p_boundary[i as usize] = pb;
    }
    if c.outlet_fixed_mean {
        outlet_face.fixed_mean_pressure(fluid_p, p_boundary);
    }
    for &i in boundary.iter() {
        p[i as usize] = p_boundary[i as usize];
    }
}

/// a_p,i = −∇p_i / ρ_i from the difference form Σ_j V_j (p_j − p_i) ∇_i W_ij: corrected by each
/// fluid particle's L_i ([`kgc::gradient`]) and divided by ρ_i ρ0/ρ_rest, the density the
/// fluid's mass gives; or corrected by the lattice's scalar c, which takes in both,
/// − c Σ_j m_j/(ρ_i ρ_j) (p_j − p_i) ∇_i W_ij ([`pressure_lattice_correction`]). On a perfect
/// lattice the two are the same.
fn pressure_acceleration(ws: &mut Workspace, ps: &Particles, c: StepConstants) {
    let Workspace {
        pairs,
        rho_start,
        start_volume,
        gradient_correction,
        p,
        ap,
        ..
    } = ws;
    ap.resize(ps.len(), [0.0; 2]);
    ap.par_iter_mut().enumerate().for_each(|(i, a)| {
        *a = [0.0; 2];
        if ps.kind[i] != Kind::Fluid {
            return;
        }
        let (rho_i, p_i) = (rho_start[i], p[i]);
        if c.kernel_gradient {
            let [gx, gy] = kgc::gradient(pairs.of(i), start_volume, gradient_correction[i], p_i, p);
            let scale = -c.rest_over_rho0 / rho_i;
            *a = [scale * gx, scale * gy];
            return;
        }
        // m_j/(ρ_i ρ_j) = V_j/ρ_i: the division once per particle, not once per pair.
        let (mut ax, mut ay) = (0.0, 0.0);
        for q in pairs.of(i) {
            let j = q.j as usize;
            let k = start_volume[j] * (p[j] - p_i) * q.g();
            ax += k * q.dx();
            ay += k * q.dy();
        }
        let scale = -c.correction / rho_i;
        *a = [scale * ax, scale * ay];
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prototype_sum_scales_like_the_lattice() {
        let s = prototype_gradient_sum(1.3);
        assert!(s > 0.0 && s.is_finite());
        // The sum at spacing d, computed directly, is s / d⁶.
        let d: f64 = 0.1;
        let h = 1.3 * d;
        let mut direct = 0.0;
        for i in -4i64..=4 {
            for j in -4i64..=4 {
                if i == 0 && j == 0 {
                    continue;
                }
                let (x, y) = (i as f64 * d, j as f64 * d);
                let g = WendlandC2::grad_over_r((x * x + y * y).sqrt(), h);
                direct += g * g * (x * x + y * y);
            }
        }
        assert!(
            (direct - s / d.powi(6)).abs() < 1e-9 * direct,
            "{direct} vs {}",
            s / d.powi(6)
        );
        assert!((lattice_density_factor(1.3) - 1.0105).abs() < 1e-3);
    }

    /// The correction is the 4.8 % a resting column's pressure read too steep at h = 1.3 d, and
    /// it shrinks as the kernel covers more particles.
    #[test]
    fn pressure_lattice_correction_at_the_default_kernel() {
        let c = pressure_lattice_correction(1.3);
        assert!((c - 1.0484).abs() < 1e-3, "{c}");
        assert!((pressure_lattice_correction(2.0) - 1.0).abs() < c - 1.0);
    }
}
