//! The hydrostatic part of the pressure in an open domain (`solver.hydrostatic_balance`).
//!
//! With the inflow strip prescribing the velocity and the outlet holding p = 0 at x = x_max
//! (on average across the face), the streamwise part f_x of a uniform body acceleration (body
//! force minus the frame acceleration) is the gradient of p_h = ρ0 f_x (x − x_max), and
//! p = p' + p_h turns the problem into the same one without f_x. Which of the two the SPH
//! pressure should carry depends on the far field:
//! * **It accelerates with the frame** — the moving-cylinder recipe, inflow U − V_c(t) with the
//!   frame acceleration a_c = dV_c/dt: the fluid must feel f_x = −a_c, which moves it along
//!   without any pressure gradient. Balancing f_x instead would leave p' the gradient −p_h to
//!   build. Measured (inline oscillation of 0.2 D at f = 0.25 U/D, a_max = 0.49 U²/D, compact
//!   Re = 100 domain, a temporary program): rms step-to-step change of Fx 0.41 against 0.33,
//!   largest density error 0.12 against 0.09.
//!   Hence the default: off.
//! * **It does not** — the inflow held while the frame accelerates, an open channel under a
//!   streamwise body force: the pressure must hold the fluid back, and left in the momentum
//!   equation f_x has to be cancelled by the SPH gradient of a steep linear pressure on
//!   disordered particles, which errs by a few per cent of it. With a frame acceleration of
//!   100 U²/D the velocity at the cylinder's front grew to 8 U and the step went unstable
//!   within 0.8 D/U; balanced, the run is steady and reads the Froude–Krylov force to 0.03 %.
//!
//! When balanced, the fluid does not feel f_x; the particles carry p' (so the next step's warm
//! start does not depend on how far shifting or a split moved them); VTK frames and probes, and
//! through them the C ABI, report the whole p = p' + p_h; the force on the cylinder takes p_h's
//! share exactly, −ρ0 f_x π R² (the Froude–Krylov force), instead of integrating a linear field
//! over the wall ring. A cross-stream f_y has no such balance in a domain periodic in y; it
//! stays a body force.

/// p_h(x) = ρ0 f_x (x − x_max); zero without an outlet or a streamwise body acceleration.
/// `Simulation::hydrostatic_pressure` adds the bulk flow's share, −ρ0 a_b (x − x_max): the
/// uniform acceleration the fluid gets so that the whole column follows the inflow
/// (`Simulation::bulk_flow_acceleration`), which is the same kind of known linear pressure.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HydrostaticPressure {
    /// ∂p_h/∂x = ρ0 f_x.
    pub gradient: f64,
    /// Where p_h = 0: the outflow boundary.
    pub x_ref: f64,
}

impl HydrostaticPressure {
    #[inline]
    pub fn at(&self, x: f64) -> f64 {
        if self.gradient == 0.0 {
            0.0
        } else {
            self.gradient * (x - self.x_ref)
        }
    }

    /// −∮ p_h n dS over a body of this cross-section `area` (πD²/4 for the cylinder,
    /// `Cylinder::area`): −∂p_h/∂x · area along x.
    pub fn froude_krylov_force(&self, area: f64) -> f64 {
        -self.gradient * area
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_at_the_outlet_and_linear_upstream() {
        let p = HydrostaticPressure {
            gradient: -100.0,
            x_ref: 6.0,
        };
        assert_eq!(p.at(6.0), 0.0);
        assert_eq!(p.at(-3.0), 900.0);
        assert_eq!(HydrostaticPressure::default().at(-3.0), 0.0);
        assert!(
            (p.froude_krylov_force(0.25 * std::f64::consts::PI) - 25.0 * std::f64::consts::PI)
                .abs()
                < 1e-12
        );
    }
}
