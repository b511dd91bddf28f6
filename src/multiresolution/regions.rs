//! Where the resolutions are: nested buffers, each a band inside a rectangle with rounded
//! corners (the seed's Fig. 2), and the distance ε into a buffer from its coarse side.

use crate::scene::{Buffer, Scene};

/// A rectangle with its four corners rounded, as a signed distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundedRect {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
    pub corner_radius: f64,
}

impl RoundedRect {
    /// Distance from the outline, positive inside. In a corner it is the distance from the arc.
    pub fn depth(&self, x: f64, y: f64) -> f64 {
        let (cx, cy) = (
            0.5 * (self.x_min + self.x_max),
            0.5 * (self.y_min + self.y_max),
        );
        let r = self.corner_radius;
        let qx = (x - cx).abs() - (0.5 * (self.x_max - self.x_min) - r);
        let qy = (y - cy).abs() - (0.5 * (self.y_max - self.y_min) - r);
        // Off the corners one of the two is zero, and hypot (a libm call, the largest cost of
        // split and merge when taken for every particle) gives the other exactly.
        let (ox, oy) = (qx.max(0.0), qy.max(0.0));
        let outside = if ox == 0.0 {
            oy
        } else if oy == 0.0 {
            ox
        } else {
            ox.hypot(oy)
        };
        let inside = qx.max(qy).min(0.0);
        r - outside - inside
    }

    /// `n` points spaced evenly along the outline, counter-clockwise (for pictures): four
    /// quarter arcs, each followed by the straight side to the next.
    pub fn outline(&self, n: usize) -> Vec<[f64; 2]> {
        use std::f64::consts::FRAC_PI_2;
        let r = self.corner_radius;
        let (w, h) = (self.x_max - self.x_min, self.y_max - self.y_min);
        // Corner centres counter-clockwise from the lower right, and the side after each arc.
        let corners = [
            ([self.x_max - r, self.y_min + r], h - 2.0 * r),
            ([self.x_max - r, self.y_max - r], w - 2.0 * r),
            ([self.x_min + r, self.y_max - r], h - 2.0 * r),
            ([self.x_min + r, self.y_min + r], w - 2.0 * r),
        ];
        let arc = FRAC_PI_2 * r;
        let perimeter = 4.0 * arc + 2.0 * (w - 2.0 * r) + 2.0 * (h - 2.0 * r);
        let point_at = |mut s: f64| -> [f64; 2] {
            for (c, &([cx, cy], side)) in corners.iter().enumerate() {
                let a0 = (c as f64 - 1.0) * FRAC_PI_2;
                if s <= arc && r > 0.0 {
                    let a = a0 + s / r;
                    return [cx + r * a.cos(), cy + r * a.sin()];
                }
                s -= arc;
                let a1 = a0 + FRAC_PI_2;
                if s <= side {
                    let (ex, ey) = (cx + r * a1.cos(), cy + r * a1.sin());
                    return [ex - a1.sin() * s, ey + a1.cos() * s];
                }
                s -= side;
            }
            [self.x_max, self.y_min + r]
        };
        (0..n)
            .map(|k| point_at(perimeter * k as f64 / n as f64))
            .collect()
    }
}

/// Which part of the domain a point lies in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Zone {
    /// A region of one resolution: level 0 is the finest (inside the innermost buffer).
    Level(usize),
    /// Inside buffer `k` (between levels k and k + 1), at depth ε ∈ (0, l) from its coarse side.
    Buffer { k: usize, eps: f64 },
}

/// One buffer: its outline, width, and the diameters on either side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BufferZone {
    pub outline: RoundedRect,
    /// Width l.
    pub width: f64,
    /// Diameter on the fine side (d_s of this buffer) and on the coarse side (d_L = √2 d_s).
    pub fine_diameter: f64,
    pub coarse_diameter: f64,
}

impl BufferZone {
    pub fn from_scene(b: &Buffer, fine_diameter: f64) -> Self {
        BufferZone {
            outline: RoundedRect {
                x_min: b.x_min,
                x_max: b.x_max,
                y_min: b.y_min,
                y_max: b.y_max,
                corner_radius: b.corner_radius,
            },
            width: b.width,
            fine_diameter,
            coarse_diameter: fine_diameter * std::f64::consts::SQRT_2,
        }
    }

    /// The buffer's boundary with the finer region: the outline shrunk by the width (its
    /// corners rounded with what is left of the radius).
    pub fn fine_side(&self) -> RoundedRect {
        let (o, l) = (self.outline, self.width);
        RoundedRect {
            x_min: o.x_min + l,
            x_max: o.x_max - l,
            y_min: o.y_min + l,
            y_max: o.y_max - l,
            corner_radius: (o.corner_radius - l).max(0.0),
        }
    }

    /// ε, the distance into the buffer from its coarse side (negative outside the outline).
    #[inline]
    pub fn eps(&self, x: f64, y: f64) -> f64 {
        self.outline.depth(x, y)
    }

    /// False where ε < 0 for certain, outside the outline's bounding box: a test of four
    /// comparisons before [`Self::eps`], for the many coarse particles far from the buffer.
    #[inline]
    pub fn may_contain(&self, x: f64, y: f64) -> bool {
        let o = &self.outline;
        (o.x_min..=o.x_max).contains(&x) && (o.y_min..=o.y_max).contains(&y)
    }

    /// The seed's eq. (1) read as the text says: the diameter falls linearly from d_L at the
    /// coarse side (ε = 0) to d_s at the fine side (ε = l).
    #[inline]
    pub fn diameter_at(&self, eps: f64) -> f64 {
        let t = (eps / self.width).clamp(0.0, 1.0);
        self.coarse_diameter + (self.fine_diameter - self.coarse_diameter) * t
    }
}

/// All buffers of a scene, innermost first.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Regions {
    pub buffers: Vec<BufferZone>,
}

impl Regions {
    pub fn from_scene(scene: &Scene) -> Self {
        Regions {
            buffers: scene
                .buffers
                .iter()
                .enumerate()
                .map(|(k, b)| BufferZone::from_scene(b, scene.level_diameter(k)))
                .collect(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.buffers.is_empty()
    }

    /// The zone of a point: the innermost buffer it is inside of decides.
    pub fn zone(&self, x: f64, y: f64) -> Zone {
        for (k, b) in self.buffers.iter().enumerate() {
            let eps = b.eps(x, y);
            if eps >= b.width {
                return Zone::Level(k);
            }
            if eps > 0.0 {
                return Zone::Buffer { k, eps };
            }
        }
        Zone::Level(self.buffers.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect() -> RoundedRect {
        RoundedRect {
            x_min: -3.0,
            x_max: 7.0,
            y_min: -3.0,
            y_max: 3.0,
            corner_radius: 1.0,
        }
    }

    #[test]
    fn depth_is_the_distance_from_the_outline_and_from_the_arc_in_corners() {
        let r = rect();
        assert!((r.depth(0.0, 0.0) - 3.0).abs() < 1e-12);
        assert!((r.depth(-2.5, 0.0) - 0.5).abs() < 1e-12);
        assert!((r.depth(8.0, 0.0) + 1.0).abs() < 1e-12);
        // Corner centre (6, 2): a point on the diagonal 0.5 outside the arc.
        let s = 1.5 / std::f64::consts::SQRT_2;
        assert!((r.depth(6.0 + s, 2.0 + s) + 0.5).abs() < 1e-12);
        // The sharp corner itself lies outside the rounded outline.
        assert!(r.depth(7.0, 3.0) < 0.0);
    }

    #[test]
    fn outline_points_lie_on_the_outline() {
        let r = rect();
        for p in r.outline(200) {
            assert!(r.depth(p[0], p[1]).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn the_fine_side_lies_one_width_inside_the_outline() {
        let b = BufferZone {
            outline: rect(),
            width: 1.0,
            fine_diameter: 0.1,
            coarse_diameter: 0.1 * std::f64::consts::SQRT_2,
        };
        for p in b.fine_side().outline(200) {
            assert!((b.eps(p[0], p[1]) - b.width).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn diameter_falls_linearly_across_the_buffer() {
        let b = BufferZone {
            outline: rect(),
            width: 1.0,
            fine_diameter: 0.1,
            coarse_diameter: 0.1 * std::f64::consts::SQRT_2,
        };
        assert!((b.diameter_at(0.0) - b.coarse_diameter).abs() < 1e-15);
        assert!((b.diameter_at(1.0) - 0.1).abs() < 1e-15);
        let mid = 0.5 * (b.coarse_diameter + 0.1);
        assert!((b.diameter_at(0.5) - mid).abs() < 1e-15);
    }
}
