//! SPH smoothing kernels. One file per kernel; the solver uses [`WendlandC2`].

mod wendland_c2;

pub use wendland_c2::WendlandC2;

/// Pairwise smoothing length across resolutions: h_ij = (h_i + h_j) / 2.
#[inline(always)]
pub fn pair_h(h_i: f64, h_j: f64) -> f64 {
    0.5 * (h_i + h_j)
}
