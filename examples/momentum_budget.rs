//! Streamwise momentum budget of a cylinder run: does the momentum the stream loses between the
//! inflow and a cross-section downstream equal the force measured on the cylinder?
//!
//!     cargo run --release --example momentum_budget -- SCENE T_START T_END [key.path=value ...]
//!     cargo run --release --example momentum_budget -- re100-compact 20 30 fluid.re=40.0 \
//!         domain.x_max=14.0 inflow.kick.v=0.0
//!
//! In a domain periodic in y with inflow and outflow in x, the momentum flux through a full
//! cross-section, M(x) = ∫ (p + ρu² − 2μ ∂u/∂x) dy, falls across the cylinder by its drag:
//! Fx = M(upstream) − M(x) for every section x behind it, in a steady (or time-averaged) flow.
//! Each step from T_START on, the fluid particles in a slab 0.2 wide at each section give the
//! section's means of p and u² (the viscous term is below 10⁻³ of M here and left out); the
//! table prints their time averages and the drag they imply, next to the force on the cylinder.
//! Sections every unit length; the outermost stay 0.5 away from the strips.

use karman::particles::Kind;
use karman::scene::{XBoundary, YBoundary};
use karman::{Scene, Simulation};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("momentum_budget: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: momentum_budget SCENE T_START T_END [key.path=value ...]";
    if args.len() < 3 {
        return Err(usage.into());
    }
    let number = |s: &str, what: &str| {
        s.parse::<f64>()
            .map_err(|e| format!("{what} {s:?}: {e} ({usage})"))
    };
    let (t_start, t_end) = (number(&args[1], "T_START")?, number(&args[2], "T_END")?);
    if !(t_start >= 0.0 && t_end > t_start) {
        return Err(format!(
            "need 0 ≤ T_START < T_END, got {t_start} and {t_end}"
        ));
    }
    let scene = Scene::load(&args[0])
        .and_then(|s| s.with_overrides(&args[3..]))
        .map_err(|e| e.to_string())?;
    let d = &scene.domain;
    let periodic_y = d.y_boundary == YBoundary::Periodic;
    let open_x = d.x_boundary == XBoundary::InflowOutflow;
    if !(periodic_y && open_x && scene.cylinder.is_some()) {
        return Err("the budget needs a cylinder, inflow-outflow in x and periodic y".into());
    }
    let height = d.y_max - d.y_min;
    let sections: Vec<f64> = (0..)
        .map(|k| d.x_min + 0.5 + k as f64)
        .take_while(|&x| x <= d.x_max - 0.5)
        .collect();
    let mut sim = Simulation::new(&scene).map_err(|e| e.to_string())?;
    // Per section: sums over steps of mean p and mean u².
    let mut sums = vec![[0.0f64; 2]; sections.len()];
    let (mut steps, mut fx, mut cd) = (0usize, 0.0, 0.0);
    while sim.time() < t_end - 1e-9 {
        let report = sim.step().map_err(|e| e.to_string())?;
        if sim.time() < t_start {
            continue;
        }
        steps += 1;
        fx += report.force.fx;
        cd += report.force.cd;
        // One pass: each fluid particle into the slab of its nearest section, if within 0.1.
        let ps = sim.particles();
        let mut slabs = vec![[0.0f64; 3]; sections.len()];
        for i in 0..ps.len() {
            let k = (ps.x[i] - sections[0]).round();
            if ps.kind[i] != Kind::Fluid || k < 0.0 || k as usize >= sections.len() {
                continue;
            }
            let k = k as usize;
            if (ps.x[i] - sections[k]).abs() < 0.1 {
                slabs[k][0] += ps.p[i];
                slabs[k][1] += ps.vx[i] * ps.vx[i];
                slabs[k][2] += 1.0;
            }
        }
        for (sum, [p, uu, n]) in sums.iter_mut().zip(slabs) {
            if n > 0.0 {
                sum[0] += p / n;
                sum[1] += uu / n;
            }
        }
    }
    if steps == 0 {
        return Err("no step in the window".into());
    }
    let (fx, cd) = (fx / steps as f64, cd / steps as f64);
    // ½ρU²D, from the force's own normalisation.
    let q = if cd != 0.0 { fx / cd } else { f64::NAN };
    let rho0 = sim.parameters().rho0;
    let flux = |s: &[f64; 2]| height * (s[0] + rho0 * s[1]) / steps as f64;
    let upstream = flux(&sums[0]);
    println!(
        "{}: {steps} steps, t in [{t_start}, {t_end}]; force on the cylinder: Fx {fx:.4}, Cd {cd:.4}",
        scene.name
    );
    println!("    x    mean p  mean u²   M(x)   Cd from M(x₀) − M(x)");
    for (s, &xs) in sums.iter().zip(&sections) {
        let n = steps as f64;
        let m = flux(s);
        println!(
            "{xs:6.1} {:8.4} {:8.4} {m:8.4} {:8.4}",
            s[0] / n,
            s[1] / n,
            (upstream - m) / q
        );
    }
    Ok(())
}
