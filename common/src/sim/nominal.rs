//! The nominal phase-plane curve of a trial on the controller's model: what the torque tracks.

use super::error::SimError;
use crate::constraints::{AccelBounds, ConstraintError, Constraints, Rows, accel_bounds_of};
use crate::learning::{Sequence, phase_target};
use crate::model::Model;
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

/// The plan rows of a controller's grid computed apart from it, e.g. on another thread
/// while a process starts ([`crate::sim::TrialController::plan_rows_job`]), to be handed to
/// it before its first plan ([`crate::sim::TrialController::set_plan_rows`]).
#[derive(Debug, Clone)]
pub struct PlanRows {
    /// The model they are the rows of.
    model: Model,
    /// The path.
    path: Path,
    /// The grid's `s0` and `h`, as bits.
    grid: (u64, u64),
    /// The rows (and a failure, where the path leaves the model's reach).
    cache: RowCache,
}

/// The computation of a [`PlanRows`]: owns what it needs, so it can run on any thread.
#[derive(Debug, Clone)]
pub struct PlanRowsJob {
    cons: Constraints,
    s0: f64,
    h: f64,
}

impl PlanRowsJob {
    /// Computes the rows, on the calling thread.
    pub fn run(mut self) -> PlanRows {
        let (s0, h) = (self.s0, self.h);
        let mut cache = RowCache::default();
        // A failure is kept in the cache: the plans stop short of it as they would have.
        let _ = cache.fill_to(&mut self.cons, &mut Rows::default(), NOMINAL_STEPS, |i| {
            s0 + i as f64 * h
        });
        PlanRows {
            model: self.cons.model().clone(),
            path: self.cons.path().clone(),
            grid: (s0.to_bits(), h.to_bits()),
            cache,
        }
    }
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

    /// Appends the rows at `s` (the next point), reserving room for `points` points at the
    /// first: every point has about as many rows as the first, so nothing regrows (each
    /// regrowth would copy the rows so far, megabytes on the dual arm's 6001 points).
    fn push_point(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        s: f64,
        points: usize,
    ) -> Result<(), ConstraintError> {
        cons.rows(s, rows)?;
        let n = rows.count;
        if self.start.is_empty() {
            for v in [&mut self.a, &mut self.b, &mut self.g] {
                v.reserve(n * points);
            }
            self.start.reserve(points + 1);
            self.start.push(0);
        }
        self.a.extend_from_slice(&rows.a[..n]);
        self.b.extend_from_slice(&rows.b[..n]);
        self.g.extend_from_slice(&rows.g[..n]);
        self.start.push(self.a.len());
        Ok(())
    }

    /// Computes the rows of the points up to `k` not yet cached, in order, up to the first
    /// that fails (kept in `failed`: later calls past it get the same error).
    fn fill_to(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        k: usize,
        s_of: impl Fn(usize) -> f64,
    ) -> Result<(), ConstraintError> {
        if let Some((at, e)) = &self.failed
            && k >= *at
        {
            return Err(e.clone());
        }
        while self.len() <= k {
            let i = self.len();
            if let Err(e) = self.push_point(cons, rows, s_of(i), NOMINAL_STEPS + 1) {
                self.failed = Some((i, e.clone()));
                return Err(e);
            }
        }
        Ok(())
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
        self.fill_to(cons, rows, k, s_of)?;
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
            if self.last.capacity() == 0 {
                self.last.reserve(NOMINAL_STEPS + 1);
            }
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

    /// The computation of this grid's rows for `cons`, to run anywhere.
    pub(super) fn rows_job(&self, cons: &Constraints) -> PlanRowsJob {
        PlanRowsJob {
            cons: cons.clone(),
            s0: self.s0,
            h: self.h,
        }
    }

    /// Takes rows computed apart (by [`Nominal::rows_job`]) where none are computed yet:
    /// `Ok(true)` if taken, `Ok(false)` if this grid had rows already (they are the same).
    pub(super) fn take_rows(
        &mut self,
        cons: &Constraints,
        rows: PlanRows,
    ) -> Result<bool, SimError> {
        if rows.grid != (self.s0.to_bits(), self.h.to_bits())
            || rows.model != *cons.model()
            || rows.path != *cons.path()
        {
            return Err(SimError::Message(
                "plan rows of another model, path or grid than this controller's".to_string(),
            ));
        }
        if !self.cache.start.is_empty() || self.cache.failed.is_some() {
            return Ok(false);
        }
        self.cache = rows.cache;
        Ok(true)
    }

    /// Computes the constraint rows of every grid point now (they are otherwise computed as
    /// the first plans reach them): the same rows, so the same plans. Where the rows fail, the
    /// failure is kept, as it would be then.
    pub(super) fn prefill(&mut self, cons: &mut Constraints, rows: &mut Rows) {
        let (s0, h) = (self.s0, self.h);
        let _ = self
            .cache
            .fill_to(cons, rows, NOMINAL_STEPS, |i| s0 + i as f64 * h);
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
            match self.plan_step(cons, rows, seq, k, &mut phase)? {
                Some(x) => {
                    self.x[k + 1] = x;
                    self.len = k + 2;
                }
                None => return Ok(()),
            }
        }
        Ok(())
    }

    /// Integrates the plan over grid step `k`, piece by piece between the switches inside
    /// it (`phase` follows them): `x` at the step's end, or `None` where the plan stops
    /// inside the step (its stop then recorded).
    fn plan_step(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        seq: &Sequence,
        k: usize,
        phase: &mut usize,
    ) -> Result<Option<f64>, SimError> {
        let (mut s, s_end) = (
            self.s0 + k as f64 * self.h,
            self.s0 + (k + 1) as f64 * self.h,
        );
        let mut x = self.x[k];
        let mut at_grid_point = true;
        // Up to a few switches inside one step (at `s` ends, or where `x` falls to a
        // phase's speed end).
        loop {
            *phase = seq.phase_index_at(s, x.max(0.0).sqrt(), *phase);
            let (ph, end) = seq.phase(*phase);
            let stop = if *phase + 1 < seq.len() {
                end.min(s_end)
            } else {
                s_end
            };
            let b = self.piece_bounds(cons, rows, k, s, x, at_grid_point)?;
            at_grid_point = false;
            let u = phase_target(ph, b.lo, b.hi);
            let (stop, on_speed) = speed_end_stop(seq, *phase, s, x, u, stop);
            let xn = on_speed.unwrap_or(x + 2.0 * (stop - s) * u);
            if on_speed.is_some() {
                *phase = (*phase + 1).min(seq.len() - 1);
            }
            if xn <= 0.0 && !(k == 0 && x == 0.0 && u > 0.0) {
                // Stops inside this piece: x reaches 0 at s + x / (-2u).
                self.s_stop = if u < 0.0 { s + x / (-2.0 * u) } else { s };
                self.x[k + 1] = 0.0;
                self.len = k + 2;
                return Ok(None);
            }
            x = xn;
            s = stop;
            if stop >= s_end {
                break;
            }
        }
        Ok(Some(x))
    }

    /// The `sddot` bounds of a piece starting at `(s, x)` in grid step `k`: from the cached
    /// rows at the grid point, from the rows at `s` inside the step.
    fn piece_bounds(
        &mut self,
        cons: &mut Constraints,
        rows: &mut Rows,
        k: usize,
        s: f64,
        x: f64,
        at_grid_point: bool,
    ) -> Result<AccelBounds, SimError> {
        let b = if at_grid_point {
            let (s0, h) = (self.s0, self.h);
            self.cache
                .accel_bounds(cons, rows, k, |i| s0 + i as f64 * h, x.max(0.0))?
        } else {
            cons.rows(s, rows)?;
            rows.accel_bounds(x.max(0.0))
        };
        Ok(b)
    }
}

/// Where a piece from `(s, x)` under `u` that ends at `stop` reaches the speed end of
/// `phase` first: the piece's end and its `x` there (`None`: it does not).
fn speed_end_stop(
    seq: &Sequence,
    phase: usize,
    s: f64,
    x: f64,
    u: f64,
    stop: f64,
) -> (f64, Option<f64>) {
    let mut stop = stop;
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
    (stop, on_speed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, DEFAULT_CONFIG};
    use crate::learning::Phase;

    /// The rows computed at once by a [`PlanRowsJob`] on another thread are the rows the
    /// plans compute as they reach the points, bit for bit, with the same first failure:
    /// the paper's line and circle, and a line that leaves the arms' reach part way along
    /// the grid.
    #[test]
    fn rows_computed_apart_are_the_rows_the_plans_compute() {
        use crate::path::{Line, Shape};
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("built-in config");
        let model = cfg.model("paper-line", false).expect("model");
        let away = Path::new(
            Shape::Line(Line {
                start: vec![0.0, 1.02, 0.0],
                end: vec![0.0, 1.05, 0.0],
            }),
            0.0,
            1.0,
        )
        .expect("path");
        let paths = [
            ("paper-line", cfg.path("paper-line").expect("path")),
            ("paper-circle", cfg.path("paper-circle").expect("path")),
            ("out of reach", away),
        ];
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for (name, path) in paths {
            let mut cons = Constraints::new(model.clone(), path.clone()).expect("constraints");
            let nominal = Nominal::new(&path);
            let (s0, h) = (nominal.s0, nominal.h);
            let s_of = move |i: usize| s0 + i as f64 * h;
            // As the plans fill it: point by point, up to the last.
            let mut in_order = RowCache::default();
            let mut rows = Rows::default();
            for k in 0..=NOMINAL_STEPS {
                if in_order
                    .accel_bounds(&mut cons, &mut rows, k, s_of, 0.0)
                    .is_err()
                {
                    break;
                }
            }
            if name == "out of reach" {
                let at = in_order.failed.as_ref().map(|f| f.0).expect("a failure");
                assert!(
                    at > NOMINAL_STEPS / 2 && at < NOMINAL_STEPS,
                    "fails at {at}"
                );
            } else {
                assert!(in_order.failed.is_none() && in_order.len() == NOMINAL_STEPS + 1);
            }
            let job = std::thread::spawn(move || nominal.rows_job(&cons).run())
                .join()
                .expect("the job's thread");
            let apart = job.cache;
            assert_eq!(apart.start, in_order.start, "{name}");
            assert_eq!(bits(&apart.a), bits(&in_order.a), "{name}");
            assert_eq!(bits(&apart.b), bits(&in_order.b), "{name}");
            assert_eq!(bits(&apart.g), bits(&in_order.g), "{name}");
            assert_eq!(apart.failed, in_order.failed, "{name}");
        }
    }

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
