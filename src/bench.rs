//! `karman bench`: cost figures of the solver — particles, steps, wall seconds, particle-steps
//! per second and interacting pairs per second for 1 and 2 threads at three particle
//! sizes of the seed's case, and the projected wall time of `seed-single` to its end time; then
//! `seed` (multi-resolution) against `seed-single` in a developed stream: particles, wall
//! seconds, their ratio and the share of time spent splitting and merging.
//! Figures, not a pass/fail test: compare the ratios measured in one run.

use crate::scene::Scene;
use crate::solver::{SimError, Simulation};
use std::time::Instant;

/// One measured configuration.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub scene: String,
    pub spacing: f64,
    pub threads: usize,
    pub particles: usize,
    pub steps: usize,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// Interacting pairs (the pair table's entries) per second.
    pub interactions_per_second: f64,
    pub seconds_per_step: f64,
    /// Interacting pairs (the pair table's entries, self pairs included) per step: what the
    /// step's loops run over, so the cost follows it more closely than the particle count.
    pub pairs_per_step: f64,
    /// Share of the timed steps' wall time spent in the buffers (rigid pairs, split, merge).
    pub split_merge_share: f64,
}

/// Time `steps` steps (after 3 warm-up steps) of `scene` on a pool of `threads` threads.
pub fn measure(scene: &Scene, threads: usize, steps: usize) -> Result<BenchRow, SimError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SimError::InvalidArgument(format!("thread pool: {e}")))?;
    pool.install(|| {
        let mut sim = Simulation::new(scene)?;
        for _ in 0..3 {
            sim.step()?;
        }
        let start = Instant::now();
        let split_merge_before = sim.stage_times().split_merge;
        let mut interacting = 0usize;
        for _ in 0..steps {
            sim.step()?;
            interacting += sim.interacting_pairs();
        }
        let wall = start.elapsed().as_secs_f64();
        let split_merge = (sim.stage_times().split_merge - split_merge_before).as_secs_f64();
        let n = sim.fluid_count();
        Ok(BenchRow {
            scene: scene.name.clone(),
            spacing: scene.particles.spacing,
            threads,
            particles: n,
            steps,
            wall_seconds: wall,
            particle_steps_per_second: (n * steps) as f64 / wall,
            interactions_per_second: interacting as f64 / wall,
            seconds_per_step: wall / steps as f64,
            pairs_per_step: interacting as f64 / steps as f64,
            split_merge_share: split_merge / wall,
        })
    })
}

/// Measure each (scene, threads) configuration `rounds` times, the configurations alternated
/// round after round, and keep each one's fastest round: on a shared machine the noise is in
/// the slow rounds, and alternating exposes every configuration to the same minutes.
pub fn fastest_of(
    configs: &[(&Scene, usize)],
    steps: usize,
    rounds: usize,
) -> Result<Vec<BenchRow>, SimError> {
    let mut best: Vec<Option<BenchRow>> = vec![None; configs.len()];
    for _ in 0..rounds.max(1) {
        for (&(scene, threads), slot) in configs.iter().zip(best.iter_mut()) {
            let r = measure(scene, threads, steps)?;
            let faster = match slot {
                None => true,
                Some(b) => r.seconds_per_step < b.seconds_per_step,
            };
            if faster {
                *slot = Some(r);
            }
        }
    }
    Ok(best.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One row per configuration, in the configurations' order, each the fastest of its rounds.
    #[test]
    fn fastest_of_keeps_one_row_per_configuration_in_order() {
        let scene = Scene::load("taylor-green")
            .and_then(|s| s.with_overrides(&["particles.spacing=0.05".into()]))
            .unwrap();
        let rows = fastest_of(&[(&scene, 2), (&scene, 1)], 1, 2).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].threads, rows[1].threads), (2, 1));
        for r in &rows {
            assert_eq!(r.scene, "taylor-green");
            assert_eq!(r.steps, 1);
            assert!(r.seconds_per_step > 0.0 && r.particles > 0);
        }
    }
}
