//! The stable time step: the smallest of the scene's Δt and the advective, viscous and
//! body-force limits, all evaluated with the smallest smoothing length present.

use super::Simulation;

impl Simulation {
    /// Δt = min(Δt_max, C h/|u|max, 0.125 h²/ν, 0.25 √(h/|f|), f the body force).
    pub fn stable_time_step(&self) -> f64 {
        let h = self.params.h_min;
        let mut dt = self.scene.time.dt_max;
        let inflow = self.inflow[0].hypot(self.inflow[1]);
        let vmax = self.max_speed().max(inflow);
        if vmax > 0.0 {
            dt = dt.min(self.scene.time.cfl * h / vmax);
        }
        dt = dt.min(0.125 * h * h / self.params.nu);
        let body = self.params.body_acceleration(self.frame_acceleration);
        // The body force only: the pressure acceleration is the incompressibility correction,
        // which scales as 1/Δt² itself; letting it shrink Δt would feed back on itself. All of
        // f, although in an open domain the fluid feels only f_y (`hydrostatic.rs`): the
        // conservative choice while a master may change f at every communication point.
        let amax = body[0].hypot(body[1]);
        if amax > 0.0 {
            dt = dt.min(0.25 * (h / amax).sqrt());
        }
        dt
    }
}
