//! The paper's dual arm: two planar 3-link arms rigidly holding one payload (Table 1), with the
//! conventions we fix for the paper's scenario (its Table 1 leaves the geometry partly open):
//!
//! - vertical plane, gravity along `-y`; arm bases at `(-b0, 0)` (left) and `(+b0, 0)` (right);
//! - payload: uniform rod of length `Lo`, mass `mo`, inertia `mo Lo^2 / 12`, centre at
//!   `X = (x, y, phi)`; grasp points at centre `-/+ (Lo/2)(cos phi, sin phi)`, left arm on the
//!   minus side;
//! - link 3 of each arm is collinear with the payload axis: the left arm's points along `+axis`
//!   into the left grasp (absolute angle `phi`), the right arm's along `-axis` (angle
//!   `phi + pi`), so each arm's kinematic tool point at `L3 + Lo/2` along link 3 is the payload
//!   centre;
//! - `q1` absolute from `+x`, `q2, q3` relative; elbows outward (`q2 < 0` left, `q2 > 0` right).
//!
//! Generalized coordinates are the payload pose `X` (the system has 3 degrees of freedom, 6
//! actuators). With `J_a` the 3x3 Jacobian of arm `a`'s tool pose, `q_a' = J_a^-1 X'` and by
//! the chain rule of Lagrange's equations for `q_a = IK_a(X)`:
//!
//! `Mo Xdd + Go + sum_a J_a^-T ID_a(q_a, qd_a, qdd_a) = [J_L^-T, J_R^-T] tau`,
//!
//! so `B(X) = [J_L^-T, J_R^-T]` (3x6) and the generalized inverse dynamics is the left side.
//! Fixed-size nalgebra matrices throughout; nothing allocates.
//!
//! Forward dynamics (the plant's RK4 stages) costs one pose's arm states (inverse kinematics,
//! link sines and cosines, `J_a^-1`: most of the time, in `atan2` and `sin_cos`), the bias
//! `h(X, Xd)` (one inverse dynamics) and `M(X)` (three at-rest columns, without the velocity
//! and gravity terms that vanish there), then a 3x3 Cholesky solve. A [`DualArmCache`] keeps
//! the last pose's arm states, so the plant's sample, diagnostics, energy and next first stage
//! at one pose share one evaluation. Both keep the bits of the plain evaluation; a closed-form
//! `M` or trig-free kinematics would be cheaper still but change the last bits.

use super::chain::{Chain, Link, MAX_LINKS, Trig};
use super::coeffs::{MAX_DOF, PathCoeffs};
use super::kinematics::{KinematicsError, TwoLinkTrig, two_link_ik_trig, wrap_angle};
use nalgebra::{Matrix3, Vector3};

/// Physical parameters of the dual arm (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct DualArmParams {
    /// Link lengths `L1, L2, L3` of each arm, m.
    pub lengths: [f64; 3],
    /// Link masses `m1, m2, m3` of each arm, kg.
    pub masses: [f64; 3],
    /// Scale on each link's inertia about its centre (1 = uniform rod).
    pub inertia_scale: f64,
    /// Payload length `Lo`, m.
    pub payload_length: f64,
    /// Payload mass `mo`, kg.
    pub payload_mass: f64,
    /// Distance of each base from the origin `b0`, m.
    pub base_offset: f64,
    /// Torque limits `+-tau_max` per arm joint, N m.
    pub tau_max: [f64; 3],
    /// Gravity, m/s^2 (along `-y`).
    pub gravity: f64,
}

impl DualArmParams {
    /// Table 1 of the paper.
    pub fn paper() -> Self {
        Self {
            lengths: [0.5, 0.6, 0.3],
            masses: [1.0, 1.0, 0.3],
            inertia_scale: 1.0,
            payload_length: 0.2,
            payload_mass: 1.0,
            base_offset: 0.7,
            tau_max: [70.0, 50.0, 20.0],
            gravity: 9.81,
        }
    }
}

/// The dual-arm model.
#[derive(Debug, Clone, PartialEq)]
pub struct DualArm {
    /// Parameters it was built from.
    pub params: DualArmParams,
    /// Left and right arm chains (tool point = payload centre).
    pub arms: [Chain; 2],
    /// `theta3 = phi + offset[a]`.
    pub theta_offset: [f64; 2],
    /// Elbow sign of each arm.
    pub elbow: [f64; 2],
    /// Lower torque limits (left arm joints 1-3, then right arm).
    pub tau_min: [f64; 6],
    /// Upper torque limits.
    pub tau_max: [f64; 6],
    payload_inertia: f64,
}

/// The last payload pose's arm states ([`DualArm::forward_dynamics_cached`],
/// [`DualArm::joints_from_pose_cached`], [`DualArm::energy_cached`]): both arms' inverse
/// kinematics, link sines and cosines and inverse Jacobians depend on the pose alone and are
/// most of a forward-dynamics evaluation, and the plant asks for them at the same pose up to
/// four times per tick (the sample, the diagnostics, the energy, the next tick's first RK4
/// stage). Keyed by the pose's bits, so a hit returns exactly what a fresh evaluation would.
#[derive(Debug, Clone, Copy, Default)]
pub struct DualArmCache {
    /// The bits of the pose `states` belong to (`None`: they belong to none).
    pose: Option<[u64; 3]>,
    /// Both arms' states, written in place (a fresh pair moved in was a 544-byte copy, a
    /// tenth of the plant's tick).
    states: [ArmState; 2],
    /// Both arms' joint angles at the cached pose, once asked for (the sample, the
    /// diagnostics and the energy share them; the dynamics need only the sines and cosines).
    angles: Option<[[f64; MAX_LINKS]; 2]>,
}

/// Per-arm kinematic state at a pose.
#[derive(Debug, Clone, Copy, Default)]
struct ArmState {
    /// The inverse kinematics of the first two links, algebraic: the angles follow from it
    /// on demand ([`ArmState::q`]), the dynamics need only `trig`.
    ik: TwoLinkTrig,
    /// Absolute angle of the last link.
    th3: f64,
    /// The link angles' sines and cosines (shared by the Jacobian and every dynamics call),
    /// from `ik` and `th3` without trigonometric calls but the last link's one.
    trig: Trig,
    /// `J^-1`.
    jinv: Matrix3<f64>,
}

impl ArmState {
    /// The joint angles of [`DualArm::arm_ik`], bit for bit.
    fn angles(ik: &TwoLinkTrig, th3: f64) -> [f64; MAX_LINKS] {
        let (q1, q2) = ik.angles();
        let mut q = [0.0; MAX_LINKS];
        q[0] = q1;
        q[1] = q2;
        q[2] = wrap_angle(th3 - q1 - q2);
        q
    }

    /// The joint angles.
    fn q(&self) -> [f64; MAX_LINKS] {
        Self::angles(&self.ik, self.th3)
    }
}

const ARM_NAMES: [&str; 2] = ["left", "right"];

impl DualArm {
    /// Build the model.
    pub fn new(params: DualArmParams) -> Self {
        let [l1, l2, l3] = params.lengths;
        let [m1, m2, m3] = params.masses;
        let scale = params.inertia_scale;
        let rod = |l: f64, m: f64| {
            let r = Link::rod(l, m);
            Link {
                inertia: r.inertia * scale,
                ..r
            }
        };
        let links = [rod(l1, m1), rod(l2, m2), rod(l3, m3)];
        let tool = l3 + 0.5 * params.payload_length;
        let b0 = params.base_offset;
        let g = params.gravity;
        // Chain::new only fails for 0 or > MAX_LINKS links; 3 is always fine.
        let left = Chain {
            n: 3,
            links: pad(&links),
            base: [-b0, 0.0],
            tool,
            gravity: g,
        };
        let right = Chain {
            base: [b0, 0.0],
            ..left
        };
        let t = params.tau_max;
        let tau_max = [t[0], t[1], t[2], t[0], t[1], t[2]];
        let tau_min = tau_max.map(|v| -v);
        let payload_inertia =
            params.payload_mass * params.payload_length * params.payload_length / 12.0;
        Self {
            params,
            arms: [left, right],
            theta_offset: [0.0, std::f64::consts::PI],
            elbow: [-1.0, 1.0],
            tau_min,
            tau_max,
            payload_inertia,
        }
    }

    /// The paper's system (Table 1).
    pub fn paper() -> Self {
        Self::new(DualArmParams::paper())
    }

    /// Wrist (joint 3) position of arm `a` (0 left, 1 right) for payload pose `x`.
    pub fn wrist(&self, a: usize, x: &[f64]) -> [f64; 2] {
        let (st, ct) = (x[2] + self.theta_offset[a]).sin_cos();
        [x[0] - self.arms[a].tool * ct, x[1] - self.arms[a].tool * st]
    }

    /// Inverse kinematics of one arm for payload pose `x`.
    fn arm_ik(&self, a: usize, x: &[f64], s: f64) -> Result<[f64; MAX_LINKS], KinematicsError> {
        let (ik, th3, _) = self.arm_ik_trig(a, x, s)?;
        Ok(ArmState::angles(&ik, th3))
    }

    /// The inverse kinematics of arm `a` at pose `x` in algebraic form, the last link's
    /// absolute angle and its sine and cosine.
    fn arm_ik_trig(
        &self,
        a: usize,
        x: &[f64],
        s: f64,
    ) -> Result<(TwoLinkTrig, f64, (f64, f64)), KinematicsError> {
        let ch = &self.arms[a];
        let th3 = x[2] + self.theta_offset[a];
        let (st, ct) = th3.sin_cos();
        let wrist = [x[0] - ch.tool * ct, x[1] - ch.tool * st];
        let ik = two_link_ik_trig(
            ch.base,
            wrist,
            ch.links[0].length,
            ch.links[1].length,
            self.elbow[a],
        )
        .map_err(|f| f.at(ARM_NAMES[a], [x[0], x[1], x[2]], s))?;
        Ok((ik, th3, (st, ct)))
    }

    /// Both arms' states at pose `x`, into `states` (returning them by value was a 544-byte
    /// copy).
    fn arm_states_into(
        &self,
        x: &[f64],
        s: f64,
        states: &mut [ArmState; 2],
    ) -> Result<(), KinematicsError> {
        for (a, st) in states.iter_mut().enumerate() {
            self.arm_state_into(a, x, s, st)?;
        }
        Ok(())
    }

    /// Arm `a`'s kinematic state at pose `x`, written into `out` (its sines and cosines
    /// beyond the third link stay as they are: zero): the same angles as
    /// [`DualArm::arm_ik`], their sines and cosines by algebra (one `sin_cos` per arm instead
    /// of three `atan2` and three `sin_cos`), the Jacobian and its inverse. Written in place:
    /// moving a fresh state in copies 272 bytes.
    fn arm_state_into(
        &self,
        a: usize,
        x: &[f64],
        s: f64,
        out: &mut ArmState,
    ) -> Result<(), KinematicsError> {
        let (ik, th3, (st, ct)) = self.arm_ik_trig(a, x, s)?;
        let trig = &mut out.trig;
        trig.sin[0] = ik.s1;
        trig.cos[0] = ik.c1;
        // theta_2 = q1 + q2.
        trig.sin[1] = ik.s1 * ik.c2 + ik.c1 * ik.s2;
        trig.cos[1] = ik.c1 * ik.c2 - ik.s1 * ik.s2;
        // theta_3 = q1 + q2 + q3 = th3 (the wrap of q3 is a whole turn).
        trig.sin[2] = st;
        trig.cos[2] = ct;
        let mut jac = [[0.0; MAX_LINKS]; 3];
        self.arms[a].tool_jacobian_trig(trig, &mut jac);
        let j = Matrix3::from_fn(|r, c| jac[r][c]);
        match j.try_inverse() {
            Some(jinv) => {
                (out.ik, out.th3, out.jinv) = (ik, th3, jinv);
                Ok(())
            }
            None => Err(KinematicsError::Singular {
                arm: ARM_NAMES[a],
                pose: [x[0], x[1], x[2]],
                s,
                sin_q2: ik.s2,
            }),
        }
    }

    /// Both arms' states at pose `x` (errors carry `s = NaN`), from `cache` when it holds
    /// this very pose.
    fn arm_states_cached<'c>(
        &self,
        x: &[f64],
        cache: &'c mut DualArmCache,
    ) -> Result<&'c [ArmState; 2], KinematicsError> {
        let key = [x[0].to_bits(), x[1].to_bits(), x[2].to_bits()];
        if cache.pose != Some(key) {
            cache.pose = None;
            cache.angles = None;
            self.arm_states_into(x, f64::NAN, &mut cache.states)?;
            cache.pose = Some(key);
        }
        Ok(&cache.states)
    }

    /// Both arms' joint angles (left `q1..q3`, right `q1..q3`) for payload pose `x`.
    pub fn inverse_kinematics(
        &self,
        x: &[f64],
        s: f64,
        q: &mut [f64],
    ) -> Result<(), KinematicsError> {
        for a in 0..2 {
            let qa = self.arm_ik(a, x, s)?;
            q[3 * a..3 * a + 3].copy_from_slice(&qa[..3]);
        }
        Ok(())
    }

    /// Joint positions and rates of both arms for pose `x` and pose rate `xd`.
    pub fn joints_from_pose(
        &self,
        x: &[f64],
        xd: &[f64],
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.joints_from_pose_cached(x, xd, &mut DualArmCache::default(), q, qd)
    }

    /// [`DualArm::joints_from_pose`] with the arm states from (or into) `cache`.
    pub fn joints_from_pose_cached(
        &self,
        x: &[f64],
        xd: &[f64],
        cache: &mut DualArmCache,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let v = Vector3::new(xd[0], xd[1], xd[2]);
        let states = *self.arm_states_cached(x, cache)?;
        let angles = *cache
            .angles
            .get_or_insert_with(|| [states[0].q(), states[1].q()]);
        for (a, st) in states.iter().enumerate() {
            let w = st.jinv * v;
            q[3 * a..3 * a + 3].copy_from_slice(&angles[a][..3]);
            qd[3 * a..3 * a + 3].copy_from_slice(w.as_slice());
        }
        Ok(())
    }

    /// Payload pose and rate from the measured joints, by forward kinematics of the left arm's
    /// grasp (with the rigid grasp both arms agree; a real system might average them).
    pub fn pose_from_joints(&self, q: &[f64], qd: &[f64], x: &mut [f64], xd: &mut [f64]) {
        let ch = &self.arms[0];
        let pose = ch.tool_pose(&q[..3]);
        let (v, _) = ch.tool_rates(&q[..3], &qd[..3]);
        x[0] = pose.p[0];
        x[1] = pose.p[1];
        x[2] = wrap_angle(pose.theta - self.theta_offset[0]);
        xd[..3].copy_from_slice(&v);
    }

    /// Generalized inverse dynamics `Mo xdd + gs Go + sum_a J_a^-T ID_a` at pose `x`.
    pub fn inverse_dynamics(
        &self,
        x: &[f64],
        xd: &[f64],
        xdd: &[f64],
        gravity_scale: f64,
        s: f64,
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let mut states = [ArmState::default(); 2];
        self.arm_states_into(x, s, &mut states)?;
        let r = self.inverse_dynamics_with(&states, x, xd, xdd, gravity_scale);
        out[..3].copy_from_slice(r.as_slice());
        Ok(())
    }

    fn inverse_dynamics_with(
        &self,
        states: &[ArmState; 2],
        _x: &[f64],
        xd: &[f64],
        xdd: &[f64],
        gravity_scale: f64,
    ) -> Vector3<f64> {
        let mo = self.params.payload_mass;
        let mut total = Vector3::new(
            mo * xdd[0],
            mo * xdd[1] + gravity_scale * mo * self.params.gravity,
            self.payload_inertia * xdd[2],
        );
        let v = Vector3::new(xd[0], xd[1], xd[2]);
        let acc = Vector3::new(xdd[0], xdd[1], xdd[2]);
        // At rest (two of the path coefficients' three calls) the joint rates and the bias
        // acceleration are zero: skipped. Bit for bit the computed ones: the rates' zeros may
        // carry a sign, but every use adds them to `+0.0` first, which drops it.
        let at_rest = xd[..3].iter().all(|&r| r == 0.0);
        for (a, st) in states.iter().enumerate() {
            let (qd_arr, bias) = if at_rest {
                ([0.0; 3], [0.0; 3])
            } else {
                let qd = st.jinv * v;
                let qd_arr = [qd[0], qd[1], qd[2]];
                (qd_arr, self.arms[a].tool_rates_trig(&st.trig, &qd_arr).1)
            };
            let qdd = st.jinv * (acc - Vector3::from(bias));
            let mut tau = [0.0; MAX_LINKS];
            self.arms[a].rnea_trig(
                &st.trig,
                &qd_arr,
                &[qdd[0], qdd[1], qdd[2]],
                gravity_scale,
                &mut tau,
            );
            total += st.jinv.transpose() * Vector3::new(tau[0], tau[1], tau[2]);
        }
        total
    }

    /// The generalized mass matrix `M(X) = Mo + sum_a J_a^-T M_a(q_a) J_a^-1`: each arm's
    /// joint-space mass matrix in closed form ([`Chain::mass_matrix_trig`]) mapped through its
    /// grasp Jacobian. The same matrix as the inverse dynamics at rest without gravity for
    /// `Xdd = e_j` ([`DualArm::inverse_dynamics_with`]`(states, x, 0, e_j, 0)`, column `j`) up
    /// to rounding, at a fraction of the cost of those three calls.
    fn mass_matrix(&self, states: &[ArmState; 2]) -> Matrix3<f64> {
        let mo = self.params.payload_mass;
        let mut m = Matrix3::from_diagonal(&Vector3::new(mo, mo, self.payload_inertia));
        for (a, st) in states.iter().enumerate() {
            // Both chains have three links by construction (`DualArm::new`).
            if let Some(ma) = self.arms[a].mass_matrix_trig::<3>(&st.trig) {
                let ma = Matrix3::from_fn(|r, c| ma[r][c]);
                m += st.jinv.transpose() * ma * st.jinv;
            }
        }
        m
    }

    fn fill_input_matrix(states: &[ArmState; 2], b: &mut [[f64; MAX_DOF]; MAX_DOF]) {
        for (a, st) in states.iter().enumerate() {
            let g = st.jinv.transpose();
            for r in 0..3 {
                for c in 0..3 {
                    b[r][3 * a + c] = g[(r, c)];
                }
            }
        }
    }

    /// `B(X) = [J_L^-T, J_R^-T]`.
    pub fn input_matrix(
        &self,
        x: &[f64],
        s: f64,
        b: &mut [[f64; MAX_DOF]; MAX_DOF],
    ) -> Result<(), KinematicsError> {
        let mut states = [ArmState::default(); 2];
        self.arm_states_into(x, s, &mut states)?;
        Self::fill_input_matrix(&states, b);
        Ok(())
    }

    /// `c, d, e, B` of equation (7) for path point `x = f(s)`, `dx = f'`, `ddx = f''`, with
    /// one inverse kinematics per arm shared by the three inverse-dynamics calls.
    pub fn path_coeffs(
        &self,
        x: &[f64],
        dx: &[f64],
        ddx: &[f64],
        s: f64,
        out: &mut PathCoeffs,
    ) -> Result<(), KinematicsError> {
        let mut states = [ArmState::default(); 2];
        self.arm_states_into(x, s, &mut states)?;
        let z = [0.0; 3];
        let c = self.inverse_dynamics_with(&states, x, &z, dx, 0.0);
        let d = self.inverse_dynamics_with(&states, x, dx, ddx, 0.0);
        let e = self.inverse_dynamics_with(&states, x, &z, &z, 1.0);
        out.n = 3;
        out.m = 6;
        out.c[..3].copy_from_slice(c.as_slice());
        out.d[..3].copy_from_slice(d.as_slice());
        out.e[..3].copy_from_slice(e.as_slice());
        Self::fill_input_matrix(&states, &mut out.b);
        Ok(())
    }

    /// Forward dynamics of the payload pose: `xdd = M(X)^-1 (B tau - h(X, Xd))`.
    pub fn forward_dynamics(
        &self,
        x: &[f64],
        xd: &[f64],
        tau: &[f64],
        xdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.forward_dynamics_cached(x, xd, tau, &mut DualArmCache::default(), xdd)
    }

    /// [`DualArm::forward_dynamics`] with the arm states from (or into) `cache`.
    pub fn forward_dynamics_cached(
        &self,
        x: &[f64],
        xd: &[f64],
        tau: &[f64],
        cache: &mut DualArmCache,
        xdd: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let states = self.arm_states_cached(x, cache)?;
        let z = [0.0; 3];
        let bias = self.inverse_dynamics_with(states, x, xd, &z, 1.0);
        let m = self.mass_matrix(states);
        let mut b = [[0.0; MAX_DOF]; MAX_DOF];
        Self::fill_input_matrix(states, &mut b);
        let mut rhs = -bias;
        for r in 0..3 {
            for c in 0..6 {
                rhs[r] += b[r][c] * tau[c];
            }
        }
        let sol = m
            .cholesky()
            .map(|ch| ch.solve(&rhs))
            .ok_or(KinematicsError::NotFinite {
                what: "dual-arm mass matrix",
                s: f64::NAN,
            })?;
        if !sol.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::NotFinite {
                what: "dual-arm acceleration",
                s: f64::NAN,
            });
        }
        xdd[..3].copy_from_slice(sol.as_slice());
        Ok(())
    }

    /// Total mechanical energy (J): payload plus both arms, from link velocities directly (an
    /// independent check of the generalized dynamics).
    pub fn energy(&self, x: &[f64], xd: &[f64]) -> Result<f64, KinematicsError> {
        self.energy_cached(x, xd, &mut DualArmCache::default())
    }

    /// [`DualArm::energy`] with the arm states from (or into) `cache`.
    pub fn energy_cached(
        &self,
        x: &[f64],
        xd: &[f64],
        cache: &mut DualArmCache,
    ) -> Result<f64, KinematicsError> {
        let mo = self.params.payload_mass;
        let mut e = 0.5 * mo * (xd[0] * xd[0] + xd[1] * xd[1])
            + 0.5 * self.payload_inertia * xd[2] * xd[2]
            + mo * self.params.gravity * x[1];
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        self.joints_from_pose_cached(x, xd, cache, &mut q, &mut qd)?;
        for a in 0..2 {
            let (k, p) = self.arms[a].energy(&q[3 * a..3 * a + 3], &qd[3 * a..3 * a + 3]);
            e += k + p;
        }
        Ok(e)
    }

    /// Segment end points of both arms (base, elbow, wrist, grasp) for drawing.
    pub fn arm_points(&self, q: &[f64]) -> [[[f64; 2]; 4]; 2] {
        let mut out = [[[0.0; 2]; 4]; 2];
        for a in 0..2 {
            let (pts, _) = self.arms[a].joint_points(&q[3 * a..3 * a + 3]);
            out[a].copy_from_slice(&pts[..4]);
        }
        out
    }
}

fn pad(links: &[Link; 3]) -> [Link; MAX_LINKS] {
    let mut arr = [Link {
        length: 0.0,
        mass: 0.0,
        com: 0.0,
        inertia: 0.0,
    }; MAX_LINKS];
    arr[..3].copy_from_slice(links);
    arr
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Poses around the paper's workspace (both arms reach them away from singularities).
    fn poses() -> impl Iterator<Item = [f64; 3]> {
        (0..50).map(|i| {
            let t = i as f64 / 49.0;
            [
                -0.3 + 0.6 * t,
                0.6 + 0.3 * (7.0 * t).sin(),
                0.4 * (3.0 * t).cos(),
            ]
        })
    }

    /// The closed-form mass matrix gives the full inverse-dynamics columns up to rounding
    /// (relative to its largest entry), and the cached forward dynamics (a hit or a miss) the
    /// values of a fresh evaluation exactly.
    #[test]
    fn mass_matrix_and_cache_are_exact() {
        let d = DualArm::paper();
        let mut cache = DualArmCache::default();
        let mut checked = 0;
        let mut worst: f64 = 0.0;
        for x in poses() {
            let mut states = [ArmState::default(); 2];
            if d.arm_states_into(&x, 0.0, &mut states).is_err() {
                continue;
            }
            let m = d.mass_matrix(&states);
            let scale = m.abs().max();
            for j in 0..3 {
                let mut e = [0.0; 3];
                e[j] = 1.0;
                let col = d.inverse_dynamics_with(&states, &x, &[0.0; 3], &e, 0.0);
                for i in 0..3 {
                    let err = (m[(i, j)] - col[i]).abs() / scale;
                    worst = worst.max(err);
                    assert!(
                        err < 1e-13,
                        "pose {x:?}: M[{i}][{j}] {} vs {}",
                        m[(i, j)],
                        col[i]
                    );
                }
            }
            let xd = [0.3, -0.2, 0.5];
            let tau = [5.0, -3.0, 1.0, -4.0, 2.0, 0.5];
            let mut fresh = [0.0; 3];
            d.forward_dynamics(&x, &xd, &tau, &mut fresh)
                .expect("forward dynamics");
            for _ in 0..2 {
                let mut cached = [0.0; 3];
                d.forward_dynamics_cached(&x, &xd, &tau, &mut cache, &mut cached)
                    .expect("cached forward dynamics");
                assert_eq!(
                    cached.map(f64::to_bits),
                    fresh.map(f64::to_bits),
                    "pose {x:?}"
                );
            }
            checked += 1;
        }
        assert!(checked >= 40, "only {checked} poses reachable");
        eprintln!("closed-form mass matrix vs inverse-dynamics columns: {worst:e} relative");
    }

    /// The algebraic arm state agrees with the angles of the inverse kinematics: the same
    /// angles bit for bit, and sines and cosines within a few ulps of `sin_cos` of them.
    #[test]
    fn algebraic_trig_matches_the_angles() {
        let d = DualArm::paper();
        let mut checked = 0;
        let mut worst: f64 = 0.0;
        for x in poses() {
            for a in 0..2 {
                let mut st = ArmState::default();
                let (Ok(q), Ok(())) = (d.arm_ik(a, &x, 0.0), d.arm_state_into(a, &x, 0.0, &mut st))
                else {
                    continue;
                };
                assert_eq!(st.q().map(f64::to_bits), q.map(f64::to_bits), "pose {x:?}");
                let reference = d.arms[a].trig(&q);
                for k in 0..3 {
                    worst = worst
                        .max((st.trig.sin[k] - reference.sin[k]).abs())
                        .max((st.trig.cos[k] - reference.cos[k]).abs());
                }
                checked += 1;
            }
        }
        assert!(checked >= 80, "only {checked} arm poses reachable");
        assert!(worst < 1e-14, "sines and cosines differ by {worst:e}");
    }
}
