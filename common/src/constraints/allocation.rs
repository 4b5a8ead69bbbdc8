//! The redundant case's torque allocation without a conic solver: the same QP as
//! [`TorqueQp`](super::torque_qp::TorqueQp), solved exactly by a primal active-set method on the
//! torque box, warm-started from the previous call's active set, in fixed-size nalgebra types
//! (nothing allocates after [`TorqueAllocator::new`]).
//!
//! # The problem
//!
//! With `B` the `3 x m` input matrix of `c(s) sddot + d(s) sdot^2 + e(s) = B(s) tau` and `w` the
//! required generalized force,
//!
//! `min 1/2 sum_i (tau_i / s_i)^2 + rho/2 |sigma|^2` s.t. `B tau + sigma = w`,
//! `tau_min <= tau <= tau_max`,
//!
//! `s_i = max(|tau_max_i|, |tau_min_i|)`, `rho = `[`QP_RHO`]` = 1e6`, exactly as `TorqueQp`. Write
//! `W = diag(1 / s_i^2)`, `D = W^-1 = diag(s_i^2)`, `b_j` the columns of `B`. Eliminating
//! `sigma = w - B tau` gives a box-constrained QP in `tau` with the Hessian
//! `H = W + rho B^T B`, strictly convex (`W > 0`): the optimum is unique.
//!
//! # Optimality (KKT)
//!
//! Keep the multiplier `lambda = rho sigma` of the equality instead of forming `H`. The KKT
//! conditions are `W tau - B^T lambda + mu = 0`, `lambda = rho (w - B tau)`, with `mu` the bound
//! multipliers. Let `v_j = s_j^2 b_j . lambda` (the torque actuator `j` would take if its box
//! were absent). Then `tau` is optimal iff `tau = clamp(v, tau_min, tau_max)` componentwise:
//! a free actuator has `tau_j = v_j` inside its box, one fixed at its upper bound has
//! `v_j >= tau_max_j`, one at its lower bound `v_j <= tau_min_j`.
//!
//! # One active set: a 3 x 3 system, not an m x m one
//!
//! For a working set (each actuator free `F`, or fixed at a bound `A`), the minimizer over the
//! free torques with `r = w - B_A tau_A` is, by the push-through identity
//! `(W_F + rho B_F^T B_F)^-1 rho B_F^T = D_F B_F^T (B_F D_F B_F^T + I / rho)^-1`,
//!
//! `K lambda = r`, `K = B_F D_F B_F^T + I / rho` (3 x 3, symmetric positive definite),
//! `tau_F = D_F B_F^T lambda`, `sigma = lambda / rho`.
//!
//! This is the KKT system of the original problem (with `sigma` kept) reduced onto `lambda`,
//! an algebraic identity, not an approximation. It matters numerically: `H` has eigenvalues
//! `~1 / s^2 ~ 1e-4` on the null space of `B` (the directions that distribute the load among
//! the redundant actuators) and `~rho |B|^2 ~ 1e6` on its range, a condition number `~1e10`,
//! and a Cholesky of `H` would lose about ten digits exactly in the load distribution. `K` has
//! the condition of `B_F D_F B_F^T` (independent of `rho`) while `B_F` has rank 3; when it has
//! less, `K` has the small eigenvalue `1 / rho` on a direction `nu` with `B_F^T nu = 0`.
//!
//! # Few free actuators
//!
//! With at most two free actuators (at saturation: the zonotope's facets and edges, and every
//! `w` far outside it) `K` is ill-conditioned (`~1e10`) and `lambda = rho sigma` is large (`1e7`
//! at a force far outside the zonotope): the backward error of the Cholesky, `eps |K| |lambda|`,
//! then reaches the well-determined directions and moves `tau_F` by `~1e-5 N m` (seen: the
//! objective `2e-10` above clarabel's at tight tolerances). There the solver uses the primal
//! form instead, `(W_F / rho + B_F^T B_F) tau_F = B_F^T r` (`|F| x |F|`, at most 2 x 2, the
//! condition of `B_F^T B_F`), and `lambda = rho (r - B_F tau_F)` for the fixed actuators'
//! multipliers (accurate to `rho eps (|r| + |B_F tau_F|)`, which the tolerances below carry).
//! With three or more free actuators the 3 x 3 system in `lambda` (where `lambda` is small
//! and `sigma ~ 0`, which the primal form would compute by cancellation). One small Cholesky
//! per iteration, whatever `m`.
//!
//! # Two phases: primal-dual steps, then the primal active set
//!
//! First a few primal-dual active-set steps (Hintermueller, Ito and Kunisch; for bound
//! constraints a semismooth Newton method on the KKT conditions above): solve the working set's
//! system, and take as the next set what the candidate implies (free where `v_j` is in its box,
//! else at the bound it passes). A set that implies itself satisfies the KKT conditions: the
//! optimum. This usually ends in one to three systems, but it can cycle, so after
//! `PDAS_STEPS` (6) it hands over to the primal active-set method (as quadprog/eiquadprog do for
//! general constraints), which cannot. From a feasible `tau` and a working set of bounds
//! active at it:
//!
//! 1. solve the working set's system above for the candidate `y` (fixed torques at their bounds);
//! 2. if some free `y_i` leaves its box, step from `tau` toward `y` up to the first bound that
//!    blocks, add it to the working set, go to 1 (the objective decreases: `y` minimizes the
//!    strictly convex objective on the affine set that contains `tau`);
//! 3. otherwise `tau = y`; if every fixed actuator has `v_j` beyond its bound (the multiplier's
//!    sign is right) `tau` satisfies the KKT conditions: the unique optimum; else release the
//!    fixed actuator whose `v_j` lies farthest inside its box (relative to `s_j`) and go to 1.
//!
//! The objective decreases strictly between the working sets at which step 3 is reached, so none
//! repeats and the method terminates (at most `3^m` sets; in practice a few iterations). Its
//! start is the last primal-dual candidate clamped to the box, with the clamped actuators in
//! the working set.
//!
//! # Warm start
//!
//! The previous call's working set: at 1 kHz the required force moves little between ticks, so
//! the first system solved is usually the last one (1.01-1.13 systems per solve along a
//! sweep, the `allocation` bench). From an unrelated set (a phase switch, the bench's random
//! points) the warm start gets `WARM_PDAS_STEPS` (1) primal-dual step only and is then dropped
//! for a cold start (all free), which converges in fewer systems than a far warm start does
//! (measured: 5.0-5.9 systems per solve on random points, against 10-13 when the warm start
//! went on through the primal phase). Should the primal phase's iteration cap be reached (never
//! observed: at most 25 systems in the tests), it is an error, and the warm start is forgotten.
//!
//! # At saturation
//!
//! A bang-bang command puts `w` on a facet of the zonotope `{B tau : tau in box}` with normal
//! `nu = b_i x b_j`: every actuator other than `i, j` sits at the bound given by the sign of
//! `nu . b_k` and only `tau_i, tau_j` are free (a vertex of the box up to one 2-face). That set
//! is exactly what the warm start carries from tick to tick while a phase rides one facet, so
//! the fast path at saturation is the warm start itself: the first candidate is already optimal
//! and the solve is one 3 x 3 factorization and `m` dot products.
//!
//! # Tolerances
//!
//! Decisions compare `v_j` (or `y_j`) with a bound up to its rounding error,
//! `1e-12 s_j + 16 eps s_j^2 |b_j|_1 |lambda|_inf` (the error of the dot product that computes
//! it), so a multiplier or an infeasibility at rounding level neither releases nor blocks (no
//! cycling on degenerate points). The returned torques are clamped into the box: they never
//! violate it, not even by rounding.

use super::error::ConstraintError;
use super::torque_qp::{QP_RHO, QpTorque};
use crate::model::{MAX_DOF, PathCoeffs};
use nalgebra::{Cholesky, Matrix2, Matrix3, Vector2, Vector3};

/// Primal-dual active-set steps before the primal active-set phase takes over.
const PDAS_STEPS: usize = 6;

/// Primal-dual steps from a warm start before it is abandoned for a cold start.
const WARM_PDAS_STEPS: usize = 1;

/// Largest number of primal active-set iterations (systems solved) before giving up.
const MAX_ITERATIONS: usize = 8 * MAX_DOF;

/// Where one actuator is in the working set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// Exact, allocation-free solver of [`TorqueQp`](super::torque_qp::TorqueQp)'s problem (module
/// docs): least capacity-weighted torque with `B tau + sigma = w`, `rho = 1e6` on the slack, in
/// the torque box. Holds the previous solve's active set as the next one's warm start.
#[derive(Debug, Clone)]
pub struct TorqueAllocator {
    m: usize,
    lo: [f64; MAX_DOF],
    hi: [f64; MAX_DOF],
    /// `s_i` (capacity scale).
    scale: [f64; MAX_DOF],
    /// `s_i^2` (inverse objective weight).
    d: [f64; MAX_DOF],
    /// Working set the last solve ended with (the next solve's start).
    warm: [Bound; MAX_DOF],
    /// Systems solved by the last call.
    iterations: usize,
}

/// One solve's data.
struct Input {
    /// Columns `b_j` of `B`.
    cols: [Vector3<f64>; MAX_DOF],
    w: Vector3<f64>,
    /// `16 eps s_j^2 |b_j|_1`: the rounding of `v_j` per unit of `|lambda|_inf`.
    round: [f64; MAX_DOF],
}

/// One working set's candidate.
struct Candidate {
    /// `v_j = s_j^2 b_j . lambda` for every actuator.
    v: [f64; MAX_DOF],
    /// Rounding tolerance of each `v_j`.
    tol: [f64; MAX_DOF],
}

/// A solve's torques and the working set they end with.
type Solution = ([f64; MAX_DOF], [Bound; MAX_DOF]);

/// How the primal-dual phase ended.
enum PrimalDual {
    /// At the optimum: its torques and working set.
    Optimal([f64; MAX_DOF], [Bound; MAX_DOF]),
    /// Not converged: the last candidate and the working set it implies.
    Unfinished(Candidate, [Bound; MAX_DOF]),
}

/// Why one start did not finish.
enum Failure {
    Iterations,
    Singular,
}

impl TorqueAllocator {
    /// Allocator for `m = tau_min.len()` actuators (`n = 3`) with the given limits.
    pub fn new(tau_min: &[f64], tau_max: &[f64]) -> Result<Self, ConstraintError> {
        let m = tau_min.len();
        if m != tau_max.len() || m == 0 || m > MAX_DOF {
            return Err(ConstraintError::Unsupported { n: 3, m });
        }
        let mut lo = [0.0; MAX_DOF];
        let mut hi = [0.0; MAX_DOF];
        let mut scale = [1.0; MAX_DOF];
        let mut d = [1.0; MAX_DOF];
        for i in 0..m {
            let (a, b) = (tau_min[i], tau_max[i]);
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(ConstraintError::BadLimits {
                    index: i,
                    min: a,
                    max: b,
                });
            }
            lo[i] = a;
            hi[i] = b;
            // The same scale (and floor) as TorqueQp.
            scale[i] = b.abs().max(a.abs()).max(1e-9);
            d[i] = scale[i] * scale[i];
        }
        Ok(Self {
            m,
            lo,
            hi,
            scale,
            d,
            warm: [Bound::Free; MAX_DOF],
            iterations: 0,
        })
    }

    /// Forget the warm start: the next solve starts with every actuator free.
    pub fn reset(&mut self) {
        self.warm = [Bound::Free; MAX_DOF];
    }

    /// Number of working-set systems the last solve factored (1: the warm start was optimal).
    pub fn last_iterations(&self) -> usize {
        self.iterations
    }

    /// Solve for `B` (3 x m, from `coeffs`) and required force `w` (first 3 used); `s` only
    /// labels errors.
    pub fn solve(
        &mut self,
        coeffs: &PathCoeffs,
        w: &[f64; MAX_DOF],
        s: f64,
    ) -> Result<QpTorque, ConstraintError> {
        if coeffs.n != 3 || coeffs.m != self.m {
            return Err(ConstraintError::Unsupported {
                n: coeffs.n,
                m: coeffs.m,
            });
        }
        let m = self.m;
        let input = self.input(coeffs, w, s)?;
        self.iterations = 0;
        let (tau, set) = match self.run_from_warm(&input) {
            Ok(r) => r,
            Err(f) => {
                self.reset();
                let status = match f {
                    Failure::Iterations => "active set did not converge",
                    Failure::Singular => "reduced system not positive definite (overflow)",
                };
                return Err(ConstraintError::Qp {
                    s,
                    status: status.to_string(),
                });
            }
        };
        let mut bt = Vector3::zeros();
        for j in 0..m {
            bt += input.cols[j] * tau[j];
        }
        let residual = (input.w - bt).norm();
        if !(residual.is_finite() && tau.iter().all(|t| t.is_finite())) {
            self.reset();
            return Err(ConstraintError::NonFinite {
                s,
                what: "solution",
            });
        }
        self.warm = set;
        Ok(QpTorque { tau, residual })
    }

    /// One solve's data from `B` (in `coeffs`) and `w`, with the rounding of each `v_j`; an
    /// error where either is not finite.
    fn input(
        &self,
        coeffs: &PathCoeffs,
        w: &[f64; MAX_DOF],
        s: f64,
    ) -> Result<Input, ConstraintError> {
        let m = self.m;
        let mut input = Input {
            cols: [Vector3::zeros(); MAX_DOF],
            w: Vector3::new(w[0], w[1], w[2]),
            round: [0.0; MAX_DOF],
        };
        for j in 0..m {
            let col = Vector3::new(coeffs.b[0][j], coeffs.b[1][j], coeffs.b[2][j]);
            if !col.iter().all(|x| x.is_finite()) {
                return Err(ConstraintError::NonFinite { s, what: "B" });
            }
            input.cols[j] = col;
            input.round[j] = 16.0 * f64::EPSILON * self.d[j] * col.lp_norm(1);
        }
        if !input.w.iter().all(|x| x.is_finite()) {
            return Err(ConstraintError::NonFinite { s, what: "w" });
        }
        Ok(input)
    }

    /// Both phases from the warm start, or from a cold start (all free) where there is none
    /// or the warm start's primal-dual steps do not converge.
    fn run_from_warm(&mut self, input: &Input) -> Result<Solution, Failure> {
        let start = self.warm;
        let cold = [Bound::Free; MAX_DOF];
        if start == cold {
            self.run(input, cold, PDAS_STEPS, true)
        } else {
            // The warm start gets a few primal-dual steps only: from the previous tick's set it
            // converges in one; from an unrelated one (a phase switch) a cold start is cheaper.
            match self.run(input, start, WARM_PDAS_STEPS, false) {
                Err(Failure::Iterations) => self.run(input, cold, PDAS_STEPS, true),
                r => r,
            }
        }
    }

    fn bound(&self, j: usize, b: Bound) -> f64 {
        match b {
            Bound::Lower => self.lo[j],
            Bound::Upper => self.hi[j],
            Bound::Free => f64::NAN,
        }
    }

    /// The minimizer over the free torques of one working set (module docs): the 3 x 3 system
    /// in `lambda` with three or more free actuators, the `|F| x |F|` one in `tau_F` with fewer.
    fn candidate(&self, input: &Input, set: &[Bound; MAX_DOF]) -> Result<Candidate, Failure> {
        let mut k = Matrix3::identity() * (1.0 / QP_RHO);
        let mut r = input.w;
        let mut free = [0usize; 2];
        let mut nfree = 0;
        for j in 0..self.m {
            let b = &input.cols[j];
            match set[j] {
                Bound::Free => {
                    k += (b * self.d[j]) * b.transpose();
                    if nfree < free.len() {
                        free[nfree] = j;
                    }
                    nfree += 1;
                }
                Bound::Lower => r -= b * self.lo[j],
                Bound::Upper => r -= b * self.hi[j],
            }
        }
        if nfree <= free.len() {
            return self.candidate_few(input, r, &free[..nfree]);
        }
        let lambda = Cholesky::new(k).ok_or(Failure::Singular)?.solve(&r);
        if !lambda.iter().all(|x| x.is_finite()) {
            return Err(Failure::Singular);
        }
        let lmax = lambda.amax();
        let mut v = [0.0; MAX_DOF];
        let mut tol = [0.0; MAX_DOF];
        for j in 0..self.m {
            v[j] = self.d[j] * input.cols[j].dot(&lambda);
            tol[j] = 1e-12 * self.scale[j] + input.round[j] * lmax;
        }
        Ok(Candidate { v, tol })
    }

    /// [`Self::candidate`] for at most two free actuators `free` (module docs, "Few free
    /// actuators"): `(W_F / rho + B_F^T B_F) tau_F = B_F^T r`, then `lambda = rho (r - B_F tau_F)`
    /// for the fixed actuators' `v_j`.
    fn candidate_few(
        &self,
        input: &Input,
        r: Vector3<f64>,
        free: &[usize],
    ) -> Result<Candidate, Failure> {
        let mut tau_f = [0.0; 2];
        match *free {
            [] => {}
            [i] => {
                let b = &input.cols[i];
                let h = 1.0 / (QP_RHO * self.d[i]) + b.norm_squared();
                tau_f[0] = b.dot(&r) / h;
            }
            [i, j, ..] => {
                let (bi, bj) = (&input.cols[i], &input.cols[j]);
                let off = bi.dot(bj);
                let h = Matrix2::new(
                    1.0 / (QP_RHO * self.d[i]) + bi.norm_squared(),
                    off,
                    off,
                    1.0 / (QP_RHO * self.d[j]) + bj.norm_squared(),
                );
                let t = Cholesky::new(h)
                    .ok_or(Failure::Singular)?
                    .solve(&Vector2::new(bi.dot(&r), bj.dot(&r)));
                tau_f = [t[0], t[1]];
            }
        }
        let mut sigma = r;
        // The size of what was subtracted: the rounding of sigma (and of lambda, times rho).
        let mut size = r.amax();
        for (&j, &t) in free.iter().zip(&tau_f) {
            sigma -= input.cols[j] * t;
            size += input.cols[j].amax() * t.abs();
        }
        let lambda = sigma * QP_RHO;
        if !(lambda.iter().all(|x| x.is_finite()) && tau_f.iter().all(|x| x.is_finite())) {
            return Err(Failure::Singular);
        }
        let lmax = QP_RHO * size;
        let mut v = [0.0; MAX_DOF];
        let mut tol = [0.0; MAX_DOF];
        for j in 0..self.m {
            v[j] = self.d[j] * input.cols[j].dot(&lambda);
            tol[j] = 1e-12 * self.scale[j] + input.round[j] * lmax;
        }
        for (&j, &t) in free.iter().zip(&tau_f) {
            v[j] = t;
        }
        Ok(Candidate { v, tol })
    }

    /// The working set a candidate implies: each actuator free if `v_j` is in its box, else at
    /// the bound `v_j` passes. Within the rounding tolerance of a bound an actuator keeps its
    /// status (no flip-flop on degenerate points).
    fn classify(&self, c: &Candidate, set: &[Bound; MAX_DOF]) -> [Bound; MAX_DOF] {
        let mut next = *set;
        for j in 0..self.m {
            let (v, tol, lo, hi) = (c.v[j], c.tol[j], self.lo[j], self.hi[j]);
            next[j] = if v < lo {
                Bound::Lower
            } else if v > hi {
                Bound::Upper
            } else {
                match set[j] {
                    Bound::Lower if v < lo + tol => Bound::Lower,
                    Bound::Upper if v > hi - tol => Bound::Upper,
                    _ => Bound::Free,
                }
            };
        }
        next
    }

    /// The torques of a working set: free ones from the candidate (clamped: rounding), fixed
    /// ones at their bounds.
    fn torques(&self, c: &Candidate, set: &[Bound; MAX_DOF]) -> [f64; MAX_DOF] {
        let mut tau = [0.0; MAX_DOF];
        for j in 0..self.m {
            tau[j] = match set[j] {
                Bound::Free => c.v[j].clamp(self.lo[j], self.hi[j]),
                b => self.bound(j, b),
            };
        }
        tau
    }

    /// Both phases from the working set `set` (module docs).
    /// `pdas_steps` primal-dual steps, then (if `primal`) the primal phase; without it, a
    /// primal-dual phase that does not converge is `Failure::Iterations`.
    fn run(
        &mut self,
        input: &Input,
        set: [Bound; MAX_DOF],
        pdas_steps: usize,
        primal: bool,
    ) -> Result<Solution, Failure> {
        let (c, set) = match self.primal_dual(input, set, pdas_steps)? {
            PrimalDual::Optimal(tau, set) => return Ok((tau, set)),
            PrimalDual::Unfinished(c, set) => (c, set),
        };
        if !primal {
            return Err(Failure::Iterations);
        }
        self.primal(input, &c, set)
    }

    /// Phase 1 (module docs): up to `pdas_steps` primal-dual active-set steps from `set`; a
    /// candidate that implies its own set is optimal.
    fn primal_dual(
        &mut self,
        input: &Input,
        mut set: [Bound; MAX_DOF],
        pdas_steps: usize,
    ) -> Result<PrimalDual, Failure> {
        // Phase 1: primal-dual active set steps; a candidate that implies its own set is optimal.
        let mut c = self.candidate(input, &set)?;
        self.iterations += 1;
        for step in 0..=pdas_steps {
            let next = self.classify(&c, &set);
            if next == set {
                return Ok(PrimalDual::Optimal(self.torques(&c, &set), set));
            }
            set = next;
            if step == pdas_steps {
                break;
            }
            c = self.candidate(input, &set)?;
            self.iterations += 1;
        }
        Ok(PrimalDual::Unfinished(c, set))
    }

    /// Phase 2 (module docs): the primal active set from the last primal-dual candidate `c`
    /// clamped into the box, its working set `set`.
    fn primal(
        &mut self,
        input: &Input,
        c: &Candidate,
        mut set: [Bound; MAX_DOF],
    ) -> Result<Solution, Failure> {
        let m = self.m;
        // Phase 2: primal active set from the feasible point `clamp(v)` of the last candidate,
        // whose working set `set` holds exactly the clamped actuators.
        let mut tau = self.torques(c, &set);
        for _ in 0..MAX_ITERATIONS {
            let c = self.candidate(input, &set)?;
            self.iterations += 1;
            if let Some((i, side, alpha)) = self.blocking_bound(&c, &set, &tau) {
                for j in 0..m {
                    if set[j] == Bound::Free {
                        tau[j] = (tau[j] + alpha * (c.v[j] - tau[j])).clamp(self.lo[j], self.hi[j]);
                    }
                }
                set[i] = side;
                tau[i] = self.bound(i, side);
                continue;
            }
            tau = self.torques(&c, &set);
            match self.to_release(&c, &set) {
                Some(j) => set[j] = Bound::Free,
                None => return Ok((tau, set)),
            }
        }
        Err(Failure::Iterations)
    }

    /// The first bound that blocks the step from `tau` toward the candidate `c`: the actuator,
    /// its side and the step's length (`None`: no bound blocks, the full step is feasible).
    fn blocking_bound(
        &self,
        c: &Candidate,
        set: &[Bound; MAX_DOF],
        tau: &[f64; MAX_DOF],
    ) -> Option<(usize, Bound, f64)> {
        // Step toward the candidate; the first bound that blocks joins the working set.
        let mut alpha = 1.0;
        let mut block = None;
        for j in 0..self.m {
            if set[j] != Bound::Free {
                continue;
            }
            let (y, t) = (c.v[j], tau[j]);
            if y > self.hi[j] {
                let a = ((self.hi[j] - t) / (y - t)).max(0.0);
                if a < alpha {
                    alpha = a;
                    block = Some((j, Bound::Upper));
                }
            } else if y < self.lo[j] {
                let a = ((self.lo[j] - t) / (y - t)).max(0.0);
                if a < alpha {
                    alpha = a;
                    block = Some((j, Bound::Lower));
                }
            }
        }
        block.map(|(j, side)| (j, side, alpha))
    }

    /// The fixed actuator to release: the one whose `v_j` lies farthest inside its box
    /// (relative to `s_j`, beyond its tolerance); `None` where every multiplier's sign is right.
    fn to_release(&self, c: &Candidate, set: &[Bound; MAX_DOF]) -> Option<usize> {
        // Multipliers: a fixed actuator whose v_j lies inside its box should be released.
        let mut worst = 0.0;
        let mut release = None;
        for j in 0..self.m {
            let inside = match set[j] {
                Bound::Free => continue,
                Bound::Lower => c.v[j] - self.lo[j],
                Bound::Upper => self.hi[j] - c.v[j],
            };
            if inside > c.tol[j] && inside / self.scale[j] > worst {
                worst = inside / self.scale[j];
                release = Some(j);
            }
        }
        release
    }
}
