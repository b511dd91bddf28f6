//! Wendland C2 kernel in 2D (Wendland 1995; Dehnen & Aly 2012), support radius 2h:
//! W(r, h) = 7/(4π h²) (1 − q/2)⁴ (2q + 1), q = r/h ≤ 2.
//! Unlike the cubic and quintic splines it does not clump particles (no pairing instability).

use std::f64::consts::PI;

/// The 2D Wendland C2 kernel.
#[derive(Debug, Clone, Copy, Default)]
pub struct WendlandC2;

impl WendlandC2 {
    /// Support radius over h.
    pub const SUPPORT: f64 = 2.0;

    /// W(r, h).
    #[inline(always)]
    pub fn w(r: f64, h: f64) -> f64 {
        // One division (1/h) rather than three: these are evaluated per pair in the step.
        let inv_h = 1.0 / h;
        let q = r * inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        7.0 / (4.0 * PI) * inv_h * inv_h * t2 * t2 * (2.0 * q + 1.0)
    }

    /// (1/r) dW/dr, so that ∇_i W_ij = r_ij · this; finite at r = 0.
    #[inline(always)]
    pub fn grad_over_r(r: f64, h: f64) -> f64 {
        let inv_h = 1.0 / h;
        let q = r * inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        // dW/dr = α (−5 q / h)(1 − q/2)³, divided by r = q h.
        let inv_h2 = inv_h * inv_h;
        -35.0 / (4.0 * PI) * inv_h2 * inv_h2 * t * t * t
    }

    /// W and (1/r) dW/dr together, sharing the arithmetic.
    #[inline(always)]
    pub fn w_and_grad_over_r(r: f64, h: f64) -> (f64, f64) {
        let inv_h = 1.0 / h;
        let q = r * inv_h;
        if q >= 2.0 {
            return (0.0, 0.0);
        }
        let alpha = 7.0 / (4.0 * PI) * inv_h * inv_h;
        let t = 1.0 - 0.5 * q;
        let t3 = t * t * t;
        (
            alpha * t3 * t * (2.0 * q + 1.0),
            -5.0 * alpha * inv_h * inv_h * t3,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ W dA = 1 (radial quadrature).
    #[test]
    fn integrates_to_one() {
        let h = 0.37;
        let n = 20_000;
        let dr = 2.0 * h / n as f64;
        let integral: f64 = (0..n)
            .map(|k| {
                let r = (k as f64 + 0.5) * dr;
                2.0 * PI * r * WendlandC2::w(r, h) * dr
            })
            .sum();
        assert!((integral - 1.0).abs() < 1e-6, "{integral}");
    }

    /// The gradient matches a finite difference of W.
    #[test]
    fn gradient_is_derivative_of_w() {
        let h = 0.13;
        for k in 1..40 {
            let r = k as f64 * 0.005;
            let eps = 1e-7;
            let fd = (WendlandC2::w(r + eps, h) - WendlandC2::w(r - eps, h)) / (2.0 * eps);
            let (w, g) = WendlandC2::w_and_grad_over_r(r, h);
            assert!(
                (g * r - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                "r = {r}: {} vs {fd}",
                g * r
            );
            assert!((w - WendlandC2::w(r, h)).abs() < 1e-12);
            assert!((g - WendlandC2::grad_over_r(r, h)).abs() < 1e-9);
        }
        assert_eq!(WendlandC2::w(2.0 * h, h), 0.0);
    }

    /// On a square lattice with h = 1.3 d: Σ W d² ≈ 1 within 1 %, Σ ∇W d² ≈ 0.
    #[test]
    fn lattice_sums() {
        let d = 0.1;
        let h = 1.3 * d;
        let (mut s, mut gx, mut gy) = (0.0, 0.0, 0.0);
        for i in -5..=5 {
            for j in -5..=5 {
                // W summed at a point off the lattice, ∇W at a lattice point.
                let (x, y) = (i as f64 * d + 0.013, j as f64 * d - 0.007);
                s += WendlandC2::w((x * x + y * y).sqrt(), h) * d * d;
                let (x, y) = (i as f64 * d, j as f64 * d);
                let g = WendlandC2::grad_over_r((x * x + y * y).sqrt(), h);
                gx += g * x * d * d;
                gy += g * y * d * d;
            }
        }
        assert!((s - 1.0).abs() < 0.01, "Σ W d² = {s}");
        assert!(gx.abs() < 1e-9 && gy.abs() < 1e-9, "Σ ∇W d² = ({gx}, {gy})");
    }
}
