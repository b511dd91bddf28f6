//! The wake's figures over an analysis window — St from a probe's vorticity and from the lift,
//! mean Cd, Cl amplitude, and the lift's high-frequency ratio — computed one way for both a
//! run's summary (from its series in memory) and `karman analyse` (from a run folder's CSV
//! files), so the two agree bitwise over the same window.

use super::spectrum::{dominant_frequency, high_frequency_ratio};
use super::window;
use crate::scene::Scene;

/// The time series a window's figures are taken from, one sample per step.
#[derive(Debug, Clone, Copy)]
pub struct WakeSeries<'a> {
    pub t: &'a [f64],
    /// Drag and lift coefficients; `None` for a scene without a cylinder.
    pub cd_cl: Option<(&'a [f64], &'a [f64])>,
    /// The first probe's vorticity; `None` for a scene without probes.
    pub probe_vorticity: Option<&'a [f64]>,
}

/// The figures of a window; `None` where the series has no such figure (no cylinder, no probe,
/// a window too short or a flat signal). Never NaN. `T` is another thing held per figure,
/// e.g. an ensemble's spread of it.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct WakeFigures<T = Option<f64>> {
    pub strouhal_probe: T,
    pub strouhal_lift: T,
    pub cd_mean: T,
    pub cl_amplitude: T,
    /// rms of Cl above 3× the shedding frequency over its rms at and below it; the shedding
    /// frequency is the probe's, or the lift's without a probe.
    pub cl_high_frequency_ratio: T,
}

impl<T> WakeFigures<T> {
    /// The figures in their declared order.
    pub fn into_array(self) -> [T; 5] {
        [
            self.strouhal_probe,
            self.strouhal_lift,
            self.cd_mean,
            self.cl_amplitude,
            self.cl_high_frequency_ratio,
        ]
    }

    /// From the figures in their declared order.
    pub fn from_array(
        [strouhal_probe, strouhal_lift, cd_mean, cl_amplitude, ratio]: [T; 5],
    ) -> Self {
        WakeFigures {
            strouhal_probe,
            strouhal_lift,
            cd_mean,
            cl_amplitude,
            cl_high_frequency_ratio: ratio,
        }
    }
}

/// The figures of the samples with `start ≤ t` (and `t ≤ end` when given), for a cylinder of
/// diameter `d` in a stream of speed `u`.
pub fn wake_figures(s: WakeSeries, start: f64, end: Option<f64>, d: f64, u: f64) -> WakeFigures {
    // The series up to `end`: the spectra take a window's start, its end is the slice's.
    let n = end.map_or(s.t.len(), |end| s.t.partition_point(|&t| t <= end));
    let t = &s.t[..n];
    let finite = |v: Option<f64>| v.filter(|v| v.is_finite());
    let st = |f: Option<f64>| finite(f.map(|f| f * d / u));
    let f_probe = s
        .probe_vorticity
        .and_then(|w| dominant_frequency(t, &w[..n], start));
    let mut figures = WakeFigures {
        strouhal_probe: st(f_probe),
        ..WakeFigures::default()
    };
    if let Some((cd, cl)) = s.cd_cl {
        let (cd, cl) = (&cd[..n], &cl[..n]);
        let f_lift = dominant_frequency(t, cl, start);
        let f_shed = f_probe.or(f_lift);
        figures.strouhal_lift = st(f_lift);
        figures.cd_mean = finite(window::mean(&window::since(t, cd, start)));
        figures.cl_amplitude = finite(window::amplitude(&window::since(t, cl, start)));
        figures.cl_high_frequency_ratio =
            finite(f_shed.and_then(|f| high_frequency_ratio(t, cl, start, 3.0 * f)));
    }
    figures
}

/// The figures of a run of `scene` from its series (`cd`, `cl` are ignored for a scene without
/// a cylinder), over `start ≤ t` (and `t ≤ end` when given), in the scene's own scales.
pub fn scene_wake_figures(
    scene: &Scene,
    t: &[f64],
    (cd, cl): (&[f64], &[f64]),
    probe_vorticity: Option<&[f64]>,
    start: f64,
    end: Option<f64>,
) -> WakeFigures {
    let (d, u) = scene.strouhal_scales();
    let series = WakeSeries {
        t,
        cd_cl: scene.cylinder.is_some().then_some((cd, cl)),
        probe_vorticity,
    };
    wake_figures(series, start, end, d, u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A lift that changes its frequency halfway: each half's window finds its own, and the
    /// window's end cuts the series where it says.
    #[test]
    fn the_window_end_bounds_every_figure() {
        let t: Vec<f64> = (0..20_000).map(|k| k as f64 * 0.01).collect();
        let cl: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 100.0 {
                    0.3 * (TAU * 0.2 * t).sin()
                } else {
                    0.6 * (TAU * 0.1 * t).sin()
                }
            })
            .collect();
        let cd: Vec<f64> = t
            .iter()
            .map(|&t| if t < 100.0 { 1.4 } else { 1.2 })
            .collect();
        let series = WakeSeries {
            t: &t,
            cd_cl: Some((&cd, &cl)),
            probe_vorticity: None,
        };
        let first = wake_figures(series, 20.0, Some(99.99), 2.0, 1.0);
        let second = wake_figures(series, 120.0, None, 2.0, 1.0);
        assert!(
            (first.strouhal_lift.unwrap() - 0.4).abs() < 0.004,
            "{first:?}"
        );
        assert!(
            (second.strouhal_lift.unwrap() - 0.2).abs() < 0.004,
            "{second:?}"
        );
        assert!((first.cd_mean.unwrap() - 1.4).abs() < 1e-12);
        assert!((second.cd_mean.unwrap() - 1.2).abs() < 1e-12);
        assert!((first.cl_amplitude.unwrap() - 0.3).abs() < 0.003);
        assert!((second.cl_amplitude.unwrap() - 0.6).abs() < 0.006);
        // Clean sines: nothing above three times the shedding frequency.
        assert!(first.cl_high_frequency_ratio.unwrap() < 0.01);
        // No probe, no probe figure; no cylinder, no force figures.
        assert_eq!(first.strouhal_probe, None);
        let none = wake_figures(
            WakeSeries {
                cd_cl: None,
                ..series
            },
            20.0,
            None,
            1.0,
            1.0,
        );
        assert_eq!(none, WakeFigures::default());
    }
}
