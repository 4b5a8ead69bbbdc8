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
    /// `x`, exactly. Its upper end is the smallest root over all pairs of an upper row
    /// (`a_j > 0`) and a lower row (`a_k < 0`) of [`Rows::velocity_range_pairwise`]; this
    /// finds that pair by Newton's method on `f(x) = min_j U_j(x) - max_k L_k(x)` (the gap
    /// between the tightest upper and lower `u` bounds, concave and piecewise linear): from
    /// the root of one pair (every pair's gap line lies above `f`, so its root is at or right
    /// of `f`'s), each step, from the pair active at the current `x`, moves left to that
    /// pair's root until it stops moving: a few `O(rows)` passes instead of `O(rows^2)`. The root is computed from the final pair
    /// with the pairwise formula, so it is the same number as the pairwise scan's but where
    /// several pairs meet at the root (then it may differ in the last bit). Where the fast
    /// path does not apply (the robot cannot hold still at `x = 0`, no pair closes to the
    /// right, anything not finite, more than [`NEWTON_STEPS`] steps), it falls back to the
    /// pairwise scan.
    pub fn velocity_range(&self) -> VelocityRange {
        self.velocity_range_newton()
            .unwrap_or_else(|| self.velocity_range_pairwise())
    }

    /// [`Rows::velocity_range`] with Newton's method started from the pair active at `hint`
    /// (where that pair closes to the right: its root is at or right of the range's upper
    /// end, as every pair's is), e.g. a neighbouring grid point's upper end: then one step
    /// usually confirms it. The same root, so the same number, but where several pairs meet
    /// at the root (then it may differ in the last bit).
    pub fn velocity_range_near(&self, hint: f64) -> VelocityRange {
        self.newton_from(Some(hint))
            .unwrap_or_else(|| self.velocity_range_pairwise())
    }

    /// The fast path of [`Rows::velocity_range`]; `None` where it does not apply.
    pub fn velocity_range_newton(&self) -> Option<VelocityRange> {
        self.newton_from(None)
    }

    /// [`Rows::velocity_range_newton`], started from the pair active at `hint` if given.
    fn newton_from(&self, hint: Option<f64>) -> Option<VelocityRange> {
        let n = self.count;
        let (a, b, g) = (&self.a[..n], &self.b[..n], &self.g[..n]);
        // Rows with a = 0 bound x alone, exactly as in the pairwise scan: `(x_lo, x_hi)` from
        // them, found in the first pass (at x = 0).
        let mut x_only = (0.0_f64, f64::INFINITY);
        // At 0 and at the hint in one pass over the rows where there is a hint (the same
        // choices as two passes); the rows on x alone with them.
        let h = hint.filter(|h| h.is_finite() && *h > 0.0);
        let (at_0, at_hint) = match h {
            Some(h) => {
                let [p0, ph] = active_rows([0.0, h], a, b, g, Some(&mut x_only));
                (p0, Some(ph))
            }
            None => (active_rows([0.0], a, b, g, Some(&mut x_only))[0], None),
        };
        let pair_at_0 = at_0?;
        let (x_lo, x_hi) = x_only;
        let (Some(j), Some(k)) = pair_at_0 else {
            return Some(VelocityRange { x_lo, x_hi });
        };
        let (alpha, beta) = pair_line(a, b, g, j, k);
        // The robot must be able to hold still: x = 0 inside every pair (the active one is
        // the tightest), so no pair raises the lower end.
        if alpha.is_nan() || alpha < 0.0 {
            return None;
        }
        let (alpha, beta) = start_line(a, b, g, at_hint, (alpha, beta))?;
        if beta.is_nan() || beta <= 0.0 {
            return None;
        }
        let x = newton_root(a, b, g, alpha / beta)?;
        Some(VelocityRange {
            x_lo,
            x_hi: x_hi.min(x),
        })
    }

    /// [`Rows::velocity_range`] by the plain scan over every pair of an upper row
    /// (`a_j > 0`) and a lower row (`a_k < 0`):
    /// `(g_k - b_k x) / a_k <= (g_j - b_j x) / a_j`, i.e. `alpha - beta x >= 0` with
    /// `alpha = g_j |a_k| + g_k a_j`, `beta = b_j |a_k| + b_k a_j`. `O(rows^2)`.
    pub fn velocity_range_pairwise(&self) -> VelocityRange {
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

/// The tightest upper and lower rows at an `x` ([`active_rows`]): their indices, `None` for a
/// side without rows.
type ActivePair = (Option<usize>, Option<usize>);

/// The half-line `alpha - beta x >= 0` of the pair of upper row `j` and lower row `k`, as
/// `(alpha, beta)`, as in the pairwise scan.
#[inline(always)]
fn pair_line(a: &[f64], b: &[f64], g: &[f64], j: usize, k: usize) -> (f64, f64) {
    (g[j] * -a[k] + g[k] * a[j], b[j] * -a[k] + b[k] * a[j])
}

/// The line of the pair Newton's method starts from, given the line `at_0` of the pair active
/// at 0 and the pair active at the hint: `None` where the hint's bounds are NaN or a side has
/// no rows.
fn start_line(
    a: &[f64],
    b: &[f64],
    g: &[f64],
    at_hint: Option<Option<ActivePair>>,
    at_0: (f64, f64),
) -> Option<(f64, f64)> {
    let (alpha, beta) = at_0;
    // Every pair's gap line lies above f, so the root of any pair that closes to the right
    // is at or right of f's: start from the pair active at 0, or where that one opens to
    // the right, from the pair active as x grows without bound (the upper row of largest
    // b / a, the lower row of smallest b / a).
    // From the hint's pair where it closes to the right.
    let hinted = match at_hint {
        Some(pair) => match pair? {
            (Some(j), Some(k)) => Some(pair_line(a, b, g, j, k)).filter(|&(_, beta)| beta > 0.0),
            _ => None,
        },
        None => None,
    };
    if let Some(pair) = hinted {
        Some(pair)
    } else if beta > 0.0 {
        Some((alpha, beta))
    } else {
        let (j, k) = pair_at_infinity(a, b, g)?;
        Some(pair_line(a, b, g, j, k))
    }
}

/// The pair active as `x` grows without bound: the upper row of largest `b / a` and the lower
/// row of smallest `b / a`; `None` where a side has no rows.
fn pair_at_infinity(a: &[f64], b: &[f64], g: &[f64]) -> Option<(usize, usize)> {
    // Largest `b / a` of an upper row (the smallest `g / a` among equals), smallest of
    // a lower one (the largest `g / a`), compared without dividing as in `active_rows`: `(b_k,
    // g_k, |a_k|)` of the best row of each side so far.
    let (mut up, mut lo) = (
        None::<(usize, f64, f64, f64)>,
        None::<(usize, f64, f64, f64)>,
    );
    for k in 0..a.len() {
        let (ak, bk, gk) = (a[k], b[k], g[k]);
        if ak > 0.0 {
            let better = up.is_none_or(|(_, bu, gu, au)| {
                let (l, r) = (bk * au, bu * ak);
                l > r || (l == r && gk * au < gu * ak)
            });
            if better {
                up = Some((k, bk, gk, ak));
            }
        } else if ak < 0.0 {
            let better = lo.is_none_or(|(_, bl, gl, al)| {
                let (l, r) = (bk * al, bl * -ak);
                l > r || (l == r && gk * al < gl * -ak)
            });
            if better {
                lo = Some((k, bk, gk, -ak));
            }
        }
    }
    Some((up?.0, lo?.0))
}

/// Newton's method on the gap between the tightest upper and lower rows, from `x` (at or
/// right of its root): each step moves to the root of the pair active at `x` until it stops
/// moving. The root, or `None` where anything is not finite or it takes more than
/// [`NEWTON_STEPS`] steps.
fn newton_root(a: &[f64], b: &[f64], g: &[f64], x: f64) -> Option<f64> {
    let mut x = x;
    for _ in 0..NEWTON_STEPS {
        if !x.is_finite() {
            return None;
        }
        let (Some(j), Some(k)) = active_rows([x], a, b, g, None)[0]? else {
            return None;
        };
        let (alpha, beta) = pair_line(a, b, g, j, k);
        if beta.is_nan() || beta <= 0.0 {
            return None;
        }
        let next = alpha / beta;
        if next.is_nan() {
            return None;
        }
        if next >= x {
            return Some(x);
        }
        x = next;
    }
    None
}

/// The tightest upper and lower rows at each of `xs` (one pass over the rows for all of
/// them): argmin `(g - b x) / a` over `a > 0`, argmax over `a < 0` (`None` for a side without
/// rows: no pairs at all), `None` at an `x` where the first row of a side has a NaN bound
/// (nothing replaces a NaN there: the fast path does not apply). With `x_only`, the range
/// `(x_lo, x_hi)` the rows with `a = 0` allow, exactly as the pairwise scan has it.
///
/// Without a division per row: for an upper row (`a > 0`) `(g_k - b_k x) / a_k < (g_j - b_j
/// x) / a_j` is `(g_k - b_k x) a_j < (g_j - b_j x) a_k`, for a lower one (`a < 0`) `>` of the
/// quotients is `<` of the same products with `|a|` for `a`. The two forms can rank two rows
/// differently only where their bounds at `x` agree to the last bits; the root is computed
/// from the chosen pair either way.
#[inline(always)]
fn active_rows<const M: usize>(
    xs: [f64; M],
    a: &[f64],
    b: &[f64],
    g: &[f64],
    mut x_only: Option<&mut (f64, f64)>,
) -> [Option<(Option<usize>, Option<usize>)>; M] {
    // (index, g - b x, |a|) of the tightest row of each side so far, at each x.
    let mut up = [None::<(usize, f64, f64)>; M];
    let mut lo = [None::<(usize, f64, f64)>; M];
    for k in 0..a.len() {
        let ak = a[k];
        if ak > 0.0 {
            for p in 0..M {
                let r = g[k] - b[k] * xs[p];
                if up[p].is_none_or(|(_, ru, au)| r * au < ru * ak) {
                    up[p] = Some((k, r, ak));
                }
            }
        } else if ak < 0.0 {
            for p in 0..M {
                let r = g[k] - b[k] * xs[p];
                if lo[p].is_none_or(|(_, rl, al)| r * al < rl * -ak) {
                    lo[p] = Some((k, r, -ak));
                }
            }
        } else if ak == 0.0
            && let Some((x_lo, x_hi)) = x_only.as_deref_mut()
        {
            let (bk, gk) = (b[k], g[k]);
            if bk > 0.0 {
                *x_hi = x_hi.min(gk / bk);
            } else if bk < 0.0 {
                *x_lo = x_lo.max(gk / bk);
            } else if gk < 0.0 {
                *x_lo = f64::INFINITY;
            }
        }
    }
    std::array::from_fn(|p| {
        for (_, r, m) in up[p].iter().chain(&lo[p]) {
            if (r / m).is_nan() {
                return None;
            }
        }
        Some((up[p].map(|u| u.0), lo[p].map(|l| l.0)))
    })
}

/// Most Newton steps of [`Rows::velocity_range`] before it falls back to the pairwise scan
/// (each step makes a different pair active; a handful suffice on the robots here).
pub const NEWTON_STEPS: usize = 32;

/// [`Rows::accel_bounds`] of rows stored elsewhere (`a[k] u + b[k] x <= g[k]`, the three slices
/// of one length): the same arithmetic, so the same bits.
///
/// A violated row with `a = 0` (a joint velocity limit: no `sddot` helps) makes the interval
/// empty with the other rows' bounds swapped, `lo = hi_other > hi = lo_other`, so that
/// `min(lo, hi)` is the hardest braking they admit (infinite bounds when they admit none).
pub fn accel_bounds_of(a: &[f64], b: &[f64], g: &[f64], x: f64) -> AccelBounds {
    let n = a.len().min(b.len()).min(g.len());
    let (a, b, g) = (&a[..n], &b[..n], &g[..n]);
    // Four rows at a time where the CPU has AVX, two with SSE2 (every x86-64 CPU has it):
    // the divisions and the selections as vector instructions, not a division and a branch
    // per row (the compiler does not vectorize the scalar loop: it has a `divsd` a row).
    // Each lane keeps the least upper and the greatest lower bound of its rows; a minimum
    // (maximum) does not depend on the order of its terms, so the lanes' together are the
    // rows' one by one: the same bits as the scalar loop (`tests::accel_bounds_of_scalar`,
    // kept as the reference; only a tie between +0 and -0 could keep the other zero), which
    // the rows left over (and other CPUs) run.
    #[cfg(target_arch = "x86_64")]
    let head = if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (just detected), the one feature `lanes::quads` needs.
        unsafe { lanes::quads(a, b, g, x) }
    } else {
        // SAFETY: SSE2, the one feature `lanes::pairs` needs, is part of x86-64 (every
        // x86-64 CPU has it; Rust's x86-64 targets enable it).
        unsafe { lanes::pairs(a, b, g, x) }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let head = NO_ROWS;
    bounds_after(head, a, b, g, x)
}

/// The lower bound, upper bound and violation of no rows, and their count: the start of
/// [`bounds_after`] that takes every row one by one (on x86-64 only the tests' reference
/// starts there).
#[cfg(any(test, not(target_arch = "x86_64")))]
const NO_ROWS: (f64, f64, bool, usize) = (f64::NEG_INFINITY, f64::INFINITY, false, 0);

/// The bounds of the rows after the first `done` (one by one), joined to those rows' lower
/// bound, upper bound and violation (`head`). From [`NO_ROWS`], the scalar loop.
fn bounds_after(
    head: (f64, f64, bool, usize),
    a: &[f64],
    b: &[f64],
    g: &[f64],
    x: f64,
) -> AccelBounds {
    let (mut lo, mut hi, mut violated, done) = head;
    for ((&a, &b), &g) in a[done..].iter().zip(&b[done..]).zip(&g[done..]) {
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

/// [`accel_bounds_of`]'s rows four at a time with AVX ([`quads`]), two at a time with SSE2
/// (part of x86-64: always there; [`pairs`]).
#[cfg(target_arch = "x86_64")]
mod lanes {
    use core::arch::x86_64::{
        __m128d, _CMP_GT_OQ, _CMP_LT_OQ, _mm_and_pd, _mm_andnot_pd, _mm_cmpgt_pd, _mm_cmplt_pd,
        _mm_div_pd, _mm_movemask_pd, _mm_mul_pd, _mm_or_pd, _mm_set_pd, _mm_set1_pd,
        _mm_setzero_pd, _mm_storeu_pd, _mm_sub_pd, _mm256_and_pd, _mm256_andnot_pd,
        _mm256_blendv_pd, _mm256_cmp_pd, _mm256_div_pd, _mm256_movemask_pd, _mm256_mul_pd,
        _mm256_or_pd, _mm256_set_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
        _mm256_sub_pd,
    };

    /// The lower and upper bounds and the violation of the rows `..done` (a multiple of
    /// four), and `done`: [`pairs`] with four lanes.
    #[target_feature(enable = "avx")]
    pub(super) fn quads(a: &[f64], b: &[f64], g: &[f64], x: f64) -> (f64, f64, bool, usize) {
        let quads = a.len() / 4;
        let xs = _mm256_set1_pd(x);
        let zero = _mm256_setzero_pd();
        let mut lo = _mm256_set1_pd(f64::NEG_INFINITY);
        let mut hi = _mm256_set1_pd(f64::INFINITY);
        let mut violated = 0;
        for k in 0..quads {
            let i = 4 * k;
            let av = _mm256_set_pd(a[i + 3], a[i + 2], a[i + 1], a[i]);
            let bv = _mm256_set_pd(b[i + 3], b[i + 2], b[i + 1], b[i]);
            let gv = _mm256_set_pd(g[i + 3], g[i + 2], g[i + 1], g[i]);
            let r = _mm256_sub_pd(gv, _mm256_mul_pd(bv, xs));
            let q = _mm256_div_pd(r, av);
            let up = _mm256_cmp_pd::<_CMP_GT_OQ>(av, zero);
            let down = _mm256_cmp_pd::<_CMP_LT_OQ>(av, zero);
            // As in `pairs`: ordered comparisons, false for a NaN `q`.
            let tighter_hi = _mm256_and_pd(up, _mm256_cmp_pd::<_CMP_LT_OQ>(q, hi));
            hi = _mm256_blendv_pd(hi, q, tighter_hi);
            let tighter_lo = _mm256_and_pd(down, _mm256_cmp_pd::<_CMP_GT_OQ>(q, lo));
            lo = _mm256_blendv_pd(lo, q, tighter_lo);
            let flat =
                _mm256_andnot_pd(_mm256_or_pd(up, down), _mm256_cmp_pd::<_CMP_LT_OQ>(r, zero));
            violated |= _mm256_movemask_pd(flat);
        }
        let (mut l, mut h) = ([0.0; 4], [0.0; 4]);
        // SAFETY: each pointer is to a local array of four f64, what `_mm256_storeu_pd`
        // writes (unaligned stores are allowed).
        unsafe {
            _mm256_storeu_pd(l.as_mut_ptr(), lo);
            _mm256_storeu_pd(h.as_mut_ptr(), hi);
        }
        let lo = l.into_iter().fold(f64::NEG_INFINITY, f64::max);
        let hi = h.into_iter().fold(f64::INFINITY, f64::min);
        (lo, hi, violated != 0, 4 * quads)
    }

    /// `where_ ? new : old`, lane by lane.
    #[target_feature(enable = "sse2")]
    fn select(where_: __m128d, new: __m128d, old: __m128d) -> __m128d {
        _mm_or_pd(_mm_and_pd(where_, new), _mm_andnot_pd(where_, old))
    }

    /// The lower and upper bounds and the violation of the rows `..done` (an even count),
    /// and `done`.
    #[target_feature(enable = "sse2")]
    pub(super) fn pairs(a: &[f64], b: &[f64], g: &[f64], x: f64) -> (f64, f64, bool, usize) {
        let pairs = a.len() / 2;
        let xs = _mm_set1_pd(x);
        let zero = _mm_setzero_pd();
        let mut lo = _mm_set1_pd(f64::NEG_INFINITY);
        let mut hi = _mm_set1_pd(f64::INFINITY);
        let mut violated = 0;
        for k in 0..pairs {
            let i = 2 * k;
            let av = _mm_set_pd(a[i + 1], a[i]);
            let r = _mm_sub_pd(
                _mm_set_pd(g[i + 1], g[i]),
                _mm_mul_pd(_mm_set_pd(b[i + 1], b[i]), xs),
            );
            let q = _mm_div_pd(r, av);
            let up = _mm_cmpgt_pd(av, zero);
            let down = _mm_cmplt_pd(av, zero);
            // `min(hi, q)` where the row bounds from above: `q < hi` is false for a NaN `q`,
            // which leaves `hi` (as `f64::min` does).
            hi = select(_mm_and_pd(up, _mm_cmplt_pd(q, hi)), q, hi);
            lo = select(_mm_and_pd(down, _mm_cmpgt_pd(q, lo)), q, lo);
            let flat = _mm_andnot_pd(_mm_or_pd(up, down), _mm_cmplt_pd(r, zero));
            violated |= _mm_movemask_pd(flat);
        }
        let (mut l, mut h) = ([0.0; 2], [0.0; 2]);
        // SAFETY: each pointer is to a local array of two f64, what `_mm_storeu_pd` writes
        // (unaligned stores are allowed).
        unsafe {
            _mm_storeu_pd(l.as_mut_ptr(), lo);
            _mm_storeu_pd(h.as_mut_ptr(), hi);
        }
        (l[0].max(l[1]), h[0].min(h[1]), violated != 0, 2 * pairs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (no dependency on a random crate's stream).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// The scalar loop (every row one by one, a branch per row): what `accel_bounds_of` was
    /// before its lanes, the reference they are held to.
    fn accel_bounds_of_scalar(a: &[f64], b: &[f64], g: &[f64], x: f64) -> AccelBounds {
        bounds_after(NO_ROWS, a, b, g, x)
    }

    /// Rows like a torque box's: pairs `c u + d x + e <= tau_max`, `-(c u + d x + e) <=
    /// -tau_min`, sometimes a row on `x` alone, sometimes a point where the robot cannot hold
    /// still or no motion exists.
    fn random_rows(r: &mut Lcg) -> Rows {
        let mut rows = Rows::default();
        let pairs = 1 + (r.next() * 28.0) as usize;
        for _ in 0..pairs {
            let c = r.range(-3.0, 3.0);
            let d = r.range(-2.0, 2.0);
            let e = r.range(-1.0, 1.0) * if r.next() < 0.05 { 20.0 } else { 1.0 };
            let hi = r.range(0.5, 5.0);
            let lo = -r.range(0.5, 5.0);
            rows.push(c, d, hi - e);
            rows.push(-c, -d, e - lo);
        }
        if r.next() < 0.2 {
            rows.push(0.0, r.range(0.1, 2.0), r.range(0.0, 10.0));
        }
        if r.next() < 0.1 {
            rows.push(0.0, -1.0, -r.range(0.0, 1.0));
        }
        rows
    }

    /// The lanes (four and two) give the scalar loop's bits, over 20,000 random row sets of
    /// every length (the lanes' remainder too), each at speeds below, inside and beyond its
    /// range, with rows on `x` alone (violated or not) and empty intervals among them.
    #[test]
    fn accel_bounds_lanes_are_the_scalar_loop() {
        let mut r = Lcg(11);
        let (mut empty, mut violated) = (0, 0);
        let cases = 20_000;
        for case in 0..cases {
            let mut rows = random_rows(&mut r);
            // Every length from 1 up: cut the set short (keeping its rows on `x` alone).
            let keep = 1 + case % rows.count;
            rows.count = keep;
            if r.next() < 0.1 {
                rows.push(0.0, r.range(-1.0, 1.0), r.range(-1.0, 1.0));
            }
            let n = rows.count;
            let scale = r.range(0.0, 4.0);
            for x in [0.0, scale * 0.01, scale, scale * 10.0, 1e6 * scale] {
                let lanes = accel_bounds_of(&rows.a[..n], &rows.b[..n], &rows.g[..n], x);
                let scalar = accel_bounds_of_scalar(&rows.a[..n], &rows.b[..n], &rows.g[..n], x);
                assert_eq!(
                    (lanes.lo.to_bits(), lanes.hi.to_bits()),
                    (scalar.lo.to_bits(), scalar.hi.to_bits()),
                    "x {x}: lanes {lanes:?}, scalar {scalar:?}: {rows:?}"
                );
                // The two-lane path too, where the four-lane one ran above.
                #[cfg(target_arch = "x86_64")]
                {
                    let (a, b, g) = (&rows.a[..n], &rows.b[..n], &rows.g[..n]);
                    // SAFETY: SSE2 is part of x86-64.
                    let pairs = bounds_after(unsafe { lanes::pairs(a, b, g, x) }, a, b, g, x);
                    assert_eq!(
                        (pairs.lo.to_bits(), pairs.hi.to_bits()),
                        (scalar.lo.to_bits(), scalar.hi.to_bits()),
                        "x {x}: pairs {pairs:?}, scalar {scalar:?}: {rows:?}"
                    );
                }
                empty += usize::from(lanes.lo > lanes.hi);
                violated += usize::from(
                    (0..n).any(|k| rows.a[k] == 0.0 && rows.g[k] - rows.b[k] * x < 0.0),
                );
            }
        }
        eprintln!(
            "accel bounds: {cases} row sets at 5 speeds each, {empty} empty intervals, \
             {violated} with a row on x alone violated: the same bits"
        );
        assert!(
            empty > 1000 && violated > 1000,
            "{empty} empty, {violated} violated"
        );
    }

    /// Newton's result is the pairwise scan's, over 20,000 random row sets: the same
    /// feasibility, the same lower end, the same upper end (to a few ulps where several pairs
    /// meet at the root), and the fast path taken on most of them.
    #[test]
    fn newton_velocity_range_is_the_pairwise_scan() {
        let mut r = Lcg(7);
        let (mut fast, mut exact, mut worst) = (0, 0, 0.0_f64);
        let mut at_rest = 0;
        let mut hinted_exact = 0;
        let cases = 20_000;
        for _ in 0..cases {
            let rows = random_rows(&mut r);
            let p = rows.velocity_range_pairwise();
            let v = rows.velocity_range();
            assert_eq!(v.feasible(), p.feasible(), "{rows:?}");
            if let Some(nv) = rows.velocity_range_newton() {
                fast += 1;
                assert_eq!(nv, v);
            }
            // Started from a hint anywhere (below, near or above the upper end, or none):
            // the same range.
            let hint = r.range(0.0, 2.0) * if v.x_hi.is_finite() { v.x_hi } else { 10.0 };
            let hv = rows.velocity_range_near(hint);
            assert_eq!(hv.feasible(), v.feasible(), "hint {hint}: {rows:?}");
            if v.feasible() {
                assert_eq!(hv.x_lo, v.x_lo, "hint {hint}");
                let rel = (hv.x_hi - v.x_hi).abs() / v.x_hi.abs().max(1e-300);
                assert!(
                    hv.x_hi == v.x_hi || rel < 1e-14,
                    "hint {hint}: {hv:?} vs {v:?}"
                );
                hinted_exact += usize::from(hv.x_hi == v.x_hi);
            }
            if !p.feasible() {
                continue;
            }
            if p.x_lo == 0.0 {
                at_rest += 1;
            }
            assert_eq!(v.x_lo, p.x_lo);
            if v.x_hi == p.x_hi {
                exact += 1;
            } else {
                let rel = (v.x_hi - p.x_hi).abs() / p.x_hi.abs().max(1e-300);
                worst = worst.max(rel);
            }
        }
        eprintln!(
            "newton: {cases} cases, {at_rest} feasible with the robot at rest, fast path on \
             {fast}, upper end bit-identical on {exact}, worst other {worst:e}; from a hint \
             the same upper end on {hinted_exact}"
        );
        assert!(worst < 1e-14, "upper ends differ by {worst:e} relative");
        assert!(
            fast >= at_rest * 99 / 100,
            "fast path on only {fast} of the {at_rest} cases where it applies"
        );
    }
}
