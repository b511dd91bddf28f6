//! Spectra of time series: dominant frequency (Strouhal number) and the high-frequency share
//! of a signal (force signal quality).
//!
//! The signal after `start` is resampled uniformly (steps may vary), its mean removed, a Hann
//! window applied, and the FFT's peak refined by a parabola through the log-magnitudes of the
//! peak bin and its two neighbours.

use rustfft::{num_complex::Complex, FftPlanner};

/// A uniformly resampled window of a series.
fn resample(t: &[f64], s: &[f64], start: f64) -> Option<(Vec<f64>, f64)> {
    let first = t.iter().position(|&ti| ti >= start)?;
    let (t, s) = (&t[first..], &s[first..]);
    if t.len() < 16 || s.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let span = t[t.len() - 1] - t[0];
    if span <= 0.0 {
        return None;
    }
    let n = t.len();
    let dt = span / (n - 1) as f64;
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    for m in 0..n {
        let tm = t[0] + m as f64 * dt;
        while k + 2 < n && t[k + 1] < tm {
            k += 1;
        }
        let (t0, t1) = (t[k], t[k + 1]);
        let a = if t1 > t0 {
            ((tm - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(s[k] + a * (s[k + 1] - s[k]));
    }
    let mean = out.iter().sum::<f64>() / n as f64;
    out.iter_mut().for_each(|v| *v -= mean);
    Some((out, dt))
}

fn power_spectrum(x: &[f64], window: bool) -> Vec<f64> {
    let n = x.len();
    let mut buf: Vec<Complex<f64>> = x
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let w = if window {
                0.5 * (1.0 - (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos())
            } else {
                1.0
            };
            Complex::new(v * w, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    buf[..n / 2 + 1].iter().map(|c| c.norm_sqr()).collect()
}

/// A frequency is a result only if the window holds at least this many periods of it: with
/// fewer, the peak lies among the lowest bins, where a window's share of one slow swing, a
/// start-up transient or a drift (the window's mean is removed, not its trend) look alike.
pub const MIN_PERIODS: usize = 3;

/// A frequency is a result only if its peak stands this many times above the spectrum's median
/// bin: the largest of M bins of white noise is about log2(M) times their median (12 for a
/// 10⁴-sample window);
/// the shedding line stood 1.1·10⁵ times above it or more in all sixteen runs of the
/// error-against-run-time ladder of 2026-12-25, lift and probe, whose Cl ratios reach 1.2.
pub const MIN_PEAK_OVER_MEDIAN: f64 = 100.0;

/// Dominant frequency of the series (t, s) from `start` on. `None` if the window is too short,
/// the signal flat or noise (no peak [`MIN_PEAK_OVER_MEDIAN`] times the median), the
/// spectrum's peak below [`MIN_PERIODS`] periods in the window, or the peak in the last bin (the
/// sampling's Nyquist frequency: a step-to-step alternation, not a frequency of the flow, and
/// no neighbour above it to refine it with).
pub fn dominant_frequency(t: &[f64], s: &[f64], start: f64) -> Option<f64> {
    let (x, dt) = resample(t, s, start)?;
    let n = x.len();
    let power = power_spectrum(&x, true);
    let (k, &pk) = power
        .iter()
        .enumerate()
        .skip(1)
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    if pk <= 0.0 || k < MIN_PERIODS || k + 1 >= power.len() {
        return None;
    }
    let mut sorted = power[1..].to_vec();
    sorted.sort_by(f64::total_cmp);
    if pk < MIN_PEAK_OVER_MEDIAN * sorted[sorted.len() / 2] {
        return None;
    }
    let (a, b, c) = (
        power[k - 1].max(1e-300).ln(),
        pk.ln(),
        power[k + 1].max(1e-300).ln(),
    );
    let denom = a - 2.0 * b + c;
    let offset = if denom < 0.0 {
        (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some((k as f64 + offset) / (n as f64 * dt))
}

/// rms of the signal above `f_cut` over its rms at and below `f_cut` (mean removed, no window,
/// Parseval over the one-sided spectrum).
pub fn high_frequency_ratio(t: &[f64], s: &[f64], start: f64, f_cut: f64) -> Option<f64> {
    let (x, dt) = resample(t, s, start)?;
    let n = x.len();
    let power = power_spectrum(&x, false);
    let (mut low, mut high) = (0.0, 0.0);
    for (k, &p) in power.iter().enumerate().skip(1) {
        let f = k as f64 / (n as f64 * dt);
        if f > f_cut {
            high += p;
        } else {
            low += p;
        }
    }
    (low > 0.0).then(|| (high / low).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_sine_frequency_between_bins_on_uneven_samples() {
        let f = 0.2137;
        let mut t = vec![0.0];
        while *t.last().unwrap() < 120.0 {
            let k = t.len() as f64;
            t.push(t.last().unwrap() + 0.01 + 0.002 * (k * 0.37).sin());
        }
        let s: Vec<f64> = t
            .iter()
            .map(|&ti| (2.0 * std::f64::consts::PI * f * ti).sin() + 0.3)
            .collect();
        let got = dominant_frequency(&t, &s, 20.0).unwrap();
        assert!((got - f).abs() < 0.002, "{got}");
    }

    #[test]
    fn high_frequency_ratio_of_a_sine_plus_noise() {
        let n = 8000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let s: Vec<f64> = t
            .iter()
            .map(|&ti| {
                (2.0 * std::f64::consts::PI * 0.2 * ti).sin()
                    + 0.1 * (2.0 * std::f64::consts::PI * 5.0 * ti).sin()
            })
            .collect();
        let r = high_frequency_ratio(&t, &s, 0.0, 0.6).unwrap();
        assert!((r - 0.1).abs() < 0.01, "{r}");
        assert!(dominant_frequency(&t, &vec![1.0; n], 0.0).is_none());
    }

    #[test]
    fn no_frequency_from_a_window_of_too_few_periods_or_at_the_nyquist_edge() {
        let sine = |f: f64, t: &[f64]| -> Vec<f64> {
            t.iter()
                .map(|&ti| (2.0 * std::f64::consts::PI * f * ti).sin())
                .collect()
        };
        // Ten time units sampled every 0.01: 0.2 has 2 periods in the window, 0.5 has 5.
        let t: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.01).collect();
        assert!(dominant_frequency(&t, &sine(0.2, &t), 0.0).is_none());
        let five = dominant_frequency(&t, &sine(0.5, &t), 0.0).unwrap();
        assert!((five - 0.5).abs() < 0.01, "{five}");
        // A window of 0.15 (the summary of a 0.3-long run): nothing to report.
        assert!(dominant_frequency(&t[..31], &sine(0.2, &t)[..31], 0.15).is_none());
        // A step-to-step alternation (+1, −1, ...) peaks at the Nyquist bin: not a frequency.
        let alternating: Vec<f64> = (0..t.len()).map(|i| [1.0, -1.0][i % 2]).collect();
        assert!(dominant_frequency(&t, &alternating, 0.0).is_none());
        // Noise alone (a step-to-step random sequence) has no frequency; the same noise on a
        // sine of 1.2 times its rms (a lift ratio of about 0.8, as at 5 particles per diameter)
        // leaves the sine's.
        let mut state = 12345u64;
        let noise: Vec<f64> = (0..t.len())
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        assert!(dominant_frequency(&t, &noise, 0.0).is_none());
        let noisy: Vec<f64> = sine(0.5, &t)
            .iter()
            .zip(&noise)
            .map(|(s, e)| 0.5 * s + e)
            .collect();
        let found = dominant_frequency(&t, &noisy, 0.0).unwrap();
        assert!((found - 0.5).abs() < 0.01, "{found}");
        // A drift larger than the oscillation: the window's dominant motion is the drift, and
        // no harmonic or side lobe above it is reported instead.
        let drifting: Vec<f64> = sine(0.5, &t)
            .iter()
            .zip(&t)
            .map(|(s, ti)| s + 2.0 * ti)
            .collect();
        assert!(dominant_frequency(&t, &drifting, 0.0).is_none());
    }
}
