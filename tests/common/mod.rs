//! Helpers shared by the behaviour tests.
#![allow(dead_code)] // each test crate uses a part

use karman::{Scene, Simulation};

/// re100-compact on an 8 × 5 domain (≈ 3,900 particles): a cylinder run of a few seconds.
pub fn small_cylinder() -> Scene {
    Scene::load("re100-compact")
        .unwrap()
        .with_overrides(&[
            "domain.x_min=-3.0".into(),
            "domain.x_max=5.0".into(),
            "domain.y_min=-2.5".into(),
            "domain.y_max=2.5".into(),
            "probes=[{x=3.0, y=0.0}]".into(),
        ])
        .unwrap()
}

/// The scene started in the free stream: the fluid at the inflow velocity from t = 0, no ramp.
pub fn in_free_stream(scene: Scene) -> Scene {
    scene
        .with_overrides(&[
            "initial.velocity=\"inflow\"".into(),
            "inflow.ramp_time=0.0".into(),
        ])
        .unwrap()
}

/// Run `f` on a rayon pool of `threads` threads.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// The fluid mass is the initial mass plus what came in minus what went out (to 1e-9).
pub fn assert_mass_books(sim: &Simulation) {
    let t = sim.totals();
    let books = t.mass_initial + t.mass_in - t.mass_out;
    assert!(
        (sim.fluid_mass() - books).abs() < 1e-9 * books,
        "{} vs {books}",
        sim.fluid_mass()
    );
}
