//! The canonical constraint rows `a_k u + b_k x <= g_k` at one `s` (`u = sddot`, `x = sdot^2`)
//! and what follows from them alone: the `sddot` bounds at a speed and the admissible range of
//! `sdot^2` (the MVC). Fixed-size arrays; nothing here allocates or imports the crate.

/// Largest number of rows of one path point (`2 * C(8, 2)` zonotope facets, or `2 m` box rows).
pub const MAX_POINT_ROWS: usize = 56;

/// Capacity of a [`Rows`] set: the rows of two adjacent grid points plus a few bounds (what a
/// reachability stage combines).
pub const MAX_ROWS: usize = 2 * MAX_POINT_ROWS + 8;

/// Constraint rows at one `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rows {
    /// Number of used rows.
    pub count: usize,
    /// Coefficient of `u = sddot`.
    pub a: [f64; MAX_ROWS],
    /// Coefficient of `x = sdot^2`.
    pub b: [f64; MAX_ROWS],
    /// Right-hand side.
    pub g: [f64; MAX_ROWS],
}

impl Default for Rows {
    fn default() -> Self {
        Self {
            count: 0,
            a: [0.0; MAX_ROWS],
            b: [0.0; MAX_ROWS],
            g: [0.0; MAX_ROWS],
        }
    }
}

/// Admissible `sddot` interval at `(s, sdot)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelBounds {
    /// Smallest admissible `sddot`.
    pub lo: f64,
    /// Largest admissible `sddot`.
    pub hi: f64,
}

impl AccelBounds {
    /// Some `sddot` is admissible.
    pub fn feasible(&self) -> bool {
        self.lo <= self.hi
    }
}

/// The interval `[x_lo, x_hi]` of admissible `x = sdot^2` at one `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityRange {
    /// Smallest admissible `sdot^2` (0 when the robot can hold still at `s`).
    pub x_lo: f64,
    /// Largest admissible `sdot^2` (may be infinite).
    pub x_hi: f64,
}

impl VelocityRange {
    /// Non-empty.
    pub fn feasible(&self) -> bool {
        self.x_lo <= self.x_hi
    }

    /// `MVC(s) = sqrt(x_hi)` (0 when empty).
    pub fn mvc(&self) -> f64 {
        if self.feasible() {
            self.x_hi.max(0.0).sqrt()
        } else {
            0.0
        }
    }
}

impl Rows {
    /// Append one row `a u + b x <= g`; returns `false` (and appends nothing) when full.
    pub fn push(&mut self, a: f64, b: f64, g: f64) -> bool {
        if self.count >= MAX_ROWS {
            return false;
        }
        let k = self.count;
        self.a[k] = a;
        self.b[k] = b;
        self.g[k] = g;
        self.count += 1;
        true
    }

    /// `sddot` bounds at `x = sdot^2`. Rows with `a = 0` only restrict `x`; if one is
    /// violated the interval is returned empty (`lo > hi`).
    pub fn accel_bounds(&self, x: f64) -> AccelBounds {
        let n = self.count;
        accel_bounds_of(&self.a[..n], &self.b[..n], &self.g[..n], x)
    }

    /// Range of admissible `x = sdot^2`: the projection of the polygon `{(u, x) : rows}` on
    /// `x`, exactly, from every pair of an upper row (`a_j > 0`) and a lower row (`a_k < 0`):
    /// `(g_k - b_k x) / a_k <= (g_j - b_j x) / a_j`, i.e. `alpha - beta x >= 0` with
    /// `alpha = g_j |a_k| + g_k a_j`, `beta = b_j |a_k| + b_k a_j`.
    pub fn velocity_range(&self) -> VelocityRange {
        let mut x_lo: f64 = 0.0;
        let mut x_hi = f64::INFINITY;
        let mut half_line = |alpha: f64, beta: f64| {
            if beta > 0.0 {
                x_hi = x_hi.min(alpha / beta);
            } else if beta < 0.0 {
                x_lo = x_lo.max(alpha / beta);
            } else if alpha < 0.0 {
                x_lo = f64::INFINITY;
            }
        };
        for j in 0..self.count {
            let (aj, bj, gj) = (self.a[j], self.b[j], self.g[j]);
            if aj == 0.0 {
                half_line(gj, bj);
                continue;
            }
            if aj < 0.0 {
                continue;
            }
            for k in 0..self.count {
                let (ak, bk, gk) = (self.a[k], self.b[k], self.g[k]);
                if ak >= 0.0 {
                    continue;
                }
                half_line(gj * -ak + gk * aj, bj * -ak + bk * aj);
            }
        }
        VelocityRange { x_lo, x_hi }
    }
}

/// [`Rows::accel_bounds`] of rows stored elsewhere (`a[k] u + b[k] x <= g[k]`, the three slices
/// of one length): the same arithmetic, so the same bits.
///
/// A violated row with `a = 0` (a joint velocity limit: no `sddot` helps) makes the interval
/// empty with the other rows' bounds swapped, `lo = hi_other > hi = lo_other`, so that
/// `min(lo, hi)` is the hardest braking they admit (infinite bounds when they admit none).
pub fn accel_bounds_of(a: &[f64], b: &[f64], g: &[f64], x: f64) -> AccelBounds {
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    let mut violated = false;
    for ((&a, &b), &g) in a.iter().zip(b).zip(g) {
        let r = g - b * x;
        if a > 0.0 {
            hi = hi.min(r / a);
        } else if a < 0.0 {
            lo = lo.max(r / a);
        } else if r < 0.0 {
            violated = true;
        }
    }
    if violated {
        return if lo < hi && lo.is_finite() && hi.is_finite() {
            AccelBounds { lo: hi, hi: lo }
        } else if lo.is_finite() && hi.is_finite() {
            AccelBounds {
                lo,
                hi: hi.min(lo.next_down()),
            }
        } else {
            AccelBounds {
                lo: f64::INFINITY,
                hi: f64::NEG_INFINITY,
            }
        };
    }
    AccelBounds { lo, hi }
}
