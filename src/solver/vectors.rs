//! Vector operations of the pressure solve, in parallel and deterministic: a sum is taken over
//! fixed chunks of the vectors and the chunks' partial sums are added in chunk order, so the
//! result is the same bitwise on any number of threads. Sequential, these loops were a quarter
//! of a step on two threads (Amdahl's limit on the speed-up).

use rayon::prelude::*;

/// Elements per chunk: large enough that a chunk's work outweighs a task's overhead.
const CHUNK: usize = 4096;

/// Σ a_i b_i over the entries where `mask` is true.
pub fn masked_dot(a: &[f64], b: &[f64], mask: &[bool]) -> f64 {
    masked_chunked_sum(a, b, mask, |a, b| a * b)
}

/// Σ a_i over the entries where `mask` is true (bitwise `masked_dot(a, ones, mask)`).
pub fn masked_sum(a: &[f64], mask: &[bool]) -> f64 {
    masked_chunked_sum(a, a, mask, |a, _| a)
}

/// Σ term(a_i, b_i) over the masked entries: each chunk summed in order, then the chunks'
/// partial sums in chunk order.
fn masked_chunked_sum(
    a: &[f64],
    b: &[f64],
    mask: &[bool],
    term: impl Fn(f64, f64) -> f64 + Sync,
) -> f64 {
    let partial: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .zip(mask.par_chunks(CHUNK))
        .map(|((a, b), m)| chunk_sum(a, b, m, &term))
        .collect();
    partial.iter().sum()
}

/// One chunk's Σ term(a_i, b_i) over its masked entries, in order.
#[inline(always)]
fn chunk_sum(a: &[f64], b: &[f64], mask: &[bool], term: impl Fn(f64, f64) -> f64) -> f64 {
    let mut s = 0.0;
    for ((&a, &b), &m) in a.iter().zip(b).zip(mask) {
        if m {
            s += term(a, b);
        }
    }
    s
}

/// y += α x, then Σ y_i b_i over the entries where `mask` is true, in one pass: bitwise
/// `axpy(y, α, x)` followed by `masked_dot(y, b, mask)` (each chunk's y is updated before it
/// is summed, and the chunks are summed in order). `b = None` takes b = y, the new y's norm².
pub fn axpy_then_dot(
    y: &mut [f64],
    alpha: f64,
    x: &[f64],
    b: Option<&[f64]>,
    mask: &[bool],
) -> f64 {
    let partial: Vec<f64> = y
        .par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .zip(mask.par_chunks(CHUNK))
        .enumerate()
        .map(|(c, ((y, x), m))| {
            for (y, x) in y.iter_mut().zip(x) {
                *y += alpha * x;
            }
            let b: &[f64] = match b {
                Some(b) => &b[c * CHUNK..(c * CHUNK + y.len())],
                None => y,
            };
            chunk_sum(y, b, m, |a, b| a * b)
        })
        .collect();
    partial.iter().sum()
}

/// y += α x.
pub fn axpy(y: &mut [f64], alpha: f64, x: &[f64]) {
    y.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .for_each(|(y, x)| {
            for (y, x) in y.iter_mut().zip(x) {
                *y += alpha * x;
            }
        });
}

/// out = α x, reusing out's memory.
pub fn scale_into(out: &mut Vec<f64>, alpha: f64, x: &[f64]) {
    out.resize(x.len(), 0.0);
    out.par_iter_mut().zip(x).for_each(|(o, v)| *o = alpha * v);
}

/// out = x, reusing out's memory.
pub fn copy_into(out: &mut Vec<f64>, x: &[f64]) {
    out.clear();
    out.extend_from_slice(x);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunked sums do not depend on the pool's size, bitwise.
    #[test]
    fn sums_are_independent_of_the_thread_count() {
        let n = 3 * CHUNK + 17;
        let a: Vec<f64> = (0..n)
            .map(|i| ((i * 7919) % 1000) as f64 * 1e-3 - 0.4)
            .collect();
        let b: Vec<f64> = (0..n).map(|i| ((i * 104729) % 997) as f64 * 1e-2).collect();
        let mask: Vec<bool> = (0..n).map(|i| i % 5 != 0).collect();
        let pool_of = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
        };
        let on = |threads: usize| pool_of(threads).install(|| masked_dot(&a, &b, &mask));
        let one = on(1);
        assert_eq!(one.to_bits(), on(2).to_bits());
        assert_eq!(one.to_bits(), on(3).to_bits());
        let direct: f64 = (0..n).filter(|&i| mask[i]).map(|i| a[i] * b[i]).sum();
        assert!((one - direct).abs() <= 1e-12 * direct.abs().max(1.0));
        let mut y = b.clone();
        axpy(&mut y, -0.5, &a);
        assert!((0..n).all(|i| y[i] == b[i] + -0.5 * a[i]));
        let mut s = vec![7.0; 3];
        scale_into(&mut s, 2.0, &a);
        assert!(s.len() == n && s.iter().zip(&a).all(|(s, a)| *s == 2.0 * a));
        // The fused update and sum: bitwise the two operations one after the other.
        for b in [Some(&b[..]), None] {
            let mut fused = a.clone();
            let got = pool_of(2).install(|| axpy_then_dot(&mut fused, 0.3, &y, b, &mask));
            let mut plain = a.clone();
            axpy(&mut plain, 0.3, &y);
            let want = masked_dot(&plain, b.unwrap_or(&plain), &mask);
            assert_eq!(fused, plain);
            assert_eq!(got.to_bits(), want.to_bits());
        }
        let ones = vec![1.0; n];
        assert_eq!(
            masked_sum(&a, &mask).to_bits(),
            masked_dot(&a, &ones, &mask).to_bits()
        );
    }
}
