//! Newton projection of a point onto the path: the `s` closest to a measured pose, the path
//! rate and the distance from the path.
//!
//! Coordinates that are angles read back from a rotation (a 3D tool's roll and yaw, in
//! `(-pi, pi]`) are first moved by whole turns to within `pi` of the path at the guess
//! ([`PathProjector::with_wrapped`]), so a path whose yaw passes `pi` projects without a jump.

use crate::path::{MAX_PATH_DIM, Path, PathPoint};
use std::f64::consts::{PI, TAU};

/// Newton projection of a point onto the path, from a starting guess.
#[derive(Debug, Clone)]
pub struct PathProjector {
    path: Path,
    point: PathPoint,
    lo: f64,
    hi: f64,
    wrapped: [bool; MAX_PATH_DIM],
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
            wrapped: [false; MAX_PATH_DIM],
        }
    }

    /// The same projection, unwrapping coordinates `coords` (angles in `(-pi, pi]`) to the
    /// path's branch.
    pub fn with_wrapped(mut self, coords: &[usize]) -> Self {
        for &k in coords {
            if k < MAX_PATH_DIM {
                self.wrapped[k] = true;
            }
        }
        self
    }

    /// The closest `s` to `x` near `guess`, the path rate `sdot = f' . xd / |f'|^2`, and the
    /// distance from the path.
    pub fn project(&mut self, x: &[f64], xd: &[f64], guess: f64) -> (f64, f64, f64) {
        let n = self.path.dim();
        let mut s = guess.clamp(self.lo, self.hi);
        let mut unwrapped = [0.0; MAX_PATH_DIM];
        let x = if self.wrapped.iter().any(|w| *w) {
            self.path.eval(s, &mut self.point);
            for k in 0..n.min(x.len()) {
                unwrapped[k] = x[k];
                if self.wrapped[k] {
                    let turns = ((self.point.x[k] - x[k] + PI) / TAU).floor();
                    unwrapped[k] += turns * TAU;
                }
            }
            &unwrapped[..n.min(x.len())]
        } else {
            x
        };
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
