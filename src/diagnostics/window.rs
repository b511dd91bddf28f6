//! Statistics of a time series over its analysis window (t ≥ start): the mean, and the
//! amplitude √2 × rms about the mean (a sine's amplitude).

/// The values at times t ≥ start.
pub fn since(t: &[f64], v: &[f64], start: f64) -> Vec<f64> {
    t.iter()
        .zip(v)
        .filter(|(&t, _)| t >= start)
        .map(|(_, &x)| x)
        .collect()
}

/// Mean; `None` for no values.
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// √2 × rms about the mean; `None` for no values.
pub fn amplitude(v: &[f64]) -> Option<f64> {
    mean(v).map(|m| (2.0 * v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_has_its_amplitude() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.01).collect();
        let v: Vec<f64> = t
            .iter()
            .map(|&t| 1.0 + 0.5 * (std::f64::consts::TAU * t).sin())
            .collect();
        let w = since(&t, &v, 0.0);
        assert!((mean(&w).unwrap() - 1.0).abs() < 1e-12);
        assert!((amplitude(&w).unwrap() - 0.5).abs() < 1e-9);
        assert_eq!(since(&t, &v, 5.0).len(), 500);
        assert_eq!(mean(&[]), None);
    }
}
