//! Force on the cylinder, F = F_p + F_v, with Cd = Fx / (½ ρ U² D), Cl = Fy / (½ ρ U² D).
//!
//! * Pressure: the surface integral −∮ p n dS over the outermost ring of wall particles, whose
//!   pressure is the Adami extrapolation of the fluid's (a kernel-weighted average over the
//!   fluid within 2h, so the integral does not carry single particles' pressure noise).
//! * Viscous: the reaction of the wall particles on the fluid in the Morris viscous sum,
//!   −Σ_f m_f a_v,f|walls, an exact pairwise momentum exchange.
//! * Contact: the momentum per unit time that the contact rule (`boundary::cylinder_contact`)
//!   took from fluid particles it stopped at the surface; zero in almost every step.
//! * Hydrostatic: the particles carry the pressure without the part p_h = ∂p_h/∂x (x − x_ref)
//!   that balances a streamwise body acceleration (`solver::hydrostatic`); the caller adds its
//!   exact integral, −∂p_h/∂x π R² (the Froude–Krylov force). On the ring, of radius R − d/2,
//!   the linear field would give only (R − d/2)/R of it.
//!
//! The last two come in as `added`, a force computed elsewhere.

use crate::particles::{Kind, Particles};
use crate::scene::Cylinder;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Force {
    pub fx: f64,
    pub fy: f64,
    pub cd: f64,
    pub cl: f64,
}

/// The outermost ring of the cylinder's wall particles, the one the force integral runs over
/// (radius R − d/2): the offset (dx, dy) and distance r of a wall particle at (x, y) from the
/// centre if it lies on that ring.
pub fn on_outer_ring(cylinder: &Cylinder, spacing: f64, x: f64, y: f64) -> Option<(f64, f64, f64)> {
    let ring = 0.5 * cylinder.diameter - 0.5 * spacing;
    let (dx, dy) = (x - cylinder.center[0], y - cylinder.center[1]);
    let r = dx.hypot(dy);
    ((r - ring).abs() < 0.25 * spacing && r > 0.0).then_some((dx, dy, r))
}

/// Sum the force in index order (the result does not depend on the thread count).
pub fn cylinder_force(
    ps: &Particles,
    cylinder: &Cylinder,
    spacing: f64,
    av_wall: &[[f64; 2]],
    added: [f64; 2],
    rho0: f64,
    u_ref: f64,
) -> Force {
    let radius = 0.5 * cylinder.diameter;
    let (mut px, mut py, mut n_ring) = (0.0, 0.0, 0usize);
    let (mut vx, mut vy) = (0.0, 0.0);
    for i in 0..ps.len() {
        match ps.kind[i] {
            Kind::Wall => {
                if let Some((dx, dy, r)) = on_outer_ring(cylinder, spacing, ps.x[i], ps.y[i]) {
                    px -= ps.p[i] * dx / r;
                    py -= ps.p[i] * dy / r;
                    n_ring += 1;
                }
            }
            Kind::Fluid => {
                vx -= ps.mass[i] * av_wall[i][0];
                vy -= ps.mass[i] * av_wall[i][1];
            }
            _ => {}
        }
    }
    let ds = if n_ring > 0 {
        2.0 * std::f64::consts::PI * radius / n_ring as f64
    } else {
        0.0
    };
    let (fx, fy) = (px * ds + vx + added[0], py * ds + vy + added[1]);
    let q = 0.5 * rho0 * u_ref * u_ref * cylinder.diameter;
    Force {
        fx,
        fy,
        cd: fx / q,
        cl: fy / q,
    }
}
