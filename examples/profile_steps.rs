//! A fixed amount of solver work for instruction counts (callgrind) and profilers: build a
//! scene, started in the free stream, and take N steps — no output files, no pictures.
//!
//!     cargo build --release --example profile_steps
//!     RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/profile_steps seed 10
//!
//! Scene overrides follow the step count, as `karman run --set` takes them:
//! `profile_steps seed 10 solver.density_correction='"positions"'`.
//!
//! (`docs/multiresolution.md` compares `seed` with `seed-single` this way.)

use karman::{Scene, Simulation};
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let (Some(name), steps) = (args.next(), args.next()) else {
        eprintln!("usage: profile_steps SCENE [STEPS] [KEY=VALUE ...]");
        return ExitCode::FAILURE;
    };
    let steps: usize = match steps.map(|s| s.parse()).unwrap_or(Ok(10)) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("profile_steps: STEPS: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut overrides = vec![
        "initial.velocity=\"inflow\"".to_string(),
        "inflow.ramp_time=0.0".to_string(),
    ];
    overrides.extend(args);
    let scene = Scene::load(&name).and_then(|s| s.with_overrides(&overrides));
    let result = scene
        .map_err(|e| e.to_string())
        .and_then(|scene| Simulation::new(&scene).map_err(|e| e.to_string()))
        .and_then(|mut sim| {
            for _ in 0..steps {
                sim.step().map_err(|e| e.to_string())?;
            }
            Ok(sim.fluid_count())
        });
    match result {
        Ok(n) => {
            println!("{name}: {steps} steps of {n} fluid particles");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("profile_steps: {e}");
            ExitCode::FAILURE
        }
    }
}
