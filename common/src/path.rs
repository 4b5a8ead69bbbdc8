//! Specified paths `X = f(s)` with their derivatives `f'(s)` and `f''(s)` (paper eq. 3).
//!
//! A path maps the path parameter `s in [s0, sf]` (dimensionless) to a point of task space
//! (for the dual arm: payload centre `x, y` in m and orientation `phi` in rad) or of joint space
//! (joint angles in rad). Every path stays defined a little beyond `sf` (and before `s0`),
//! because a trial may overshoot the end: the line and the circle are analytic, and the spline
//! continues with the polynomial of its end segments.
//!
//! Provided: the paper's line (13) and circle (14) as general [`Line`] and [`Arc`] paths, and
//! [`Spline`], a natural C2 cubic spline through waypoints, parameterized uniformly in `s`.
//! Evaluation writes into caller-provided arrays and never allocates.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest path dimension (task space of the dual arm is 3, a joint-space path has one
/// coordinate per joint).
pub const MAX_PATH_DIM: usize = 12;

/// A point of a path and its first two derivatives with respect to `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Number of used coordinates.
    pub dim: usize,
    /// `f(s)`.
    pub x: [f64; MAX_PATH_DIM],
    /// `f'(s)`.
    pub dx: [f64; MAX_PATH_DIM],
    /// `f''(s)`.
    pub ddx: [f64; MAX_PATH_DIM],
}

impl PathPoint {
    /// A zeroed point of dimension `dim`.
    pub fn zeros(dim: usize) -> Self {
        Self {
            dim,
            x: [0.0; MAX_PATH_DIM],
            dx: [0.0; MAX_PATH_DIM],
            ddx: [0.0; MAX_PATH_DIM],
        }
    }
}

/// Errors building a path.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PathError {
    /// Dimension outside `1..=MAX_PATH_DIM`.
    #[error("path dimension {dim} is outside 1..={MAX_PATH_DIM}")]
    BadDimension { dim: usize },
    /// Coordinates of different lengths.
    #[error(
        "path coordinate lists differ in length: expected {expected}, got {got} (waypoint {index})"
    )]
    DimensionMismatch {
        expected: usize,
        got: usize,
        index: usize,
    },
    /// A spline needs at least two waypoints.
    #[error("a spline needs at least 2 waypoints, got {got}")]
    TooFewWaypoints { got: usize },
    /// A value is NaN or infinite.
    #[error("path parameter `{name}` is not finite: {value}")]
    NotFinite { name: &'static str, value: f64 },
    /// The parameter range is empty or reversed.
    #[error("path range s0 = {s0} .. sf = {sf} is empty or reversed")]
    BadRange { s0: f64, sf: f64 },
}

/// A straight line `f(s) = start + (s - s0) / (sf - s0) * (end - start)`.
///
/// The paper's line (13): start `(0, 1.02, 0)`, end `(0.3, 0.32, pi/6)`, `s in [0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    /// Point at `s0` (task or joint units).
    pub start: Vec<f64>,
    /// Point at `sf`.
    pub end: Vec<f64>,
}

/// A circular arc in the plane with a linearly varying orientation:
/// `x = cx + r cos(theta0 + sweep s)`, `y = cy + r sin(theta0 + sweep s)`,
/// `phi = phi0 + dphi s` (with `s` normalized over `[s0, sf]`).
///
/// The paper's circle (14): centre `(0, 0.62)`, `r = 0.2`, `theta0 = 2 pi / 3`, `sweep = pi`,
/// `phi0 = 0`, `dphi = 0.5`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arc {
    /// Centre `[cx, cy]` in m.
    pub centre: [f64; 2],
    /// Radius in m.
    pub radius: f64,
    /// Polar angle at `s0`, rad.
    pub theta0: f64,
    /// Polar angle swept over the path, rad (sign gives the direction).
    pub sweep: f64,
    /// Orientation at `s0`, rad.
    pub phi0: f64,
    /// Orientation change over the path, rad.
    pub dphi: f64,
}

/// A natural cubic spline (C2) through waypoints, one knot every `1 / (N - 1)` of the range.
///
/// Beyond the ends it continues with the cubic of the first or last segment, so it stays C2
/// a little outside `[s0, sf]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    dim: usize,
    /// Waypoints, `knots x dim`, row-major.
    points: Vec<f64>,
    /// Second derivatives with respect to the normalized parameter at the knots, `knots x dim`.
    second: Vec<f64>,
    knots: usize,
}

/// The geometry of a path, without its parameter range.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Straight line.
    Line(Line),
    /// Planar arc, 3-dimensional `(x, y, phi)`.
    Arc(Arc),
    /// Cubic spline.
    Spline(Spline),
}

/// A specified path: a shape traversed as `s` goes from `s0` to `sf`.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    shape: Shape,
    s0: f64,
    sf: f64,
    dim: usize,
}

fn check_finite(name: &'static str, value: f64) -> Result<(), PathError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PathError::NotFinite { name, value })
    }
}

/// The waypoints row-major, `knots x dim`; an error where one has another dimension or a
/// coordinate is not finite.
fn flatten_waypoints(waypoints: &[Vec<f64>], dim: usize) -> Result<Vec<f64>, PathError> {
    let knots = waypoints.len();
    let mut points = Vec::with_capacity(knots * dim);
    for (index, w) in waypoints.iter().enumerate() {
        if w.len() != dim {
            return Err(PathError::DimensionMismatch {
                expected: dim,
                got: w.len(),
                index,
            });
        }
        for &v in w {
            check_finite("spline waypoint", v)?;
        }
        points.extend_from_slice(w);
    }
    Ok(points)
}

/// The natural spline's second derivatives at the knots of `points` (`knots x dim`,
/// row-major), with respect to the normalized parameter.
fn natural_second_derivatives(points: &[f64], knots: usize, dim: usize) -> Vec<f64> {
    // Natural spline on a uniform grid of spacing h = 1 / (knots - 1) in the normalized
    // parameter t: M_{i-1} + 4 M_i + M_{i+1} = 6 (P_{i+1} - 2 P_i + P_{i-1}) / h^2,
    // M_0 = M_{N-1} = 0. Thomas algorithm, one coordinate at a time.
    let mut second = vec![0.0; knots * dim];
    if knots > 2 {
        let h = 1.0 / (knots - 1) as f64;
        let inner = knots - 2;
        let mut cp = vec![0.0; inner];
        let mut dp = vec![0.0; inner];
        for k in 0..dim {
            for i in 0..inner {
                let j = i + 1;
                let rhs = 6.0
                    * (points[(j + 1) * dim + k] - 2.0 * points[j * dim + k]
                        + points[(j - 1) * dim + k])
                    / (h * h);
                let (c_prev, d_prev) = if i == 0 {
                    (0.0, 0.0)
                } else {
                    (cp[i - 1], dp[i - 1])
                };
                let denom = 4.0 - c_prev;
                cp[i] = 1.0 / denom;
                dp[i] = (rhs - d_prev) / denom;
            }
            let mut next = 0.0;
            for i in (0..inner).rev() {
                let m = dp[i] - cp[i] * next;
                second[(i + 1) * dim + k] = m;
                next = m;
            }
        }
    }
    second
}

impl Spline {
    /// Natural cubic spline through `waypoints` (each of the same dimension).
    pub fn new(waypoints: &[Vec<f64>]) -> Result<Self, PathError> {
        let knots = waypoints.len();
        if knots < 2 {
            return Err(PathError::TooFewWaypoints { got: knots });
        }
        let dim = waypoints[0].len();
        if dim == 0 || dim > MAX_PATH_DIM {
            return Err(PathError::BadDimension { dim });
        }
        let points = flatten_waypoints(waypoints, dim)?;
        let second = natural_second_derivatives(&points, knots, dim);
        Ok(Self {
            dim,
            points,
            second,
            knots,
        })
    }

    /// Number of coordinates.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Waypoints, one slice per knot.
    pub fn waypoint(&self, i: usize) -> &[f64] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    /// Number of waypoints.
    pub fn knots(&self) -> usize {
        self.knots
    }

    /// Evaluate at the normalized parameter `t` (0 at the first knot, 1 at the last),
    /// derivatives with respect to `t`.
    fn eval_t(&self, t: f64, out: &mut PathPoint) {
        let segments = self.knots - 1;
        let h = 1.0 / segments as f64;
        // Segment index, clamped so that outside [0, 1] the end cubic continues.
        let raw = (t / h).floor();
        let i = if raw.is_nan() || raw < 0.0 {
            0
        } else if raw as usize >= segments {
            segments - 1
        } else {
            raw as usize
        };
        let t0 = i as f64 * h;
        let a = (t0 + h - t) / h; // weight of knot i
        let b = (t - t0) / h; // weight of knot i + 1
        let d = self.dim;
        for k in 0..d {
            let p0 = self.points[i * d + k];
            let p1 = self.points[(i + 1) * d + k];
            let m0 = self.second[i * d + k];
            let m1 = self.second[(i + 1) * d + k];
            out.x[k] =
                a * p0 + b * p1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
            out.dx[k] =
                (p1 - p0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
            out.ddx[k] = a * m0 + b * m1;
        }
    }
}

impl Path {
    /// A path of the given shape over `[s0, sf]`.
    pub fn new(shape: Shape, s0: f64, sf: f64) -> Result<Self, PathError> {
        check_finite("s0", s0)?;
        check_finite("sf", sf)?;
        if sf <= s0 {
            return Err(PathError::BadRange { s0, sf });
        }
        let dim = match &shape {
            Shape::Line(l) => {
                if l.start.len() != l.end.len() {
                    return Err(PathError::DimensionMismatch {
                        expected: l.start.len(),
                        got: l.end.len(),
                        index: 1,
                    });
                }
                for &v in l.start.iter().chain(&l.end) {
                    check_finite("line point", v)?;
                }
                l.start.len()
            }
            Shape::Arc(a) => {
                for (name, v) in [
                    ("arc centre x", a.centre[0]),
                    ("arc centre y", a.centre[1]),
                    ("arc radius", a.radius),
                    ("arc theta0", a.theta0),
                    ("arc sweep", a.sweep),
                    ("arc phi0", a.phi0),
                    ("arc dphi", a.dphi),
                ] {
                    check_finite(name, v)?;
                }
                3
            }
            Shape::Spline(s) => s.dim(),
        };
        if dim == 0 || dim > MAX_PATH_DIM {
            return Err(PathError::BadDimension { dim });
        }
        Ok(Self { shape, s0, sf, dim })
    }

    /// The paper's straight line, equation (13), `s in [0, 1]`.
    pub fn paper_line() -> Self {
        Self {
            shape: Shape::Line(Line {
                start: vec![0.0, 1.02, 0.0],
                end: vec![0.3, 0.32, std::f64::consts::FRAC_PI_6],
            }),
            s0: 0.0,
            sf: 1.0,
            dim: 3,
        }
    }

    /// The paper's circle, equation (14), `s in [0, 1]`.
    pub fn paper_circle() -> Self {
        Self {
            shape: Shape::Arc(Arc {
                centre: [0.0, 0.62],
                radius: 0.2,
                theta0: 2.0 * std::f64::consts::FRAC_PI_3,
                sweep: std::f64::consts::PI,
                phi0: 0.0,
                dphi: 0.5,
            }),
            s0: 0.0,
            sf: 1.0,
            dim: 3,
        }
    }

    /// Start of the parameter range.
    pub fn s0(&self) -> f64 {
        self.s0
    }

    /// End of the parameter range.
    pub fn sf(&self) -> f64 {
        self.sf
    }

    /// Number of coordinates of `f`.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The shape.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// Evaluate `f(s)`, `f'(s)`, `f''(s)` into `out` (any finite `s`, also outside the range).
    pub fn eval(&self, s: f64, out: &mut PathPoint) {
        out.dim = self.dim;
        let span = self.sf - self.s0;
        let t = (s - self.s0) / span;
        match &self.shape {
            Shape::Line(l) => {
                for k in 0..self.dim {
                    let delta = l.end[k] - l.start[k];
                    out.x[k] = l.start[k] + t * delta;
                    out.dx[k] = delta / span;
                    out.ddx[k] = 0.0;
                }
            }
            Shape::Arc(a) => {
                let w = a.sweep / span;
                let th = a.theta0 + a.sweep * t;
                let (sn, cs) = th.sin_cos();
                out.x[0] = a.centre[0] + a.radius * cs;
                out.x[1] = a.centre[1] + a.radius * sn;
                out.x[2] = a.phi0 + a.dphi * t;
                out.dx[0] = -a.radius * sn * w;
                out.dx[1] = a.radius * cs * w;
                out.dx[2] = a.dphi / span;
                out.ddx[0] = -a.radius * cs * w * w;
                out.ddx[1] = -a.radius * sn * w * w;
                out.ddx[2] = 0.0;
            }
            Shape::Spline(sp) => {
                sp.eval_t(t, out);
                for k in 0..self.dim {
                    out.dx[k] /= span;
                    out.ddx[k] /= span * span;
                }
            }
        }
    }

    /// Convenience: evaluate into a fresh point (allocation-free, returns by value).
    pub fn at(&self, s: f64) -> PathPoint {
        let mut p = PathPoint::zeros(self.dim);
        self.eval(s, &mut p);
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(path: &Path) {
        let h = 1e-5;
        // 37 samples: none falls on a spline knot, where f''' jumps and a central difference of
        // f' has a first-order error (the knots' C2 continuity is checked separately).
        for i in 0..=37 {
            // Include points beyond the end: a trial may overshoot.
            let s = path.s0() - 0.05 + (path.sf() - path.s0() + 0.1) * i as f64 / 37.0;
            let p = path.at(s);
            let pp = path.at(s + h);
            let pm = path.at(s - h);
            for k in 0..path.dim() {
                let d1 = (pp.x[k] - pm.x[k]) / (2.0 * h);
                let d2 = (pp.dx[k] - pm.dx[k]) / (2.0 * h);
                let scale1 = 1.0 + p.dx[k].abs();
                let scale2 = 1.0 + p.ddx[k].abs();
                assert!(
                    (d1 - p.dx[k]).abs() < 1e-7 * scale1,
                    "f' at s={s} k={k}: fd {d1} vs {}",
                    p.dx[k]
                );
                assert!(
                    (d2 - p.ddx[k]).abs() < 1e-6 * scale2,
                    "f'' at s={s} k={k}: fd {d2} vs {}",
                    p.ddx[k]
                );
            }
        }
    }

    #[test]
    fn paper_line_matches_equation_13() {
        let p = Path::paper_line();
        let a = p.at(0.5);
        assert!((a.x[0] - 0.15).abs() < 1e-15);
        assert!((a.x[1] - (1.02 - 0.35)).abs() < 1e-15);
        assert!((a.x[2] - std::f64::consts::PI / 12.0).abs() < 1e-15);
        fd_check(&p);
    }

    #[test]
    fn paper_circle_matches_equation_14() {
        let p = Path::paper_circle();
        let s: f64 = 0.3;
        let a = p.at(s);
        let th = std::f64::consts::PI * s + 2.0 * std::f64::consts::PI / 3.0;
        assert!((a.x[0] - 0.2 * th.cos()).abs() < 1e-15);
        assert!((a.x[1] - (0.2 * th.sin() + 0.62)).abs() < 1e-15);
        assert!((a.x[2] - 0.5 * s).abs() < 1e-15);
        fd_check(&p);
    }

    #[test]
    fn spline_interpolates_and_has_consistent_derivatives() {
        let wps = vec![
            vec![0.0, 1.0],
            vec![0.3, 0.5],
            vec![0.1, -0.2],
            vec![0.6, 0.4],
            vec![1.0, 1.0],
        ];
        let sp = Spline::new(&wps).expect("valid spline");
        let path = Path::new(Shape::Spline(sp), 0.0, 2.0).expect("valid path");
        for (i, w) in wps.iter().enumerate() {
            let p = path.at(2.0 * i as f64 / 4.0);
            for k in 0..2 {
                assert!((p.x[k] - w[k]).abs() < 1e-12, "knot {i} coord {k}");
            }
        }
        // Natural end conditions.
        assert!(path.at(0.0).ddx[0].abs() < 1e-9);
        assert!(path.at(2.0).ddx[1].abs() < 1e-9);
        fd_check(&path);
        // C2 at interior knots: left and right limits agree.
        for i in 1..4 {
            let s = 2.0 * i as f64 / 4.0;
            let l = path.at(s - 1e-9);
            let r = path.at(s + 1e-9);
            assert!((l.ddx[0] - r.ddx[0]).abs() < 1e-5);
        }
    }

    #[test]
    fn bad_paths_are_named_errors() {
        assert_eq!(
            Spline::new(&[vec![1.0]]).err(),
            Some(PathError::TooFewWaypoints { got: 1 })
        );
        assert!(matches!(
            Spline::new(&[vec![1.0, 2.0], vec![1.0]]),
            Err(PathError::DimensionMismatch {
                expected: 2,
                got: 1,
                index: 1
            })
        ));
        let line = Shape::Line(Line {
            start: vec![0.0],
            end: vec![1.0],
        });
        assert!(matches!(
            Path::new(line.clone(), 1.0, 1.0),
            Err(PathError::BadRange { .. })
        ));
        let nan = Shape::Line(Line {
            start: vec![f64::NAN],
            end: vec![1.0],
        });
        assert!(matches!(
            Path::new(nan, 0.0, 1.0),
            Err(PathError::NotFinite { .. })
        ));
    }
}
