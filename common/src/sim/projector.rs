//! Newton projection of a point onto the path: the `s` closest to a measured pose, the path
//! rate and the distance from the path.

use crate::path::{Path, PathPoint};

/// Newton projection of a point onto the path, from a starting guess.
#[derive(Debug, Clone)]
pub struct PathProjector {
    path: Path,
    point: PathPoint,
    lo: f64,
    hi: f64,
}

impl PathProjector {
    /// Projection onto `path`, allowed to run `margin` beyond either end.
    pub fn new(path: Path, margin: f64) -> Self {
        let (lo, hi) = (path.s0() - margin, path.sf() + margin);
        let point = PathPoint::zeros(path.dim());
        Self {
            path,
            point,
            lo,
            hi,
        }
    }

    /// The closest `s` to `x` near `guess`, the path rate `sdot = f' . xd / |f'|^2`, and the
    /// distance from the path.
    pub fn project(&mut self, x: &[f64], xd: &[f64], guess: f64) -> (f64, f64, f64) {
        let n = self.path.dim();
        let mut s = guess.clamp(self.lo, self.hi);
        for _ in 0..4 {
            self.path.eval(s, &mut self.point);
            let p = &self.point;
            let (mut g1, mut g2) = (0.0, 0.0);
            for k in 0..n {
                let r = p.x[k] - x[k];
                g1 += r * p.dx[k];
                g2 += p.dx[k] * p.dx[k] + r * p.ddx[k];
            }
            if g2 <= 0.0 || !g2.is_finite() {
                break;
            }
            let step = g1 / g2;
            s = (s - step).clamp(self.lo, self.hi);
            if step.abs() < 1e-13 {
                break;
            }
        }
        self.path.eval(s, &mut self.point);
        let p = &self.point;
        let (mut num, mut den, mut dist) = (0.0, 0.0, 0.0);
        for k in 0..n {
            num += p.dx[k] * xd[k];
            den += p.dx[k] * p.dx[k];
            dist += (p.x[k] - x[k]) * (p.x[k] - x[k]);
        }
        (s, if den > 0.0 { num / den } else { 0.0 }, dist.sqrt())
    }

    /// The path point of the last projection.
    pub fn last_point(&self) -> &PathPoint {
        &self.point
    }
}
