//! A pair in a buffer moves as one rigid body (the seed's §2.2): the density relaxation moves
//! every particle freely; this stage then replaces the two members' predicted motion by the
//! pair's. Translation: the members' mean velocity (so the pair feels the sum of their forces).
//! Rotation: Ω' = (L + I_own Ω) / (I_members + I_own), where L = Σ m r × (v' − V') is the members'
//! angular momentum about the centre after the step — it carries the torque of their forces —
//! and I_own = M A / 2π is the moment of inertia of the pair's own parcel of fluid (a disc of
//! the pair's area A), which keeps Ω defined when the members still coincide just after a split.
//! The new separation and diameter follow from ε at the new centre; the members' velocities
//! are the rigid body's, V + Ω × r.

use super::BufferZone;
use crate::geometry::Periodicity;

/// Start of the step (members' positions, masses, spin) and the relaxation's predicted motion.
pub struct PairMotion<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub mass: &'a [f64],
    pub spin: &'a [f64],
    pub span: &'a [f64],
    pub xs: &'a mut [f64],
    pub ys: &'a mut [f64],
    pub vxs: &'a mut [f64],
    pub vys: &'a mut [f64],
}

/// Move pair (a, b) of buffer `zone` rigidly over `dt`; returns its new spin.
pub fn move_pair(
    m: &mut PairMotion,
    a: usize,
    b: usize,
    zone: &BufferZone,
    rho0: f64,
    dt: f64,
    per: Periodicity,
) -> f64 {
    let (ma, mb) = (m.mass[a], m.mass[b]);
    let total = ma + mb;
    let (wa, wb) = (ma / total, mb / total);
    // Separation vector b − a at the step's start, and the members' offsets from the centre.
    let (sx, sy) = per.delta(m.x[b], m.y[b], m.x[a], m.y[a]);
    let s_old = sx.hypot(sy);
    // Centre and velocity after the free motion.
    let (ex, ey) = per.delta(m.xs[b], m.ys[b], m.xs[a], m.ys[a]);
    let (cx, cy) = (m.xs[a] + wb * ex, m.ys[a] + wb * ey);
    let (vx, vy) = (wa * m.vxs[a] + wb * m.vxs[b], wa * m.vys[a] + wb * m.vys[b]);
    // Angular momentum of the members about the centre, with the start offsets (where the
    // forces acted): r_a = −w_b s, r_b = w_a s.
    let (rax, ray, rbx, rby) = (-wb * sx, -wb * sy, wa * sx, wa * sy);
    let cross = |rx: f64, ry: f64, u: f64, v: f64| rx * v - ry * u;
    let l = ma * cross(rax, ray, m.vxs[a] - vx, m.vys[a] - vy)
        + mb * cross(rbx, rby, m.vxs[b] - vx, m.vys[b] - vy);
    let i_members = ma * (rax * rax + ray * ray) + mb * (rbx * rbx + rby * rby);
    let i_own = total * (total / rho0) / (2.0 * std::f64::consts::PI);
    let spin = (l + i_own * m.spin[a]) / (i_members + i_own);
    // Orientation turns with the spin; separation from ε at the new centre.
    let theta = if s_old > 0.0 { sy.atan2(sx) } else { 0.0 } + dt * spin;
    let (ux, uy) = (theta.cos(), theta.sin());
    let (cx, cy) = per.wrap(cx, cy);
    let eps = zone.eps(cx, cy);
    let s_new = m.span[a] * (eps / zone.width).clamp(0.0, 1.0);
    for (i, w) in [(a, -wb), (b, wa)] {
        let (rx, ry) = (w * s_new * ux, w * s_new * uy);
        let (x, y) = per.wrap(cx + rx, cy + ry);
        m.xs[i] = x;
        m.ys[i] = y;
        // v = V + Ω × r. The change of separation with ε is a re-discretisation of the pair's
        // parcel, not a motion of the fluid: carried as a velocity it would read as a
        // compression of the pair and raise a spurious pressure (measured: ±0.08 U per member).
        m.vxs[i] = vx - spin * ry;
        m.vys[i] = vy + spin * rx;
    }
    spin
}
