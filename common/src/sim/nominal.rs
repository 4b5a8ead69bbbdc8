//! The nominal phase-plane curve of a trial on the controller's model: what the torque tracks.

use super::error::SimError;
use crate::constraints::{AccelBounds, ConstraintError, Constraints, Rows, accel_bounds_of};
use crate::learning::{Sequence, phase_target};
use crate::path::Path;

/// Steps of the nominal phase-plane plan over `[s0, sf + L/2]`.
pub const NOMINAL_STEPS: usize = 6000;

/// The bits of no `x` a plan asks bounds at (a NaN's: the plans ask at `x.max(0.0)`).
const NO_X: u64 = u64::MAX;

/// The nominal phase-plane curve of a sequence on the controller's model: `x(s) = sdot^2` on a
/// uniform grid, from rest at `s0` until it stops, with each phase's `sddot` bound at the
/// nominal state and the switches placed exactly (steps are split at switch points).
#[derive(Debug, Clone)]
pub(super) struct Nominal {
    pub(super) s0: f64,
    pub(super) h: f64,
    /// `x` at the grid points (valid up to `len`).
    pub(super) x: Vec<f64>,
    /// Number of valid grid points.
    pub(super) len: usize,
    /// `s` where the plan stops (`x = 0`).
    pub(super) s_stop: f64,
    /// The constraint rows at the grid points, computed once: every trial's plan walks the
    /// same grid, and the rows depend only on the model, the path and the limits, which are
    /// fixed for a controller's life.
    cache: RowCache,
}

/// Constraint rows at the grid points `s0 + k h`, filled in order as the plans reach them
/// (a plan walks the grid from `k = 0`), stored compactly (only each point's used rows).
#[derive(Debug, Clone, Default)]
struct RowCache {
    /// Rows of point `k` are `start[k]..start[k + 1]` of `a`, `b`, `g`.
    start: Vec<usize>,
    a: Vec<f64>,
    b: Vec<f64>,
    g: Vec<f64>,
    /// The rows failed at this point (the path out of the model's reach): the plans stop
    /// short of it with the same error each time.
    failed: Option<(usize, ConstraintError)>,
    /// The last bounds computed at each point, with the bits of the `x` they were computed
    /// at: a plan that reaches a point at the same `x` as the last one (every step before
    /// the first switch the learner moved) takes them instead of dividing its rows again.
    /// A bound is a function of the point's rows and `x` alone, so these are the same bits.
    last: Vec<(u64, AccelBounds)>,
    /// Bounds taken from `last` (the tests count them).
    #[cfg(test)]
    reused: usize,
}

impl RowCache {
    /// Points cached.
    fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// `sddot` bounds at grid point `k` (`s` is that point) and `x`, computing the rows of
    /// the points up to `k` not yet cached.
    fn accel_bounds(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        k: usize,
        s_of: impl Fn(usize) -> f64,
        x: f64,
    ) -> Result<AccelBounds, ConstraintError> {
        if let Some((at, e)) = &self.failed
            && k >= *at
        {
            return Err(e.clone());
        }
        if self.start.is_empty() {
            self.start.push(0);
        }
        while self.len() <= k {
            let i = self.len();
            if let Err(e) = cons.rows(s_of(i), rows) {
                self.failed = Some((i, e.clone()));
                return Err(e);
            }
            let n = rows.count;
            if i == 0 {
                // Every point has about as many rows as the first: no regrowth (each would
                // copy the rows so far, megabytes on the dual arm's 6001 points).
                for v in [&mut self.a, &mut self.b, &mut self.g] {
                    v.reserve(n * (NOMINAL_STEPS + 1));
                }
                self.start.reserve(NOMINAL_STEPS + 1);
                self.last.reserve(NOMINAL_STEPS + 1);
            }
            self.a.extend_from_slice(&rows.a[..n]);
            self.b.extend_from_slice(&rows.b[..n]);
            self.g.extend_from_slice(&rows.g[..n]);
            self.start.push(self.a.len());
        }
        if let Some(&(bits, b)) = self.last.get(k)
            && bits == x.to_bits()
        {
            #[cfg(test)]
            {
                self.reused += 1;
            }
            return Ok(b);
        }
        let r = self.start[k]..self.start[k + 1];
        let b = accel_bounds_of(&self.a[r.clone()], &self.b[r.clone()], &self.g[r], x);
        if self.last.len() <= k {
            // No `x` has these bits (a NaN's): every point's first bounds are computed.
            self.last.resize(k + 1, (NO_X, b));
        }
        self.last[k] = (x.to_bits(), b);
        Ok(b)
    }
}

impl Nominal {
    pub(super) fn new(path: &Path) -> Self {
        let span = 1.5 * (path.sf() - path.s0());
        Self {
            s0: path.s0(),
            h: span / NOMINAL_STEPS as f64,
            x: vec![0.0; NOMINAL_STEPS + 1],
            len: 0,
            s_stop: path.s0(),
            cache: RowCache::default(),
        }
    }

    /// Computes the constraint rows of every grid point now (they are otherwise computed as
    /// the first plans reach them): the same rows, so the same plans. Where the rows fail, the
    /// failure is kept, as it would be then.
    pub(super) fn prefill(&mut self, cons: &mut Constraints, rows: &mut Rows) {
        let (s0, h) = (self.s0, self.h);
        let _ = self
            .cache
            .accel_bounds(cons, rows, NOMINAL_STEPS, |i| s0 + i as f64 * h, 0.0);
    }

    /// `(x, u)` of the plan at `s`: `x` linear between grid points, `u = dx/ds / 2`.
    pub(super) fn at(&self, s: f64) -> Option<(f64, f64)> {
        if self.len < 2 || s >= self.s_stop {
            return None;
        }
        let f = ((s - self.s0) / self.h).max(0.0);
        let k = (f.floor() as usize).min(self.len - 2);
        let t = (f - k as f64).clamp(0.0, 1.0);
        let (x0, x1) = (self.x[k], self.x[k + 1]);
        Some((x0 + t * (x1 - x0), (x1 - x0) / (2.0 * self.h)))
    }

    /// Take a ready profile `x(s)` (linear between its points; zero beyond its end).
    pub(super) fn take_profile(&mut self, ps: &[f64], px: &[f64]) {
        let n = ps.len().min(px.len());
        if n < 2 {
            self.len = 0;
            return;
        }
        let end = ps[n - 1];
        self.s_stop = end;
        let mut j = 0;
        let mut len = 0;
        for k in 0..=NOMINAL_STEPS {
            let s = self.s0 + k as f64 * self.h;
            if s > end {
                self.x[k] = 0.0;
                len = k + 1;
                break;
            }
            while j + 2 < n && ps[j + 1] < s {
                j += 1;
            }
            let t = ((s - ps[j]) / (ps[j + 1] - ps[j])).clamp(0.0, 1.0);
            self.x[k] = (px[j] + t * (px[j + 1] - px[j])).max(0.0);
            len = k + 1;
        }
        self.len = len;
    }

    /// Integrate the plan of `seq` (exact constant-`u` steps, split at switch points).
    pub(super) fn plan(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        seq: &Sequence,
    ) -> Result<(), SimError> {
        self.len = 1;
        self.x[0] = 0.0;
        self.s_stop = self.s0 + self.h * NOMINAL_STEPS as f64;
        let mut phase = 0;
        for k in 0..NOMINAL_STEPS {
            let (mut s, s_end) = (
                self.s0 + k as f64 * self.h,
                self.s0 + (k + 1) as f64 * self.h,
            );
            let mut x = self.x[k];
            let mut at_grid_point = true;
            // Up to a few switches inside one step (at `s` ends, or where `x` falls to a
            // phase's speed end).
            loop {
                phase = seq.phase_index_at(s, x.max(0.0).sqrt(), phase);
                let (ph, end) = seq.phase(phase);
                let mut stop = if phase + 1 < seq.len() {
                    end.min(s_end)
                } else {
                    s_end
                };
                let b = if at_grid_point {
                    let (s0, h) = (self.s0, self.h);
                    self.cache
                        .accel_bounds(cons, rows, k, |i| s0 + i as f64 * h, x.max(0.0))?
                } else {
                    cons.rows(s, rows)?;
                    rows.accel_bounds(x.max(0.0))
                };
                at_grid_point = false;
                let u = phase_target(ph, b.lo, b.hi);
                // A speed end inside the piece: x reaches v^2 at s + (v^2 - x) / (2u).
                let mut on_speed = None;
                if let Some(v) = seq.speed_end(phase)
                    && u < 0.0
                    && x > v * v
                {
                    let at = s + (v * v - x) / (2.0 * u);
                    if at < stop {
                        stop = at.max(s);
                        on_speed = Some(v * v);
                    }
                }
                let xn = on_speed.unwrap_or(x + 2.0 * (stop - s) * u);
                if on_speed.is_some() {
                    phase = (phase + 1).min(seq.len() - 1);
                }
                if xn <= 0.0 && !(k == 0 && x == 0.0 && u > 0.0) {
                    // Stops inside this piece: x reaches 0 at s + x / (-2u).
                    self.s_stop = if u < 0.0 { s + x / (-2.0 * u) } else { s };
                    self.x[k + 1] = 0.0;
                    self.len = k + 2;
                    return Ok(());
                }
                x = xn;
                s = stop;
                if stop >= s_end {
                    break;
                }
            }
            self.x[k + 1] = x;
            self.len = k + 2;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, DEFAULT_CONFIG};
    use crate::learning::Phase;

    /// A plan is the same bits whether a point's bounds come from the last plan or are
    /// computed: sequences in a learning run's manner (a switch moved, one kept, the same
    /// sequence again, one with a speed end) on the paper's line and circle, each planned by
    /// one long-lived `Nominal` and by a copy of it without the last plans' bounds.
    #[test]
    fn the_last_plans_bounds_change_no_plan() {
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("built-in config");
        for scenario in ["paper-line", "paper-circle"] {
            let model = cfg.model(scenario, false).expect("model");
            let path = cfg.path(scenario).expect("path");
            let mut cons = Constraints::new(model, path.clone()).expect("constraints");
            let mut rows = Rows::default();
            let (s0, l) = (path.s0(), path.sf() - path.s0());
            let at = |f: f64| s0 + f * l;
            let mut with_speed = Sequence::new(&[
                (Phase::Accel, at(0.3)),
                (Phase::Decel, at(0.5)),
                (Phase::Accel, at(0.7)),
                (Phase::Decel, f64::INFINITY),
            ])
            .expect("sequence");
            with_speed.set_speed_end(1, 2.0).expect("speed end");
            let mut seqs = vec![];
            for (a, b) in [(0.1, 0.9), (0.1, 0.8), (0.12, 0.8), (0.12, 0.8), (0.4, 0.6)] {
                seqs.push(Sequence::single(at(a), at(b)).expect("sequence"));
            }
            seqs.push(with_speed);
            seqs.push(with_speed);
            seqs.push(seqs[0]);
            let mut kept = Nominal::new(&path);
            for (i, seq) in seqs.iter().enumerate() {
                let mut fresh = kept.clone();
                fresh.cache.last.clear();
                fresh.cache.reused = 0;
                kept.plan(&mut cons, &mut rows, seq).expect("plan");
                fresh.plan(&mut cons, &mut rows, seq).expect("plan");
                assert_eq!(fresh.cache.reused, 0);
                assert_eq!(kept.len, fresh.len, "{scenario}, sequence {i}");
                assert_eq!(kept.s_stop.to_bits(), fresh.s_stop.to_bits());
                let n = kept.len;
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&kept.x[..n]), bits(&fresh.x[..n]), "{scenario}, {i}");
            }
            // The same sequence twice reuses every point: the memo is what was compared.
            assert!(
                kept.cache.reused > 2 * kept.len,
                "{scenario}: {} bounds reused",
                kept.cache.reused
            );
        }
    }
}
