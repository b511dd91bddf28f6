//! How a step's cost changes as the wake develops: run SCENE from its own start (as
//! `karman run` does) and print, every BLOCK steps, the simulated time, the fluid count, the
//! pairs per particle, the block's wall milliseconds per step and the stages' shares of it.
//! `karman bench` times steps in the free stream; this says whether a developed wake costs
//! more (docs/multiresolution.md, "Cost, and what is not met").
//!
//!     cargo run --release --example step_cost_over_time -- seed 10000 1000

use karman::{Scene, Simulation};
use std::time::Instant;

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "seed".into());
    let steps: usize = args
        .next()
        .map_or(Ok(10_000), |s| s.parse())
        .map_err(|e| format!("{e}"))?;
    let block: usize = args
        .next()
        .map_or(Ok(500), |s| s.parse())
        .map_err(|e| format!("{e}"))?;
    let scene = Scene::load(&name).map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(&scene).map_err(|e| e.to_string())?;
    println!("t fluid pairs_per_particle ms_per_step neighbours relaxation shifting viscosity split_merge");
    let mut before = *sim.stage_times();
    for _ in 0..steps / block {
        let start = Instant::now();
        let mut pairs = 0usize;
        for _ in 0..block {
            sim.step().map_err(|e| e.to_string())?;
            pairs += sim.interacting_pairs();
        }
        let wall = start.elapsed().as_secs_f64();
        let now = *sim.stage_times();
        let share = |a: std::time::Duration, b: std::time::Duration| (a - b).as_secs_f64() / wall;
        println!(
            "{:.2} {} {:.2} {:.2} {:.3} {:.3} {:.3} {:.3} {:.3}",
            sim.time(),
            sim.fluid_count(),
            pairs as f64 / block as f64 / sim.fluid_count() as f64,
            1000.0 * wall / block as f64,
            share(now.neighbours, before.neighbours),
            share(now.relaxation, before.relaxation),
            share(now.shifting, before.shifting),
            share(now.viscosity, before.viscosity),
            share(now.split_merge, before.split_merge),
        );
        before = now;
    }
    Ok(())
}
