//! The step reuses its workspace: once the first steps have sized the buffers, a step of `seed`
//! allocates little beyond the neighbour search's cell keys.
//! Before the pressure solve kept its Krylov vectors (c9593a0) a step allocated 337 bytes per
//! particle (6.3 MB for `seed`'s 18,551), measured with this test; 94 with nalgebra's dense
//! coarse LU (which takes its matrix by value) and the operator's row slices; 25 since the band
//! LU and the operator's one-pass build (`docs/validation.md`, cost).
//!
//! The only test in this binary: the allocator's counters are global, and another test running
//! beside it would add its own allocations.

mod common;

use common::in_free_stream;
use karman::{Scene, Simulation};
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};
use std::alloc::System;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

#[test]
fn a_step_allocates_less_than_its_vectors() {
    let scene = in_free_stream(Scene::load("seed").unwrap());
    let mut sim = Simulation::new(&scene).unwrap();
    // Warm-up: the buffers grow to their size (and the particles are sorted at step 0).
    for _ in 0..12 {
        sim.step().unwrap();
    }
    let steps = 10;
    let region = Region::new(GLOBAL);
    for _ in 0..steps {
        sim.step().unwrap();
    }
    let change = region.change();
    let particles = sim.particles().len();
    let per_particle_step = change.bytes_allocated as f64 / (steps * particles) as f64;
    eprintln!(
        "{} allocations, {} bytes in {steps} steps of {particles} particles: \
         {per_particle_step:.0} bytes per particle-step",
        change.allocations, change.bytes_allocated
    );
    // One vector of f64 per particle is 8 bytes per particle: the bound allows the cell keys
    // (4 bytes per particle, twice in a step that sorts), split and merge's lists and the
    // coarse solve's sums, not the pressure solve's two dozen vectors a step, nor a dense
    // coarse matrix or the row slices of a table (94 bytes with those).
    assert!(
        per_particle_step < 50.0,
        "{per_particle_step:.0} bytes per particle-step"
    );
}
