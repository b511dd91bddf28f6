//! Kernel gradient correction (Bonet & Lok 1999; Randles & Libersky 1996) of the density
//! relaxation's pressure gradient and velocity divergence.
//!
//! The SPH gradient Σ_j V_j (f_j − f_i) ∇_i W_ij of a linear field f = a · x is M_i a, with
//! M_i = −Σ_j V_j r_ij ⊗ ∇_i W_ij: the identity only in the continuum limit. On a perfect square
//! lattice M_i is a scalar (0.964 for h = 1.3 d with the resting lattice's volumes; the solver's
//! `pressure_lattice_correction` is its inverse times ρ_rest/ρ0). On the disordered particles
//! of a wake it is a different matrix for each particle, and the two operators err
//! differently for each:
//! * the pressure gradient pushes a particle off the direction of −∇p;
//! * the divergence of a divergence-free shear, Σ_j V_j (v_i − v_j) · ∇_i W_ij with
//!   v = (γ y, 0), is γ M_i,xy ≠ 0. The relaxation reads that as a compression to cancel.
//!   Near the cylinder, in the boundary layer, the shear is strongest. There it puts a pressure
//!   on each particle that follows its neighbourhood's arrangement, not the flow, and the force
//!   integral reads that pressure.
//!
//! With L_i = M_i⁻¹ both operators are exact for linear fields whatever the arrangement
//! (`solver.gradient_correction = "kernel"`). In a steady wake this took a third off the lift's
//! and the drag's noise, and in the shedding wakes a third off the Cl ratio, for 2–9 % more
//! mean drag; a Taylor–Green box, whose lattice degenerates along its stagnation lines, gains
//! energy sooner (docs/validation.md, "The kernel gradient correction"); so it is an option,
//! not the default. (Likely, though not traced: the uncorrected operators respond to a
//! lattice's anisotropy, and that response resists the degeneration.)

use crate::geometry::Pair;

/// L_i = M_i⁻¹, symmetric: (l_xx, l_xy, l_yy).
pub(crate) type Correction = [f64; 3];

/// The share of the perfect lattice's M that M_i must have in every direction to be inverted.
/// A neighbourhood on one side only (next to a gap) has about half of it and is corrected, as
/// the difference form with L_i stays exact for linear fields there. A nearly collinear or
/// nearly empty one has less in some direction, where L_i would amplify the sums without bound;
/// such a particle keeps the lattice's L.
const MOMENT_FLOOR: f64 = 0.25;

/// L_i from particle i's pairs (`volume` the particles' V_j = m_j/ρ_j), or `None` where M_i's
/// smaller eigenvalue is below [`MOMENT_FLOOR`] of the perfect lattice's, 1 / `lattice` (L of
/// the perfect lattice).
#[inline]
pub(crate) fn correction_matrix(
    pairs: &[Pair],
    volume: &[f64],
    lattice: f64,
) -> Option<Correction> {
    let (mut mxx, mut mxy, mut myy) = (0.0, 0.0, 0.0);
    for q in pairs {
        // −V_j r ⊗ ∇W = −V_j g r ⊗ r (g < 0 inside the support: M is positive definite).
        let vg = volume[q.j as usize] * q.g();
        mxx -= vg * q.dx() * q.dx();
        mxy -= vg * q.dx() * q.dy();
        myy -= vg * q.dy() * q.dy();
    }
    let det = mxx * myy - mxy * mxy;
    let half_gap = (0.25 * (mxx - myy) * (mxx - myy) + mxy * mxy).sqrt();
    let smaller = 0.5 * (mxx + myy) - half_gap;
    (det > 0.0 && det.is_finite() && smaller * lattice >= MOMENT_FLOOR)
        .then(|| [myy / det, -mxy / det, mxx / det])
}

/// The lattice's scalar correction as a matrix, for the particles whose own is not used.
pub(crate) fn isotropic(scalar: f64) -> Correction {
    [scalar, 0.0, scalar]
}

/// The corrected gradient at particle i of the field `f` (f_i its value there):
/// L_i Σ_j V_j (f_j − f_i) ∇_i W_ij, exact for a linear f.
#[inline(always)]
pub(crate) fn gradient(
    pairs: &[Pair],
    volume: &[f64],
    l: Correction,
    fi: f64,
    f: &[f64],
) -> [f64; 2] {
    let (mut bx, mut by) = (0.0, 0.0);
    for q in pairs {
        let j = q.j as usize;
        let c = volume[j] * q.g() * (f[j] - fi);
        bx += c * q.dx();
        by += c * q.dy();
    }
    [l[0] * bx + l[1] * by, l[1] * bx + l[2] * by]
}

/// The corrected compression rate at particle i, −∇·u = tr(L_i Σ_j V_j (u_i − u_j) ⊗ ∇_i W_ij)
/// for the velocities `u` (u_i = `ui`), exact for a linear u: ρ_i times it is dρ_i/dt.
#[inline(always)]
pub(crate) fn compression(
    pairs: &[Pair],
    volume: &[f64],
    l: Correction,
    [ui, vi]: [f64; 2],
    u: impl Fn(usize) -> [f64; 2],
) -> f64 {
    let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
    for q in pairs {
        let j = q.j as usize;
        let [uj, vj] = u(j);
        let vg = volume[j] * q.g();
        let (du, dv) = (vg * (ui - uj), vg * (vi - vj));
        gxx += du * q.dx();
        gxy += du * q.dy();
        gyx += dv * q.dx();
        gyy += dv * q.dy();
    }
    l[0] * gxx + l[1] * (gxy + gyx) + l[2] * gyy
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{GridBounds, NeighbourSearch, PairTable, Periodicity, SearchGrid};
    use crate::solver::pcisph::{lattice_density_factor, pressure_lattice_correction};

    /// A periodic box of n × n particles of spacing d, each moved by up to ±`jitter` d per axis
    /// (a fixed pseudo-random sequence), with the pair table of h = 1.3 d and the volumes of the
    /// resting lattice.
    fn jittered_box(n: usize, jitter: f64) -> (Vec<f64>, Vec<f64>, PairTable, Vec<f64>) {
        let d = 0.1;
        let period = n as f64 * d;
        let mut state = 0x9E3779B97F4A7C15u64;
        let mut rng = || crate::test_random::uniform(&mut state) - 0.5;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for a in 0..n {
            for b in 0..n {
                x.push(((a as f64 + 0.5) * d + 2.0 * jitter * d * rng()).rem_euclid(period));
                y.push(((b as f64 + 0.5) * d + 2.0 * jitter * d * rng()).rem_euclid(period));
            }
        }
        let h = vec![1.3 * d; x.len()];
        let periodicity = Periodicity {
            x_min: 0.0,
            period_x: period,
            y_min: 0.0,
            period_y: period,
        };
        let grid = SearchGrid {
            h_max: 1.3 * d,
            bounds: GridBounds {
                x_min: 0.0,
                x_max: period,
                y_min: 0.0,
                y_max: period,
            },
            periodicity,
        };
        let mut pairs = PairTable::default();
        NeighbourSearch::default().build(&x, &y, &h, grid, &mut pairs);
        // The solver's volumes on the resting lattice, m/ρ_rest = d² ρ0 / ρ_rest.
        let volume = d * d / lattice_density_factor(1.3);
        (x, y, pairs, vec![volume; n * n])
    }

    /// On disordered particles the corrected gradient of a linear field and the corrected
    /// divergence of a linear velocity field are exact; the lattice's scalar leaves errors of
    /// several per cent there.
    #[test]
    fn linear_fields_are_exact_on_disordered_particles() {
        let (x, _, pairs, volume) = jittered_box(20, 0.2);
        // Fields linear in the separations (the box is periodic: use each pair's r_ij).
        let (a, b) = (0.7, -1.3);
        let lattice = pressure_lattice_correction(1.3) / lattice_density_factor(1.3);
        let (mut worst_corrected, mut worst_lattice, mut worst_div) = (0.0f64, 0.0f64, 0.0f64);
        let mut worst_shear_lattice = 0.0f64;
        for i in 0..x.len() {
            let row = pairs.of(i);
            let l = correction_matrix(row, &volume, lattice).expect("an isotropic neighbourhood");
            // f_j − f_i = −(a, b) · r_ij, from a field per pair: gradient() takes f as values
            // at the particles, so give it f_j = −(a, b) · r_ij with f_i = 0 row by row.
            let mut f = vec![0.0; x.len()];
            for q in row {
                f[q.j as usize] = -(a * q.dx() + b * q.dy());
            }
            f[i] = 0.0;
            let [gx, gy] = gradient(row, &volume, l, 0.0, &f);
            worst_corrected = worst_corrected.max((gx - a).abs().max((gy - b).abs()));
            let [lx, ly] = gradient(row, &volume, isotropic(lattice), 0.0, &f);
            worst_lattice = worst_lattice.max((lx - a).abs().max((ly - b).abs()));
            // u = A x with div u = A_xx + A_yy = 0.4 and a shear: u_i − u_j = A r_ij.
            let m = [[0.5, 2.0], [-0.3, -0.1]];
            let mut u = vec![[0.0; 2]; x.len()];
            for q in row {
                u[q.j as usize] = [
                    -(m[0][0] * q.dx() + m[0][1] * q.dy()),
                    -(m[1][0] * q.dx() + m[1][1] * q.dy()),
                ];
            }
            u[i] = [0.0, 0.0];
            let c = compression(row, &volume, l, [0.0, 0.0], |j| u[j]);
            worst_div = worst_div.max((c + 0.4).abs());
            // A pure shear (divergence-free): the uncorrected sum reads a compression.
            let shear = compression(row, &volume, [1.0, 0.0, 1.0], [0.0, 0.0], |j| {
                let q = row.iter().find(|q| q.j as usize == j).unwrap();
                [-2.0 * q.dy(), 0.0]
            });
            worst_shear_lattice = worst_shear_lattice.max(shear.abs());
        }
        assert!(
            worst_corrected < 1e-9,
            "corrected gradient off by {worst_corrected}"
        );
        assert!(worst_div < 1e-9, "corrected divergence off by {worst_div}");
        assert!(
            worst_lattice > 0.02,
            "lattice scalar off by only {worst_lattice}"
        );
        assert!(
            worst_shear_lattice > 0.02,
            "uncorrected shear compression only {worst_shear_lattice}"
        );
    }

    /// On a perfect lattice the matrix is the lattice's scalar c, less the factor ρ_rest/ρ0
    /// that the solver applies apart (`pcisph::pressure_acceleration`).
    #[test]
    fn the_perfect_lattice_gives_the_lattice_scalar() {
        let (_, _, pairs, volume) = jittered_box(12, 0.0);
        let lattice = pressure_lattice_correction(1.3) / lattice_density_factor(1.3);
        let l = correction_matrix(pairs.of(37), &volume, lattice).unwrap();
        assert!(
            (l[0] - lattice).abs() < 1e-6 * lattice,
            "{l:?} vs {lattice}"
        );
        assert!(
            (l[2] - lattice).abs() < 1e-6 * lattice && l[1].abs() < 1e-9,
            "{l:?}"
        );
    }

    /// A neighbourhood on one side only keeps its matrix, and the gradient stays exact; one
    /// reduced to a line, or to the support's rim (a few per cent of the moment), gets none.
    #[test]
    fn only_degenerate_neighbourhoods_are_refused() {
        let (_, _, pairs, volume) = jittered_box(12, 0.0);
        let lattice = pressure_lattice_correction(1.3) / lattice_density_factor(1.3);
        let keep = |f: &dyn Fn(&Pair) -> bool| -> Vec<Pair> {
            pairs.of(37).iter().copied().filter(|q| f(q)).collect()
        };
        let half = keep(&|q| q.dx() >= 0.0);
        let l = correction_matrix(&half, &volume, lattice).expect("a half plane is corrected");
        let mut f = vec![0.0; volume.len()];
        for q in &half {
            f[q.j as usize] = -(0.7 * q.dx() - 1.3 * q.dy());
        }
        f[37] = 0.0;
        let [gx, gy] = gradient(&half, &volume, l, 0.0, &f);
        assert!(
            (gx - 0.7).abs() < 1e-9 && (gy + 1.3).abs() < 1e-9,
            "{gx} {gy}"
        );
        let line = keep(&|q| q.dy().abs() < 0.01);
        assert!(correction_matrix(&line, &volume, lattice).is_none());
        let far = keep(&|q| q.dx().hypot(q.dy()) > 0.22 || q.j == 37);
        assert!(far.len() > 3);
        assert!(correction_matrix(&far, &volume, lattice).is_none());
    }
}
