//! Deterministic pseudo-random numbers for the unit tests (xorshift64): the same sequence on
//! every machine, so a test's jittered lattice or random matrix is the same every run.

/// The next number in [0, 1) from `seed`, which it advances.
pub(crate) fn uniform(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}
