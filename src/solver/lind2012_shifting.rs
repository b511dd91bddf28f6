//! Particle shifting after Lind, Xu, Stansby & Rogers 2012, and the velocity gradient.
//!
//! δr_i = −D_i ∇C_i, ∇C_i = Σ_j (m_j/ρ_j) ∇_i W_ij, D_i = A h_i max(|v_i|, U) Δt, with |δr_i| capped at
//! `max_shift`·h_i; the velocity is carried to the shifted position, v_i += (δr_i · ∇) v_i.
//! Shifting is what keeps an ISPH wake free of voids and clumps. With the anti-clumping term of
//! Lind et al. (their R, with n = 4), each pair's share of ∇C is weighted by
//! 1 + R (W_ij / W(Δp))⁴, Δp the pair's mean spacing h_ij / (h/d): on a lattice the weight is
//! the same 1 + R for every nearest pair (no shift), while a pair closer than Δp pushes apart
//! harder. The same loop gives the
//! vorticity ω_i = ∂v/∂x − ∂u/∂y from ∇v_i = Σ_j V_j (v_j − v_i) ⊗ ∇_i W_ij.
//!
//! The sums run at the moved positions over the step's pairs, those within the support at the
//! step's start (the pair table), with r_ij, h_ij and ∇W computed anew. A pair that came
//! within the support during the step is left out: it sits in the kernel's outer rim, where
//! ∇W vanishes as (2 − q)³, and the test below bounds what it adds to the shift. That spares
//! the search lists with a skin for this one loop (1.43 times the pairs in `seed`).

use crate::kernel::{pair_h, WendlandC2};
use crate::particles::{Kind, Particles};
use rayon::prelude::*;

use super::Workspace;

/// Shift coefficients of one step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Shifting {
    /// A (0 = no shifting, vorticity only).
    pub coefficient: f64,
    /// Cap on |δr| as a fraction of h.
    pub max_shift: f64,
    pub dt: f64,
    pub rho0: f64,
    /// Lower bound of the speed in D = A h |v| Δt.
    pub reference_speed: f64,
    /// Lind et al.'s anti-clumping R (0 = none).
    pub anti_clumping: f64,
    /// h / d, which gives a pair's mean spacing Δp = h_ij / (h/d).
    pub h_factor: f64,
}

/// Compute vorticity for every particle and, if the coefficient is positive, the shift of
/// every fluid particle (into `ws.shift`, applied by the caller with the velocity correction).
pub(super) fn vorticity_and_shift(ws: &mut Workspace, ps: &Particles, s: Shifting) {
    let Workspace {
        neighbours,
        pairs,
        interaction_velocity: uv,
        shift,
        vorticity,
        volume,
        ..
    } = ws;
    let per = neighbours.periodicity();
    let n = ps.len();
    shift.resize(n, [0.0; 4]);
    vorticity.resize(n, 0.0);
    // V_j = m_j / ρ_j, once per particle rather than once per pair (boundary particles: ρ0).
    volume.resize(n, 0.0);
    volume.par_iter_mut().enumerate().for_each(|(j, v)| {
        let rho = if ps.kind[j] == Kind::Fluid {
            ps.rho[j]
        } else {
            s.rho0
        };
        *v = ps.mass[j] / rho;
    });
    let volume: &[f64] = volume;
    shift
        .par_iter_mut()
        .zip(vorticity.par_iter_mut())
        .enumerate()
        .for_each(|(i, (sh, om))| {
            *sh = [0.0; 4];
            if ps.kind[i] == Kind::Wall {
                *om = 0.0;
                return;
            }
            let (xi, yi, hi) = (ps.x[i], ps.y[i], ps.h[i]);
            let (ui, vi) = (uv[i][0], uv[i][1]);
            let (mut cx, mut cy) = (0.0, 0.0);
            // ∇u = (dudx, dudy), ∇v = (dvdx, dvdy)
            let (mut dudx, mut dudy, mut dvdx, mut dvdy) = (0.0, 0.0, 0.0, 0.0);
            for q in pairs.of(i) {
                let j = q.j as usize;
                if j == i {
                    continue;
                }
                let (dx, dy) = per.delta(xi, yi, ps.x[j], ps.y[j]);
                let hij = pair_h(hi, ps.h[j]);
                let r2 = dx * dx + dy * dy;
                if r2 >= 4.0 * hij * hij {
                    continue;
                }
                let r = r2.sqrt();
                let g = WendlandC2::grad_over_r(r, hij) * volume[j];
                let (gx, gy) = (g * dx, g * dy);
                // A weight of exactly 1 leaves the plain sum bitwise as it is.
                let weight = if s.anti_clumping > 0.0 {
                    let ratio = WendlandC2::w(r, hij) / WendlandC2::w(hij / s.h_factor, hij);
                    1.0 + s.anti_clumping * ratio.powi(4)
                } else {
                    1.0
                };
                cx += weight * gx;
                cy += weight * gy;
                let (du, dv) = (uv[j][0] - ui, uv[j][1] - vi);
                dudx += du * gx;
                dudy += du * gy;
                dvdx += dv * gx;
                dvdy += dv * gy;
            }
            *om = dvdx - dudy;
            if ps.kind[i] != Kind::Fluid || s.coefficient <= 0.0 {
                return;
            }
            // The local speed, but at least the reference speed: Lind's D ∝ |v| vanishes at
            // stagnation points, exactly where particles cluster (Taylor–Green, the cylinder's
            // front and rear).
            let speed = (ui * ui + vi * vi).sqrt().max(s.reference_speed);
            let diffusion = s.coefficient * hi * speed * s.dt;
            let (mut sx, mut sy) = (-diffusion * cx, -diffusion * cy);
            let len = (sx * sx + sy * sy).sqrt();
            let cap = s.max_shift * hi;
            if len > cap {
                sx *= cap / len;
                sy *= cap / len;
            }
            // Shift and the velocity carried to the shifted position.
            *sh = [sx, sy, sx * dudx + sy * dudy, sx * dvdx + sy * dvdy];
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Layout;
    use crate::geometry::{build_initial_particles, NeighbourSearch, SearchGrid};
    use crate::scene::Scene;

    /// A workspace with the pair table of the particles.
    fn workspace_for(ps: &Particles, scene: &Scene, layout: &Layout) -> Workspace {
        let mut ws = Workspace::default();
        let mut nl = NeighbourSearch::default();
        let grid = SearchGrid {
            h_max: scene.smoothing_length(),
            bounds: layout.bounds,
            periodicity: layout.periodicity,
        };
        nl.build(&ps.x, &ps.y, &ps.h, grid, &mut ws.pairs);
        ws.neighbours = nl;
        ws
    }

    /// Solid-body rotation v = Ω × r on a lattice has vorticity 2Ω (within 4 %) away from the seam,
    /// and an unperturbed lattice is not shifted.
    #[test]
    fn vorticity_of_solid_rotation_and_no_shift_on_a_lattice() {
        let scene = Scene::load("taylor-green").unwrap();
        let (mut ps, layout, _) = build_initial_particles(&scene);
        let omega = 0.7;
        for i in 0..ps.len() {
            ps.vx[i] = -omega * (ps.y[i] - 0.5);
            ps.vy[i] = omega * (ps.x[i] - 0.5);
        }
        let mut ws = workspace_for(&ps, &scene, &layout);
        crate::boundary::adami2012_walls::interaction_velocities(
            &ps,
            &ws.pairs,
            &mut ws.interaction_velocity,
        );
        let s = Shifting {
            coefficient: 2.0,
            max_shift: 0.1,
            dt: 0.01,
            rho0: 1.0,
            reference_speed: 1.0,
            anti_clumping: 0.0,
            h_factor: scene.particles.h_factor,
        };
        vorticity_and_shift(&mut ws, &ps, s);
        for i in 0..ps.len() {
            let (x, y) = (ps.x[i], ps.y[i]);
            // Away from the periodic seam, where the rotation field jumps.
            if (x - 0.5).abs() < 0.3 && (y - 0.5).abs() < 0.3 {
                // The uncorrected SPH gradient on this lattice reads 2.6 % low.
                assert!(
                    (ws.vorticity[i] / (2.0 * omega) - 1.0).abs() < 0.04,
                    "{}",
                    ws.vorticity[i]
                );
                let [sx, sy, ..] = ws.shift[i];
                assert!(sx.abs() < 1e-9 && sy.abs() < 1e-9);
            }
        }
    }

    /// The anti-clumping term leaves a lattice unshifted and pushes a particle that has come
    /// within 0.6 spacings of its neighbour away from it harder than plain shifting does.
    #[test]
    fn anti_clumping_pushes_a_close_pair_apart_harder_and_leaves_a_lattice() {
        let scene = Scene::load("taylor-green").unwrap();
        let (mut ps, layout, _) = build_initial_particles(&scene);
        let d = layout.dx;
        let at = |ps: &Particles, x: f64, y: f64| {
            (0..ps.len())
                .min_by(|&a, &b| {
                    let da = (ps.x[a] - x).hypot(ps.y[a] - y);
                    let db = (ps.x[b] - x).hypot(ps.y[b] - y);
                    da.total_cmp(&db)
                })
                .unwrap()
        };
        let (moved, left) = (at(&ps, 0.5, 0.5), at(&ps, 0.5 - d, 0.5));
        let shifts = |ps: &Particles, r: f64| {
            let mut ws = workspace_for(ps, &scene, &layout);
            ws.interaction_velocity = vec![[0.0; 2]; ps.len()];
            let s = Shifting {
                coefficient: 2.0,
                max_shift: 0.5,
                dt: 0.01,
                rho0: scene.fluid.density,
                reference_speed: 1.0,
                anti_clumping: r,
                h_factor: scene.particles.h_factor,
            };
            vorticity_and_shift(&mut ws, ps, s);
            ws.shift
        };
        let lattice = shifts(&ps, 0.02);
        assert!(lattice
            .iter()
            .all(|s| s[0].abs() < 1e-9 && s[1].abs() < 1e-9));
        ps.x[moved] -= 0.4 * d; // 0.6 d from its left neighbour
        let (plain, anti) = (shifts(&ps, 0.0), shifts(&ps, 0.02));
        let away = |s: &[[f64; 4]]| s[moved][0];
        assert!(away(&plain) > 0.0, "{:?}", plain[moved]);
        assert!(
            away(&anti) > 1.2 * away(&plain),
            "{} vs {}",
            away(&anti),
            away(&plain)
        );
        assert!(anti[left][0] < plain[left][0] && anti[left][0] < 0.0);
    }

    /// The shift from the step's start pairs, taken at the moved positions, against the shift
    /// from the pairs of the moved positions themselves: the pairs that came within the
    /// support during the step (left out by the first) add almost nothing. A disordered
    /// lattice (jostled by ±0.25 d), each particle moved by up to ±0.1 d per axis — the
    /// motion of a step at speed 2 U with Δt = 0.01 and d = 0.1 — with a velocity field of
    /// unit size.
    #[test]
    fn pairs_entering_the_support_during_the_step_add_little_to_the_shift() {
        let scene = Scene::load("taylor-green").unwrap();
        let (mut ps, layout, _) = build_initial_particles(&scene);
        let d = layout.dx;
        let per = layout.periodicity;
        let mut seed = 0x9E3779B97F4A7C15u64;
        let mut rng = || crate::test_random::uniform(&mut seed) - 0.5;
        for i in 0..ps.len() {
            (ps.x[i], ps.y[i]) = per.wrap(ps.x[i] + 0.5 * d * rng(), ps.y[i] + 0.5 * d * rng());
            ps.vx[i] = (2.0 * std::f64::consts::PI * ps.y[i]).sin() + 0.2 * rng();
            ps.vy[i] = (2.0 * std::f64::consts::PI * ps.x[i]).cos() + 0.2 * rng();
        }
        let mut start = workspace_for(&ps, &scene, &layout);
        for i in 0..ps.len() {
            (ps.x[i], ps.y[i]) = per.wrap(ps.x[i] + 0.2 * d * rng(), ps.y[i] + 0.2 * d * rng());
        }
        let mut moved = workspace_for(&ps, &scene, &layout);
        let velocities: Vec<[f64; 2]> = (0..ps.len()).map(|i| [ps.vx[i], ps.vy[i]]).collect();
        let s = Shifting {
            coefficient: 2.0,
            max_shift: 1.0,
            dt: 0.01,
            rho0: scene.fluid.density,
            reference_speed: 1.0,
            anti_clumping: 0.0,
            h_factor: scene.particles.h_factor,
        };
        for ws in [&mut start, &mut moved] {
            ws.interaction_velocity = velocities.clone();
            vorticity_and_shift(ws, &ps, s);
        }
        let largest = |f: &dyn Fn(usize) -> f64| (0..ps.len()).map(f).fold(0.0, f64::max);
        let norm = |v: [f64; 4], k: usize| v[k].hypot(v[k + 1]);
        let shift = largest(&|i| norm(moved.shift[i], 0));
        let shift_error = largest(&|i| {
            let (a, b) = (start.shift[i], moved.shift[i]);
            (a[0] - b[0]).hypot(a[1] - b[1])
        });
        let correction = largest(&|i| norm(moved.shift[i], 2));
        let correction_error = largest(&|i| {
            let (a, b) = (start.shift[i], moved.shift[i]);
            (a[2] - b[2]).hypot(a[3] - b[3])
        });
        let vorticity = largest(&|i| moved.vorticity[i].abs());
        let vorticity_error = largest(&|i| (start.vorticity[i] - moved.vorticity[i]).abs());
        eprintln!(
            "largest shift {shift:.3e}, its largest error {shift_error:.3e}; velocity \
             correction {correction:.3e} / {correction_error:.3e}; vorticity {vorticity:.3e} / \
             {vorticity_error:.3e}"
        );
        assert!(shift > 0.0 && correction > 0.0 && vorticity > 0.0);
        assert!(shift_error < 5e-3 * shift);
        assert!(correction_error < 5e-3 * correction);
        assert!(vorticity_error < 5e-3 * vorticity);
    }
}
