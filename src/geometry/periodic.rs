//! Periodic axes: minimum-image distances and wrapping of positions.

/// Which axes are periodic, and their periods. A period of 0 means "not periodic".
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Periodicity {
    pub x_min: f64,
    pub period_x: f64,
    pub y_min: f64,
    pub period_y: f64,
}

impl Periodicity {
    /// x_i − x_j, y_i − y_j by the minimum image on periodic axes.
    #[inline(always)]
    pub fn delta(&self, xi: f64, yi: f64, xj: f64, yj: f64) -> (f64, f64) {
        (
            min_image(xi - xj, self.period_x),
            min_image(yi - yj, self.period_y),
        )
    }

    /// Bring a position back into the periodic box.
    #[inline(always)]
    pub fn wrap(&self, x: f64, y: f64) -> (f64, f64) {
        (
            wrap_into(x, self.x_min, self.period_x),
            wrap_into(y, self.y_min, self.period_y),
        )
    }
}

#[inline(always)]
fn min_image(d: f64, period: f64) -> f64 {
    if period > 0.0 {
        let half = 0.5 * period;
        if d > half {
            d - period
        } else if d < -half {
            d + period
        } else {
            d
        }
    } else {
        d
    }
}

#[inline(always)]
fn wrap_into(x: f64, min: f64, period: f64) -> f64 {
    if period > 0.0 && (x < min || x >= min + period) {
        let w = min + (x - min).rem_euclid(period);
        // rem_euclid can round up to exactly `period`.
        if w >= min + period {
            min
        } else {
            w
        }
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_and_wrap() {
        let p = Periodicity {
            x_min: 0.0,
            period_x: 0.0,
            y_min: -5.0,
            period_y: 10.0,
        };
        assert_eq!(p.delta(1.0, 4.9, 0.0, -4.9), (1.0, 4.9 - -4.9 - 10.0));
        let (x, y) = p.wrap(30.0, 5.5);
        assert_eq!(x, 30.0);
        assert!((y - -4.5).abs() < 1e-12);
        assert_eq!(p.wrap(0.0, 5.0).1, -5.0);
    }
}
