//! Initial particle packing: the layout's lattices made into one fluid at rest density.
//!
//! The layout joins lattices that do not fit: the square lattice cut round the cylinder's
//! rings, and each fine lattice cut against its buffer's pairs (placed on the coarse lattice).
//! Where they meet, one row of particles can sit 20 % below or 27 % above the rest density
//! (`seed`: 496 free particles beyond 5 %, a volume 0.29 short in all). An incompressible
//! solve closes such a defect at once, and with the inflow prescribed the volume it needs can
//! only come through the outlet: in the first step of `seed` the whole wake ran back at 0.3 U,
//! and `seed-4-levels`, whose defects are overlaps, blew its wake out through the outlet and
//! failed at t = 0.25. So, before t = 0 and with all particles at rest:
//!
//! 1. **Moves.** Free fluid particles move down the gradient of their number density,
//!    δr_i = −β h_i² Σ_j (m_j/ρ_rest) ∇W_ij with |δr_i| ≤ 0.05 d_i (the shifting of Lind et
//!    al. 2012 as a pseudo-time iteration), until the largest density error is within the
//!    tolerance or the moves run out. Walls, strips and the buffers' pairs stay where they are
//!    and push like any neighbour: a gap is filled from the rows behind it, an overlap spread
//!    over them. (Moving the pairs as well, each as one, packed `seed` a little tighter but
//!    kept `seed-4-levels`' fluid from following the inflow's ramp: it piled up at the inlet.)
//! 2. **Masses.** What the moves leave — a defect spread over several rows, the volume a
//!    region was short, the pairs' own — is taken out of the masses: m_i ← m_i ρ_rest/ρ_i for a
//!    free particle, the factor of the members' mean density for both members of a pair (which
//!    keep equal masses), repeated until every free particle's summation density is ρ_rest to
//!    within 10⁻⁴ (the classic m_i = ρ0 / Σ_j W_ij, made consistent).
//!
//! A perfect lattice (Taylor–Green, Poiseuille) is left exactly as it is: its error is zero
//! before the first move.

use super::{GridBounds, NeighbourSearch, PairTable, SearchGrid};
use crate::multiresolution::split_merge::pair_members;
use crate::particles::{Kind, Particles};
use rayon::prelude::*;

/// How far to pack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packing {
    /// Largest number of moves (0: no moves, masses only).
    pub iterations: usize,
    /// Stop moving once every free particle's density error is within this.
    pub tolerance: f64,
}

/// Pseudo-time step of the moves, β in δr = −β h² ∇C: on a perturbed lattice with h = 1.3 d
/// a larger one overshoots and the particles oscillate about their places.
const MOVE_STEP: f64 = 0.5;
/// Cap of one move, as a fraction of the particle's diameter.
const MAX_MOVE: f64 = 0.05;
/// Mass iterations stop at this density error, or after this many passes.
const MASS_TOLERANCE: f64 = 1e-4;
const MASS_PASSES: usize = 50;

/// What packing did, for the run's summary.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PackingReport {
    /// Largest |ρ/ρ_rest − 1| of a free fluid particle: in the layout, after the moves, and
    /// after the masses.
    pub error_before: f64,
    pub error_after_moves: f64,
    pub error_after: f64,
    /// Moves made.
    pub moves: usize,
    /// Largest distance one particle was moved, in its diameters.
    pub largest_displacement: f64,
    /// Largest relative change of one particle's mass (free or paired).
    pub largest_mass_change: f64,
    /// Largest |ρ/ρ_rest − 1| of a paired particle at the end. Pairs are not moved, and a
    /// pair's members share one mass factor, so each member keeps what differs from the
    /// pair's mean.
    pub paired_error: f64,
    /// Wall time of the packing.
    pub seconds: f64,
}

/// Pack the free fluid particles of a fresh layout (all at rest). `fluid_box` bounds where a
/// fluid particle may be moved to (the domain; periodic axes wrap).
pub fn pack(
    ps: &mut Particles,
    grid: SearchGrid,
    fluid_box: GridBounds,
    rho_rest: f64,
    packing: Packing,
) -> PackingReport {
    let started = std::time::Instant::now();
    let n = ps.len();
    let free: Vec<bool> = (0..n)
        .map(|i| ps.kind[i] == Kind::Fluid && ps.pair[i] == 0)
        .collect();
    let (x0, y0, m0) = (ps.x.clone(), ps.y.clone(), ps.mass.clone());
    let (members, _) = pair_members(ps);
    let mut search = NeighbourSearch::default();
    let mut pairs = PairTable::default();
    let mut rho = vec![0.0; n];
    let mut report = PackingReport::default();
    let per = grid.periodicity;

    let densities = |ps: &Particles, pairs: &PairTable, rho: &mut [f64]| {
        rho.par_iter_mut()
            .enumerate()
            .for_each(|(i, r)| *r = pairs.summation_density(i, &ps.mass));
    };
    let largest_error = |rho: &[f64], which: &dyn Fn(usize) -> bool| {
        (0..n)
            .filter(|&i| which(i))
            .map(|i| (rho[i] / rho_rest - 1.0).abs())
            .fold(0.0, f64::max)
    };
    let is_free = |i: usize| free[i];

    let mut moves = 0;
    loop {
        search.build(&ps.x, &ps.y, &ps.h, grid, &mut pairs);
        densities(ps, &pairs, &mut rho);
        let error = largest_error(&rho, &is_free);
        if moves == 0 {
            report.error_before = error;
        }
        report.error_after_moves = error;
        if error <= packing.tolerance || moves == packing.iterations {
            break;
        }
        let step: Vec<[f64; 2]> = (0..n)
            .into_par_iter()
            .map(|i| {
                if !free[i] {
                    return [0.0; 2];
                }
                let (mut cx, mut cy) = (0.0, 0.0);
                for p in pairs.of(i) {
                    let g = p.g() * ps.mass[p.j as usize] / rho_rest;
                    cx += g * p.dx();
                    cy += g * p.dy();
                }
                let h2 = ps.h[i] * ps.h[i];
                let (mut sx, mut sy) = (-MOVE_STEP * h2 * cx, -MOVE_STEP * h2 * cy);
                let (len, cap) = ((sx * sx + sy * sy).sqrt(), MAX_MOVE * ps.diameter[i]);
                if len > cap {
                    sx *= cap / len;
                    sy *= cap / len;
                }
                [sx, sy]
            })
            .collect();
        for (i, [sx, sy]) in step.into_iter().enumerate() {
            if free[i] {
                let x = (ps.x[i] + sx).clamp(fluid_box.x_min, fluid_box.x_max);
                let y = if per.period_y > 0.0 {
                    ps.y[i] + sy
                } else {
                    (ps.y[i] + sy).clamp(fluid_box.y_min, fluid_box.y_max)
                };
                (ps.x[i], ps.y[i]) = per.wrap(x, y);
            }
        }
        moves += 1;
    }
    report.moves = moves;

    // The masses, on the final positions (the pairs of the last search). A pair is judged by
    // its members' mean density, which its one factor can set.
    let pair_error = |rho: &[f64]| {
        members
            .iter()
            .map(|&[a, b]| (0.5 * (rho[a as usize] + rho[b as usize]) / rho_rest - 1.0).abs())
            .fold(0.0, f64::max)
    };
    for _ in 0..MASS_PASSES {
        if largest_error(&rho, &is_free).max(pair_error(&rho)) <= MASS_TOLERANCE {
            break;
        }
        for i in 0..n {
            if free[i] {
                ps.mass[i] *= rho_rest / rho[i];
            }
        }
        // A pair's members keep equal masses: both take the factor of their mean density.
        for &[a, b] in &members {
            let (a, b) = (a as usize, b as usize);
            let factor = rho_rest / (0.5 * (rho[a] + rho[b]));
            ps.mass[a] *= factor;
            ps.mass[b] *= factor;
        }
        densities(ps, &pairs, &mut rho);
    }
    report.error_after = largest_error(&rho, &is_free);
    report.paired_error = largest_error(&rho, &|i| ps.kind[i] == Kind::Fluid && !free[i]);
    for i in (0..n).filter(|&i| ps.kind[i] == Kind::Fluid) {
        let (dx, dy) = per.delta(ps.x[i], ps.y[i], x0[i], y0[i]);
        report.largest_displacement = report
            .largest_displacement
            .max(dx.hypot(dy) / ps.diameter[i]);
        report.largest_mass_change = report
            .largest_mass_change
            .max((ps.mass[i] / m0[i] - 1.0).abs());
    }
    report.seconds = started.elapsed().as_secs_f64();
    report
}

#[cfg(test)]
mod tests {
    use crate::particles::Kind;
    use crate::scene::Scene;
    use crate::solver::Simulation;

    fn scene(name: &str, set: &[&str]) -> Scene {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        Scene::load(name).unwrap().with_overrides(&set).unwrap()
    }

    /// A perfect periodic lattice is already at rest density: nothing moves, no mass changes.
    #[test]
    fn a_perfect_lattice_is_left_as_it_is() {
        let sc = scene("taylor-green", &[]);
        let (layout_ps, _, _) = crate::geometry::build_initial_particles(&sc);
        let sim = Simulation::new(&sc).unwrap();
        let r = sim.packing();
        assert_eq!(r.moves, 0, "{r:?}");
        assert!(r.error_before < 1e-6, "{r:?}");
        assert_eq!(sim.particles().x, layout_ps.x);
        assert_eq!(sim.particles().mass, layout_ps.mass);
    }

    /// `seed`'s layout has rows 20 % off the rest density where the fine lattice meets the
    /// buffer; packed, every free particle is at rest density, a pair's members keep equal
    /// masses, and the first steps leave the far wake moving with the inflow (unpacked, it ran
    /// back at 0.3 U in the first step).
    #[test]
    fn seed_is_packed_to_rest_density_and_starts_without_a_pulse() {
        let sc = scene(
            "seed",
            &["particles.spacing=0.2", "output.vtk_interval=0.0"],
        );
        let mut sim = Simulation::new(&sc).unwrap();
        let r = *sim.packing();
        assert!(r.error_before > 0.1, "{r:?}");
        assert!(r.error_after < 1e-3, "{r:?}");
        assert!(r.paired_error < 0.05, "{r:?}");
        assert!(r.largest_displacement < 2.0, "{r:?}");
        let ps = sim.particles();
        let mut by_pair = std::collections::HashMap::new();
        for i in 0..ps.len() {
            if ps.pair[i] != 0 {
                by_pair
                    .entry(ps.pair[i])
                    .or_insert_with(Vec::new)
                    .push(ps.mass[i]);
            }
        }
        assert!(by_pair.values().all(|m| m.len() != 2 || m[0] == m[1]));
        assert_eq!(sim.totals().mass_initial, ps.mass_of(Kind::Fluid));
        for _ in 0..4 {
            sim.step().unwrap();
        }
        let u_in = sim.ramped_inflow()[0];
        let ps = sim.particles();
        let wake: Vec<f64> = (0..ps.len())
            .filter(|&i| ps.kind[i] == Kind::Fluid && ps.x[i] > 10.0)
            .map(|i| ps.vx[i])
            .collect();
        let worst = wake.iter().map(|u| (u - u_in).abs()).fold(0.0, f64::max);
        assert!(worst < 0.02, "far wake off the inflow {u_in} by {worst}");
    }
}
