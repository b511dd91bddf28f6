//! The solver's effective viscosity over a long Taylor–Green run: how much faster than the
//! physical viscosity the kinetic energy decays once the particles have left their lattice.
//!
//!     cargo run --release --example taylor_green_decay -- RE T_END [key.path=value ...]
//!     cargo run --release --example taylor_green_decay -- 1000 5 particles.spacing=0.04
//!
//! On the unit periodic square the energy decays as E(t) = E(0) e^{−16π²νt}; the run's decay
//! gives ν_eff = −ln(E/E₀) / (16π² t), printed as ν_eff/ν every quarter time unit with E/E_exact.
//! (`tests/flows.rs` checks the short-time decay within 5 %; this is the long-time figure.)

use karman::{Scene, Simulation};
use std::f64::consts::PI;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("taylor_green_decay: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: taylor_green_decay RE T_END [key.path=value ...]";
    let number = |k: usize, what: &str| -> Result<f64, String> {
        let s = args.get(k).ok_or(usage)?;
        s.parse::<f64>()
            .map_err(|e| format!("{what} {s:?}: {e} ({usage})"))
    };
    let (re, t_end) = (number(0, "RE")?, number(1, "T_END")?);
    if t_end.is_nan() || t_end <= 0.0 {
        return Err(format!("T_END must be > 0, got {t_end}"));
    }
    let mut overrides = vec![format!("fluid.re={re}")];
    overrides.extend(args[2..].iter().cloned());
    let scene = Scene::load("taylor-green")
        .and_then(|s| s.with_overrides(&overrides))
        .map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(&scene).map_err(|e| e.to_string())?;
    let energy = |sim: &Simulation| {
        let ps = sim.particles();
        (0..ps.len())
            .map(|i| 0.5 * ps.mass[i] * (ps.vx[i].powi(2) + ps.vy[i].powi(2)))
            .sum::<f64>()
    };
    let e0 = energy(&sim);
    let nu = 1.0 / re;
    println!(
        "taylor-green, Re = {re}, d = {}: {} particles",
        scene.particles.spacing,
        sim.fluid_count()
    );
    println!("     t   E/E_exact   nu_eff/nu");
    let mut next = 0.25;
    while sim.time() < t_end - 1e-9 {
        sim.step().map_err(|e| e.to_string())?;
        let t = sim.time();
        if t >= next - 1e-9 {
            let decay = energy(&sim) / e0;
            let exact = (-16.0 * PI * PI * nu * t).exp();
            let nu_eff = -decay.ln() / (16.0 * PI * PI * t);
            println!("{t:6.2} {:10.4} {:11.3}", decay / exact, nu_eff / nu);
            next += 0.25;
        }
    }
    Ok(())
}
