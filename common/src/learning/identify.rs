//! Identification: what the model got wrong, learned from the trials' own measurements (the
//! joint positions, velocities and applied torques of every state sample), shared by every
//! learning law. Never from the plant's ground truth: a user's plant has none.
//!
//! ## What is fitted
//! Rigid-body dynamics are linear in the inertial parameters, `tau = Y(q, qd, qdd) pi`: per
//! body of a 3D arm its mass `m`, first moment `m c` and rotational inertia about its joint
//! frame. We fit two numbers per body on that linear structure: `a_b`, a scale of the body's
//! whole nominal inertia (mass, first moment and rotational inertia together: its centre of
//! mass kept), and `b_b`, a scale of its nominal rotational inertia about the centre of mass
//! added on top, so the body's inertia is `a_b I_b + b_b Ic_b`: physically consistent exactly
//! when `a_b > 0` and `a_b + b_b > 0`. To them come, per joint, the drives
//! ([`super::drives`]): armature (a column `qdd_i`), Coulomb friction (`sign(qd_i)`) and
//! viscous friction (`qd_i`). The regressor's rigid columns come from the model's own inverse
//! dynamics by linearity: column `a_b` is the inverse dynamics of the arm with body `b`'s
//! nominal inertia and every other body massless, column `b_b` the same with body `b`'s
//! rotational inertia about its centre of mass alone (exact, no second RNEA written).
//!
//! Why not all ten parameters per body: one path's trials excite few of the 60 of a 6-DOF
//! arm (the base's inertia about its own axis, a wrist's about the others), and a free fit of
//! all of them from the first trials (26 ticks of a trial that left the path at once) came
//! out physically inconsistent until the ridge held it near the nominal model: a 20 % mass
//! error was identified as 0.9 %. The per-body scales are well excited by any motion that
//! lifts the arm, always consistent, and leave the centres of mass where the model has them
//! (a plant whose centres of mass differ is fitted in the least-squares sense, and what the
//! scales cannot express stays in the residual, which the rule below sees). The same columns,
//! by the same linearity, extend to the full ten per body where the trials excite them.
//!
//! ## The samples
//! A sample carries the torque held over the tick that ended with it (`StateSample::
//! tau_applied`), so the tick `[k-1, k]` gives one equation per joint: its mean acceleration
//! `(qd_k - qd_{k-1}) / dt` (exact for the held torque: no filter needed, and a torque jump
//! between ticks costs nothing), the state at the tick's middle, the torque of sample `k`.
//! Left out: ticks that touch a contact with the non-feasible region, flagged samples (the
//! brake, saturation is kept: the applied torque is the saturated one), and a trial's first
//! tick. Each joint's equation is weighted by `1 / tau_max_i`, so every joint counts by its
//! share of its own torque range.
//!
//! ## The fit
//! Least squares regularised toward the nominal parameters (ridge: [`RIDGE`] of each column's
//! own excitation plus [`RIDGE_FLOOR`] of the most excited one's, so what the trials do not
//! excite stays at the model's value, and the drives at zero), solved by Cholesky. A fit that is not physically consistent (a body's mass or its
//! inertia about its centre of mass not positive, a negative armature or friction) is fitted
//! again with ten times the ridge, up to [`MAX_RIDGE_STEPS`] times; one that stays so is not
//! used.
//!
//! ## When the model is replaced (the rule)
//! After each trial, with all the trials' ticks so far: the residual of the model in use
//! (the nominal one, or the last one adopted) is its weighted RMS torque error, as a fraction
//! of the torque ranges. The fit replaces it only if that residual is above
//! [`RESIDUAL_FLOOR`] (0.05 % of the torque range) **and** the fit removes at least
//! [`EXPLAINED`] of its squared residual. On an exact plant (the plant simulates the
//! controller's model) the residual is the finite differences' alone: the plant integrates
//! the held torque with RK4, and the mean acceleration over a tick is exact, so what remains
//! is the midpoint state's second-order error, about 1e-6 of the torque range on arm6
//! (measured, `tests/tests/identify.rs`, which asserts it is below 1 % of the floor), so the rule cannot fire
//! and the nominal model's bits are untouched. Noise raises the residual of every model
//! alike, so the fit cannot remove it: the second condition keeps noise from firing.
//!
//! Only the 3D serial arms (URDF) are parameterised here. The planar arms' links hold a mass,
//! a centre-of-mass distance and an inertia about it, from which a unit first moment without
//! mass cannot be built, and the dual arm is closed-chain: neither is identified
//! ([`Identifier::new`] returns `None`), and their learning runs on the nominal model.

use super::drives::{WithDrives, friction_sign};
use crate::messages::{FLAG_FAULT, FLAG_STOPPING, FLAG_WATCHDOG, StateSample};
use crate::model::Drives;
use crate::model::spatial::{Vec3, skew};
use crate::model::{MAX_DOF, Model, SpatialArm, SpatialInertia};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Ridge weight, relative to each column's own excitation (the diagonal of `Y^T Y`).
pub const RIDGE: f64 = 1e-2;

/// Ridge weight every column gets, relative to the most excited column's excitation: what a
/// trial barely excites stays at the model's value (module docs).
pub const RIDGE_FLOOR: f64 = 1e-3;

/// Ridge steps (x10 each) tried for a physically consistent fit.
pub const MAX_RIDGE_STEPS: usize = 6;

/// Weighted RMS torque residual (fraction of the torque ranges) below which the model in use
/// is kept (module docs).
pub const RESIDUAL_FLOOR: f64 = 5e-4;

/// Share of the squared residual a fit must remove to replace the model in use.
pub const EXPLAINED: f64 = 0.75;

/// One state sample as a trial logged it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedSample {
    /// Plant time, s.
    pub t: f64,
    /// Joint positions.
    pub q: [f64; MAX_DOF],
    /// Joint velocities.
    pub qd: [f64; MAX_DOF],
    /// Torques applied over the tick that ended with this sample.
    pub tau: [f64; MAX_DOF],
    /// Left out of the identification (contact, brake, malformed).
    pub skip: bool,
}

/// A trial's samples, in a buffer allocated before the trial ([`TrialLog::with_capacity`]):
/// pushing never allocates; samples past the capacity are counted, not kept.
#[derive(Debug, Clone, Default)]
pub struct TrialLog {
    samples: Vec<LoggedSample>,
    dropped: u64,
}

impl TrialLog {
    /// A log of up to `cap` samples.
    pub fn with_capacity(cap: usize) -> Self {
        Self {
            samples: Vec::with_capacity(cap),
            dropped: 0,
        }
    }

    /// Empties it (keeps the buffer).
    pub fn clear(&mut self) {
        self.samples.clear();
        self.dropped = 0;
    }

    /// Logs `sample` (`skip`: left out of the identification). No allocation.
    pub fn push(&mut self, sample: &StateSample, skip: bool) {
        if self.samples.len() == self.samples.capacity() {
            self.dropped += 1;
            return;
        }
        let mut s = LoggedSample {
            t: sample.plant_time,
            q: [0.0; MAX_DOF],
            qd: [0.0; MAX_DOF],
            tau: [0.0; MAX_DOF],
            skip: skip || sample.flags & (FLAG_STOPPING | FLAG_WATCHDOG | FLAG_FAULT) != 0,
        };
        match (
            sample.positions(),
            sample.velocities(),
            sample.applied_torques(),
        ) {
            (Ok(q), Ok(qd), Ok(tau)) if q.len() <= MAX_DOF && tau.len() == q.len() => {
                s.q[..q.len()].copy_from_slice(q);
                s.qd[..qd.len()].copy_from_slice(qd);
                s.tau[..tau.len()].copy_from_slice(tau);
            }
            _ => s.skip = true,
        }
        self.samples.push(s);
    }

    /// Marks the last sample as left out (a contact seen after it was logged).
    pub fn skip_last(&mut self) {
        if let Some(s) = self.samples.last_mut() {
            s.skip = true;
        }
    }

    /// The samples.
    pub fn samples(&self) -> &[LoggedSample] {
        &self.samples
    }

    /// Samples that did not fit.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// One tick's equation: the state at its middle, its mean acceleration, its torque.
#[derive(Debug, Clone, Copy)]
struct Tick {
    q: [f64; MAX_DOF],
    qd: [f64; MAX_DOF],
    qdd: [f64; MAX_DOF],
    tau: [f64; MAX_DOF],
}

/// Rigid parameters per body: the body's scale `a_b` (its whole nominal inertia: mass, first
/// moment and rotational inertia together, the centre of mass kept) and the scale `b_b` of
/// its rotational inertia about the centre of mass added on top (module docs).
const PER_BODY: usize = 2;

/// The nominal bodies of `model` (its inertias, and their rotational inertias about the
/// centre of mass as inertias of their own), if its kind is identified here.
fn nominal_bodies(model: &Model) -> Option<Vec<(SpatialInertia, SpatialInertia)>> {
    let k = model.kind::<SpatialArm>()?;
    let mut bodies = Vec::with_capacity(k.arm.n());
    for b in 0..k.arm.n() {
        let i = *k.arm.body_inertia(b);
        if i.mass.is_nan() || i.mass <= 0.0 {
            return None;
        }
        let sh = skew(&i.h);
        let ic = i.ibar + sh * sh / i.mass;
        let rot = SpatialInertia {
            mass: 0.0,
            h: Vec3::zeros(),
            ibar: ic,
        };
        bodies.push((i, rot));
    }
    Some(bodies)
}

/// The inertia `a body + b rot`.
fn combine(body: &SpatialInertia, rot: &SpatialInertia, a: f64, b: f64) -> SpatialInertia {
    SpatialInertia {
        mass: a * body.mass,
        h: body.h * a,
        ibar: body.ibar * a + rot.ibar * b,
    }
}

/// `model` (a [`SpatialArm`]) with body `k`'s inertia from `inertia(k)`.
fn with_bodies(model: &Model, inertia: impl Fn(usize) -> SpatialInertia) -> Option<Model> {
    let k = model.kind::<SpatialArm>()?;
    let mut arm = k.arm.clone();
    for b in 0..arm.n() {
        arm = arm.with_body_inertia(b, inertia(b));
    }
    let mut out = k.clone();
    out.arm = arm;
    Some(Model::new(out))
}

/// What one identification after a trial found (the summary's `identification` of a trial).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentReport {
    /// Ticks used so far (all trials).
    pub ticks: usize,
    /// Weighted RMS torque residual of the nominal model, fraction of the torque ranges.
    pub residual_nominal: f64,
    /// The same of the model in use before this trial's identification.
    pub residual_in_use: f64,
    /// The same of the fit.
    pub residual_fit: Option<f64>,
    /// Whether the fit replaced the model in use (the next trial runs on it).
    pub adopted: bool,
    /// Total moving mass of the model in use after this identification over the nominal's.
    pub mass_ratio: f64,
    /// Armature identified per joint, kg m^2 (the model in use after this identification).
    pub armature: Vec<f64>,
    /// Coulomb friction identified per joint, N m.
    pub coulomb: Vec<f64>,
    /// Viscous friction identified per joint, N m s/rad.
    pub viscous: Vec<f64>,
    /// Why no fit was made or kept, if none was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A fitted parameter set and its model.
#[derive(Debug, Clone)]
struct Fit {
    params: Vec<f64>,
    model: Model,
}

/// The identification of one run: the nominal model, the equations of every trial's ticks,
/// and the model in use.
#[derive(Debug, Clone)]
pub struct Identifier {
    nominal: Model,
    /// Per body its nominal inertia and rotational inertia about its centre of mass.
    bodies: Vec<(SpatialInertia, SpatialInertia)>,
    n: usize,
    dt: f64,
    /// Nominal parameters: rigid, then armature, Coulomb, viscous per joint.
    prior: Vec<f64>,
    /// Per rigid parameter, the model with that parameter 1 and all others 0 (one body's
    /// nominal inertia, or its rotational inertia about its centre of mass, alone).
    units: Vec<Model>,
    /// `1 / tau_max_i`.
    weights: [f64; MAX_DOF],
    ticks: Vec<Tick>,
    /// Normal equations `Y^T W^2 Y`, `Y^T W^2 tau` of the ticks so far.
    yty: DMatrix<f64>,
    ytt: DVector<f64>,
    in_use: Option<Fit>,
}

impl Identifier {
    /// The identification of `model` (the controller's nominal one) at the tick period `dt`;
    /// `None` for a kind it cannot parameterise (module docs).
    pub fn new(model: &Model, dt: f64) -> Option<Self> {
        Self::build(model, dt)
    }

    fn build(model: &Model, dt: f64) -> Option<Self> {
        if !(model.gen_are_joints() && model.input_is_identity() && model.n() == model.m()) {
            return None;
        }
        if !(dt.is_finite() && dt > 0.0) {
            return None;
        }
        let bodies = nominal_bodies(model)?;
        let n = model.n();
        let mut units = Vec::with_capacity(PER_BODY * n);
        let mut rigid = Vec::with_capacity(PER_BODY * n);
        for b in 0..n {
            for (j, prior) in [(0, 1.0), (1, 0.0)] {
                let one = |k: usize| {
                    if k != b {
                        SpatialInertia::ZERO
                    } else if j == 0 {
                        bodies[k].0
                    } else {
                        bodies[k].1
                    }
                };
                units.push(with_bodies(model, one)?);
                rigid.push(prior);
            }
        }
        let mut weights = [0.0; MAX_DOF];
        for (i, w) in weights.iter_mut().enumerate().take(n) {
            let range = model.tau_max()[i].abs().max(model.tau_min()[i].abs());
            *w = if range > 0.0 { 1.0 / range } else { 0.0 };
        }
        let mut prior = rigid;
        prior.extend(std::iter::repeat_n(0.0, 3 * n));
        let p = prior.len();
        Some(Self {
            nominal: model.clone(),
            bodies,
            n,
            dt,
            prior,
            units,
            weights,
            ticks: Vec::new(),
            yty: DMatrix::zeros(p, p),
            ytt: DVector::zeros(p),
            in_use: None,
        })
    }

    /// The model the trials run on: the last one adopted, or the nominal one.
    pub fn model(&self) -> &Model {
        self.in_use.as_ref().map_or(&self.nominal, |f| &f.model)
    }

    /// Whether a fit has replaced the nominal model.
    pub fn adopted(&self) -> bool {
        self.in_use.is_some()
    }

    /// Adds a trial's ticks (module docs: which are used), refits on all trials so far and
    /// applies the rule; returns the report and, when the fit was adopted, its model.
    pub fn add_trial(&mut self, log: &TrialLog) -> (IdentReport, Option<Model>) {
        self.add_ticks(log);
        let residual_nominal = self.residual(&self.nominal);
        let residual_in_use = self.residual(self.model());
        let mut report = IdentReport {
            ticks: self.ticks.len(),
            residual_nominal,
            residual_in_use,
            residual_fit: None,
            adopted: false,
            mass_ratio: 1.0,
            armature: Vec::new(),
            coulomb: Vec::new(),
            viscous: Vec::new(),
            note: None,
        };
        let mut adopted = None;
        if self.ticks.len() < 2 {
            report.note = Some("no ticks to identify from".into());
        } else if residual_in_use.is_nan() || residual_in_use <= RESIDUAL_FLOOR {
            report.note = Some(format!(
                "the model in use explains the torques within {residual_in_use:.2e} of their \
                 ranges (floor {RESIDUAL_FLOOR:.0e}): kept"
            ));
        } else {
            match self.fit() {
                Ok(fit) => {
                    let r = self.residual(&fit.model);
                    report.residual_fit = Some(r);
                    if r * r <= (1.0 - EXPLAINED) * residual_in_use * residual_in_use {
                        report.adopted = true;
                        adopted = Some(fit.model.clone());
                        self.in_use = Some(fit);
                    } else {
                        report.note = Some(format!(
                            "the fit leaves {r:.2e} of {residual_in_use:.2e}: not enough of the \
                             residual is the model's (noise, or what the parameters cannot \
                             express): kept"
                        ));
                    }
                }
                Err(why) => report.note = Some(why),
            }
        }
        self.describe(&mut report);
        (report, adopted)
    }

    /// The model in use's mass ratio and drives, into `report`.
    fn describe(&self, report: &mut IdentReport) {
        let n = self.n;
        let params = self.in_use.as_ref().map_or(&self.prior, |f| &f.params);
        let rigid = PER_BODY * n;
        let mass = |p: &[f64]| {
            (0..n)
                .map(|b| p[PER_BODY * b] * self.bodies[b].0.mass)
                .sum::<f64>()
        };
        let m0 = mass(&self.prior);
        report.mass_ratio = if m0 > 0.0 { mass(params) / m0 } else { 1.0 };
        report.armature = params[rigid..rigid + n].to_vec();
        report.coulomb = params[rigid + n..rigid + 2 * n].to_vec();
        report.viscous = params[rigid + 2 * n..rigid + 3 * n].to_vec();
    }

    /// The ticks of `log` that are used, appended, and their normal equations added.
    fn add_ticks(&mut self, log: &TrialLog) {
        let n = self.n;
        let p = self.prior.len();
        let mut y = DMatrix::<f64>::zeros(n, p);
        let first = self.ticks.len();
        for w in log.samples().windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if a.skip || b.skip || (b.t - a.t - self.dt).abs() > 0.25 * self.dt {
                continue;
            }
            let mut t = Tick {
                q: [0.0; MAX_DOF],
                qd: [0.0; MAX_DOF],
                qdd: [0.0; MAX_DOF],
                tau: b.tau,
            };
            for i in 0..n {
                t.q[i] = 0.5 * (a.q[i] + b.q[i]);
                t.qd[i] = 0.5 * (a.qd[i] + b.qd[i]);
                t.qdd[i] = (b.qd[i] - a.qd[i]) / self.dt;
            }
            let ok = (0..n).all(|i| {
                t.q[i].is_finite()
                    && t.qd[i].is_finite()
                    && t.qdd[i].is_finite()
                    && t.tau[i].is_finite()
            });
            if ok && self.regressor(&t, &mut y) {
                self.ticks.push(t);
            }
        }
        for t in &self.ticks[first..] {
            if !self.regressor(t, &mut y) {
                continue;
            }
            for i in 0..n {
                let w2 = self.weights[i] * self.weights[i];
                for j in 0..p {
                    let yij = y[(i, j)];
                    if yij == 0.0 {
                        continue;
                    }
                    self.ytt[j] += w2 * yij * t.tau[i];
                    for k in 0..p {
                        self.yty[(j, k)] += w2 * yij * y[(i, k)];
                    }
                }
            }
        }
    }

    /// The regressor `Y` (`n x p`) of tick `t`: rigid columns by linearity (the unit models'
    /// inverse dynamics), then armature, Coulomb and viscous columns. `false` if the inverse
    /// dynamics failed.
    fn regressor(&self, t: &Tick, y: &mut DMatrix<f64>) -> bool {
        let n = self.n;
        let rigid = self.units.len();
        let mut col = [0.0; MAX_DOF];
        for (j, unit) in self.units.iter().enumerate() {
            if unit
                .inverse_dynamics(&t.q, &t.qd, &t.qdd, 1.0, 0.0, &mut col)
                .is_err()
            {
                return false;
            }
            for i in 0..n {
                y[(i, j)] = col[i];
            }
        }
        for i in 0..n {
            for k in 0..n {
                y[(i, rigid + k)] = 0.0;
                y[(i, rigid + n + k)] = 0.0;
                y[(i, rigid + 2 * n + k)] = 0.0;
            }
            y[(i, rigid + i)] = t.qdd[i];
            y[(i, rigid + n + i)] = friction_sign(t.qd[i]);
            y[(i, rigid + 2 * n + i)] = t.qd[i];
        }
        true
    }

    /// Weighted RMS torque residual of `model` over the ticks, fraction of the torque ranges.
    fn residual(&self, model: &Model) -> f64 {
        let n = self.n;
        let (mut sum, mut count) = (0.0, 0usize);
        let mut tau = [0.0; MAX_DOF];
        for t in &self.ticks {
            if model
                .inverse_dynamics(&t.q, &t.qd, &t.qdd, 1.0, 0.0, &mut tau)
                .is_err()
            {
                return f64::INFINITY;
            }
            for i in 0..n {
                let r = self.weights[i] * (t.tau[i] - tau[i]);
                sum += r * r;
                count += 1;
            }
        }
        if count == 0 {
            0.0
        } else {
            (sum / count as f64).sqrt()
        }
    }

    /// The ridge fit toward the prior, more ridge until it is physically consistent. The
    /// drives' parameters are kept non-negative as an active set: one that comes out negative
    /// is held at zero and the rest fitted again.
    fn fit(&self) -> Result<Fit, String> {
        let p = self.prior.len();
        let rigid = self.units.len();
        let scale = (0..p).map(|j| self.yty[(j, j)]).fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return Err("the ticks excite no parameter".into());
        }
        let mut ridge = RIDGE;
        let mut why = String::new();
        for _ in 0..MAX_RIDGE_STEPS {
            let mut held = vec![false; p];
            let mut params = Vec::new();
            for _ in 0..=(p - rigid) {
                let mut a = self.yty.clone();
                let mut b = self.ytt.clone();
                for j in 0..p {
                    if held[j] {
                        for k in 0..p {
                            a[(j, k)] = 0.0;
                            a[(k, j)] = 0.0;
                        }
                        a[(j, j)] = 1.0;
                        b[j] = 0.0;
                        continue;
                    }
                    let l = ridge * self.yty[(j, j)] + RIDGE_FLOOR * scale;
                    a[(j, j)] += l;
                    b[j] += l * self.prior[j];
                }
                let Some(chol) = a.cholesky() else {
                    params.clear();
                    why = "the normal equations are singular".into();
                    break;
                };
                params = chol.solve(&b).iter().copied().collect();
                let negative: Vec<usize> = (rigid..p).filter(|&j| params[j] < 0.0).collect();
                if negative.is_empty() {
                    break;
                }
                for j in negative {
                    held[j] = true;
                }
            }
            if !params.is_empty() {
                match self.model_of(&params) {
                    Ok(model) => return Ok(Fit { params, model }),
                    Err(e) => why = e,
                }
            }
            ridge *= 10.0;
        }
        Err(format!("no physically consistent fit: {why}"))
    }

    /// The model of a full parameter vector.
    fn model_of(&self, params: &[f64]) -> Result<Model, String> {
        let n = self.n;
        let rigid = PER_BODY * n;
        for b in 0..n {
            let (a, r) = (params[PER_BODY * b], params[PER_BODY * b + 1]);
            if !(a > 0.0 && a + r > 0.0) {
                return Err(format!(
                    "body {b}: scale {a:.3} of its inertia, {:.3} of its rotational inertia (not \
                     positive)",
                    a + r
                ));
            }
        }
        let inner = with_bodies(&self.nominal, |b| {
            let (body, rot) = &self.bodies[b];
            combine(body, rot, params[PER_BODY * b], params[PER_BODY * b + 1])
        })
        .ok_or("the model is not a 3D arm")?;
        let mut drives = Drives::NONE;
        for i in 0..n {
            let (a, c, v) = (
                params[rigid + i],
                params[rigid + n + i],
                params[rigid + 2 * n + i],
            );
            if !(a >= -1e-9 && c >= -1e-9 && v >= -1e-9) {
                return Err(format!(
                    "joint {i}: armature {a:.3e}, Coulomb {c:.3e}, viscous {v:.3e} (negative)"
                ));
            }
            drives.armature[i] = a.max(0.0);
            drives.coulomb[i] = c.max(0.0);
            drives.viscous[i] = v.max(0.0);
        }
        WithDrives::model(inner, drives).ok_or_else(|| "drives on a kind without joints".into())
    }
}
