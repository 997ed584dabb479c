//! The shapes of the map and its extent: k-σ ellipses, discs, the planner's keep-out
//! boundaries (eqs. 11 and 13), and the view that holds them all with equal scales on x and y.

use nalgebra::{Cholesky, Matrix2, Vector2};

use planner::risk::RiskZone;

/// Segments of a drawn ellipse, disc or boundary.
pub(crate) const SEGMENTS: usize = 96;

/// The angle of segment `k` of [`SEGMENTS`].
#[allow(clippy::cast_precision_loss, reason = "a few hundred segment indices")]
fn angle(k: usize, segments: usize) -> f64 {
    k as f64 / segments as f64 * std::f64::consts::TAU
}

/// Points on the k-σ ellipse of N(μ, Σ): μ + k·L·(cos θ, sin θ), L Lᵀ = Σ.
pub(crate) fn ellipse(mean: [f64; 2], cov: &[[f64; 2]; 2], k: f64) -> Vec<(f64, f64)> {
    let m = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    let l = Cholesky::new(m)
        .map(|c| c.l())
        .unwrap_or_else(Matrix2::zeros);
    (0..=SEGMENTS)
        .map(|s| {
            let a = angle(s, SEGMENTS);
            let p = Vector2::from(mean) + l * Vector2::new(a.cos(), a.sin()) * k;
            (p.x, p.y)
        })
        .collect()
}

/// Points on the circle of centre `c` and radius `r`.
pub(crate) fn circle(c: Vector2<f64>, r: f64) -> Vec<(f64, f64)> {
    (0..=SEGMENTS)
        .map(|s| {
            let a = angle(s, SEGMENTS);
            (c.x + r * a.cos(), c.y + r * a.sin())
        })
        .collect()
}

/// `segments` + 1 points of the keep-out boundary the planner enforces around `z`'s mean
/// (eqs. 11 and 13): x = μ − ρ(a)·a over unit directions a, where ρ(a) = b + c·√(aᵀΣa),
/// b = r (a sensing zone, eq. 11) or δ₂·c*ᵢ (a jammer, for robot i, eq. 13), and c the
/// planner's margin factor. Σ and c are those of the run's planner variant.
pub(crate) fn keep_out_points(z: &RiskZone<f64>, b: f64, segments: usize) -> Vec<(f64, f64)> {
    (0..=segments)
        .map(|k| {
            let th = angle(k, segments);
            let a = Vector2::new(th.cos(), th.sin());
            let rho = b + z.c * a.dot(&(z.cov * a)).sqrt();
            let p = z.mean - a * rho;
            (p.x, p.y)
        })
        .collect()
}

/// A view of the map: `x0..x1`, `y0..y1` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct View {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl View {
    /// The bounding box of `pts` with a 5 % margin on each side, at least 1 m wide and high;
    /// (−1, 1)² without any finite point.
    pub(crate) fn around(pts: impl IntoIterator<Item = (f64, f64)>) -> View {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in pts {
            if x.is_finite() && y.is_finite() {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
        if !x0.is_finite() {
            return View {
                x0: -1.0,
                x1: 1.0,
                y0: -1.0,
                y1: 1.0,
            };
        }
        let grow = |a: f64, b: f64| {
            let (c, h) = ((a + b) / 2.0, ((b - a) / 2.0).max(0.5) * 1.05);
            (c - h, c + h)
        };
        let ((x0, x1), (y0, y1)) = (grow(x0, x1), grow(y0, y1));
        View { x0, x1, y0, y1 }
    }

    /// The plotting area's height (px) for a width of `width` px with equal scales on x and y:
    /// `width`·(height / width of the view), kept within [`min`, `max`]·`width`. When the ratio
    /// is clamped, the view's short side grows about its centre so the scales stay equal
    /// (nothing is clipped; a flat scene gets some air instead of a sliver).
    pub(crate) fn fit(self, width: u32, min: f64, max: f64) -> (View, u32) {
        let (w, h) = (self.x1 - self.x0, self.y1 - self.y0);
        let ratio = (h / w).clamp(min, max);
        let mut v = self;
        if h / w < ratio {
            let (c, half) = ((v.y0 + v.y1) / 2.0, w * ratio / 2.0);
            (v.y0, v.y1) = (c - half, c + half);
        } else if h / w > ratio {
            let (c, half) = ((v.x0 + v.x1) / 2.0, h / ratio / 2.0);
            (v.x0, v.x1) = (c - half, c + half);
        }
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "ratio ∈ [min, max], a few thousand pixels at most"
        )]
        let px = (f64::from(width) * ratio).round() as u32;
        (v, px)
    }
}

/// `pts` without the points closer than `step` (m) to the last one kept (the last point is
/// always kept): a long run's path drawn with one segment per pixel or so.
pub(crate) fn thin(pts: &[(f64, f64)], step: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(pts.len().min(4096));
    for (k, &p) in pts.iter().enumerate() {
        let far = out
            .last()
            .is_none_or(|q| (p.0 - q.0).hypot(p.1 - q.1) >= step);
        if far || k + 1 == pts.len() {
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fitted_view_keeps_equal_scales_and_holds_the_box() {
        let v = View::around([(0.0, 0.0), (10.0, 1.0)]);
        let (f, h) = v.fit(800, 0.4, 1.3);
        // A flat box: the ratio is clamped at 0.4, y grows about its centre.
        assert_eq!(h, 320);
        let ((w, hh), px) = ((f.x1 - f.x0, f.y1 - f.y0), f64::from(h) / 800.0);
        assert!((hh / w - px).abs() < 1e-9, "{hh} / {w} vs {px}");
        assert!(f.x0 < 0.0 && f.x1 > 10.0 && f.y0 < 0.0 && f.y1 > 1.0);
        // A box within the ratios: its own aspect, no padding beyond the margin.
        let (g, h) = View::around([(0.0, 0.0), (10.0, 6.0)]).fit(1000, 0.4, 1.3);
        assert!((f64::from(h) / 1000.0 - (g.y1 - g.y0) / (g.x1 - g.x0)).abs() < 1e-3);
    }

    #[test]
    fn thinning_keeps_the_ends_and_drops_the_close_points() {
        let pts: Vec<(f64, f64)> = (0..1000).map(|k| (f64::from(k) * 1e-3, 0.0)).collect();
        let t = thin(&pts, 0.1);
        assert_eq!(t.first(), pts.first());
        assert_eq!(t.last(), pts.last());
        assert!(t.len() <= 12, "{}", t.len());
        assert!(t
            .windows(2)
            .rev()
            .skip(1)
            .all(|w| w[1].0 - w[0].0 >= 0.1 - 1e-12));
    }
}
