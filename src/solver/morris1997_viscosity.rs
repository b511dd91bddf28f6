//! Laminar viscosity after Morris, Fox & Zhu 1997:
//! a_v,i = Σ_j m_j (μ_i + μ_j) (r_ij · ∇_i W_ij) / (ρ_i ρ_j (|r_ij|² + 0.01 h_ij²)) v_ij, μ = ρ ν.
//! Walls enter with their no-slip velocity (Adami), so the sum gives the wall shear stress;
//! that part is kept for the viscous force on the body.
//!
//! On a square lattice with h = 1.3 d this sum gives the Laplacian of a quadratic field 4.7 %
//! short (the quadrature of a kernel that reaches 2.6 spacings, and the 0.01 h² regularisation):
//! the fluid was 5 % less viscous than the scene's Re, and a Poiseuille profile 4–5 % high. The
//! viscosity is scaled by the exact-over-discrete ratio of that lattice ([`lattice_correction`]),
//! as the rest density is taken from the lattice's kernel sum.

use crate::kernel::WendlandC2;
use crate::particles::Kind;
use rayon::prelude::*;

use super::Workspace;

/// Non-pressure acceleration a_np = a_v + f (body force in the cylinder's frame) at the step's
/// start positions, and the viscous acceleration due to wall particles alone.
pub(super) fn non_pressure_acceleration(
    ws: &mut Workspace,
    ps: &crate::particles::Particles,
    nu: f64,
    rho0: f64,
    body: [f64; 2],
) {
    let Workspace {
        pairs,
        interaction_velocity: uv,
        viscous_neighbour: nb,
        anp,
        av_wall,
        ..
    } = ws;
    let n = ps.len();
    anp.resize(n, [0.0; 2]);
    av_wall.resize(n, [0.0; 2]);
    // What a pair reads of its neighbour j, in one record instead of five arrays (kind, ρ,
    // h, m, velocity), with m/ρ taken once per particle instead of once per pair:
    // m_j (μ_i + μ_j) / (ρ_i ρ_j) = ν (m_j/ρ_i + V_j).
    nb.resize(n, Neighbour::default());
    nb.par_iter_mut().enumerate().for_each(|(j, r)| {
        let rho_j = if ps.kind[j] == Kind::Fluid {
            ps.rho[j]
        } else {
            rho0
        };
        *r = Neighbour {
            u: uv[j],
            mass: ps.mass[j],
            volume: ps.mass[j] / rho_j,
            h: ps.h[j],
            wall: if ps.kind[j] == Kind::Wall { 1.0 } else { 0.0 },
        };
    });
    let nb: &[Neighbour] = nb;
    anp.par_iter_mut()
        .zip(av_wall.par_iter_mut())
        .enumerate()
        .for_each(|(i, (a, aw))| {
            if ps.kind[i] != Kind::Fluid {
                *a = [0.0; 2];
                *aw = [0.0; 2];
                return;
            }
            let Neighbour {
                u: [ui, vi], h: hi, ..
            } = nb[i];
            let inv_rho_i = 1.0 / ps.rho[i];
            let (mut ax, mut ay, mut wx, mut wy) = (0.0, 0.0, 0.0, 0.0);
            for q in pairs.of(i) {
                let b = &nb[q.j as usize];
                let r2 = q.dx() * q.dx() + q.dy() * q.dy();
                let hij = 0.5 * (hi + b.h);
                // r·∇W = g r².
                let c = nu * (b.mass * inv_rho_i + b.volume) * q.g() * r2 / (r2 + 0.01 * hij * hij);
                let (du, dv) = (c * (ui - b.u[0]), c * (vi - b.u[1]));
                ax += du;
                ay += dv;
                wx += b.wall * du;
                wy += b.wall * dv;
            }
            *a = [ax + body[0], ay + body[1]];
            *aw = [wx, wy];
        });
}

/// A neighbour as the viscous sum reads it: its interaction velocity, mass, volume m/ρ (walls
/// at ρ0), smoothing length, and 1 for a wall particle (whose share is also the body's
/// viscous force), 0 otherwise.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Neighbour {
    u: [f64; 2],
    mass: f64,
    volume: f64,
    h: f64,
    wall: f64,
}

/// 2 / L, with L the Morris sum for u = y² at the centre of a unit square lattice (volumes
/// 1 / Σ W, as the solver's densities are the lattice's) and h = `h_factor`; the exact ∇²u is 2.
pub(crate) fn lattice_correction(h_factor: f64) -> f64 {
    let reach = (2.0 * h_factor).ceil() as i64 + 1;
    let (mut laplacian, mut density) = (0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            let r2 = (i * i + j * j) as f64;
            density += WendlandC2::w(r2.sqrt(), h_factor);
            if r2 > 0.0 {
                let g = WendlandC2::grad_over_r(r2.sqrt(), h_factor);
                // u_i − u_j = 0 − y_j²
                laplacian += 2.0 * g * r2 / (r2 + 0.01 * h_factor * h_factor) * -((j * j) as f64);
            }
        }
    }
    2.0 / (laplacian / density)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The correction is the measured 4.7 % shortfall at h = 1.3 d, and it shrinks as the
    /// kernel covers more particles.
    #[test]
    fn lattice_correction_of_the_morris_laplacian() {
        let c = lattice_correction(1.3);
        assert!((c - 1.0497).abs() < 1e-3, "{c}");
        assert!((lattice_correction(2.0) - 1.0).abs() < c - 1.0);
    }
}
