//! Point probes: normalised (Shepard) SPH interpolation over the fluid,
//! φ(x) = Σ_j V_j φ_j W(x − x_j) / Σ_j V_j W(x − x_j).

use crate::geometry::Periodicity;
use crate::kernel::WendlandC2;
use crate::particles::{Kind, Particles};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ProbeValues {
    pub vorticity: f64,
    pub u: f64,
    pub v: f64,
    pub p: f64,
}

/// Interpolate at (x, y). `candidates` may restrict the particles visited (a cell query); with
/// `None` every particle is visited.
pub fn probe_values(
    ps: &Particles,
    per: Periodicity,
    h: f64,
    x: f64,
    y: f64,
    candidates: Option<&[u32]>,
) -> ProbeValues {
    let (mut sw, mut so, mut su, mut sv, mut sp) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut visit = |j: usize| {
        if ps.kind[j] != Kind::Fluid {
            return;
        }
        let (dx, dy) = per.delta(x, y, ps.x[j], ps.y[j]);
        let r2 = dx * dx + dy * dy;
        let hj = 0.5 * (h + ps.h[j]);
        if r2 < 4.0 * hj * hj {
            let w = ps.mass[j] / ps.rho[j] * WendlandC2::w(r2.sqrt(), hj);
            sw += w;
            so += w * ps.vorticity[j];
            su += w * ps.vx[j];
            sv += w * ps.vy[j];
            sp += w * ps.p[j];
        }
    };
    match candidates {
        Some(c) => c.iter().for_each(|&j| visit(j as usize)),
        None => (0..ps.len()).for_each(&mut visit),
    }
    if sw > 0.0 {
        ProbeValues {
            vorticity: so / sw,
            u: su / sw,
            v: sv / sw,
            p: sp / sw,
        }
    } else {
        ProbeValues::default()
    }
}
