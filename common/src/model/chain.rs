//! A planar serial chain of revolute joints with rigid links: forward kinematics of a tool
//! point, its Jacobian, inverse dynamics by the recursive Newton-Euler algorithm, and energy.
//!
//! Conventions (the paper's scenario, see [`crate::model`]): the plane is vertical, gravity
//! `g` acts along `-y`; `q1` is absolute from `+x`, `q2..qn` are relative; the absolute angle of
//! link `k` is `theta_k = q1 + .. + qk`. Link `k` has length `L_k` (m), mass `m_k` (kg), its
//! centre of mass at `r_k` along the link (m) and inertia `I_k` about it (kg m^2). The tool point
//! lies on the last link's axis at `tool` (m) from the last joint (for the dual arm's grasp this
//! is longer than the link itself).
//!
//! Everything here works on fixed-size arrays and never allocates.
//!
//! The sines and cosines of the absolute link angles are most of the cost (a `sin_cos` per link
//! in every call: the dual arm's path dynamics made 42 of them per point, its forward dynamics
//! 26). [`Chain::trig`] computes them once per configuration and the `*_trig` forms take them;
//! the forms taking `q` compute the same values and call those, so both give the same bits.

/// Largest number of links of a chain.
pub const MAX_LINKS: usize = 8;

/// One rigid link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Length, m.
    pub length: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Distance of the centre of mass from the proximal joint, m.
    pub com: f64,
    /// Inertia about the centre of mass, kg m^2.
    pub inertia: f64,
}

impl Link {
    /// A uniform rod: centre of mass at mid-length, `I = m L^2 / 12`.
    pub fn rod(length: f64, mass: f64) -> Self {
        Self {
            length,
            mass,
            com: 0.5 * length,
            inertia: mass * length * length / 12.0,
        }
    }
}

/// A planar chain with its base position, tool point and gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    /// Number of links.
    pub n: usize,
    /// The links (first `n` used).
    pub links: [Link; MAX_LINKS],
    /// Base (first joint) position, m.
    pub base: [f64; 2],
    /// Tool point distance along the last link from the last joint, m.
    pub tool: f64,
    /// Gravity acceleration along `-y`, m/s^2.
    pub gravity: f64,
}

/// Sines and cosines of the absolute link angles of one configuration ([`Chain::trig`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Trig {
    /// `sin theta_k` (first `n` used).
    pub sin: [f64; MAX_LINKS],
    /// `cos theta_k` (first `n` used).
    pub cos: [f64; MAX_LINKS],
}

/// Tool pose: position and absolute angle of the last link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolPose {
    /// Tool point, m.
    pub p: [f64; 2],
    /// Absolute angle of the last link, rad.
    pub theta: f64,
}

#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

impl Chain {
    /// A chain of `links` (at most [`MAX_LINKS`]); returns `None` when there are too many or none.
    pub fn new(links: &[Link], base: [f64; 2], tool: f64, gravity: f64) -> Option<Self> {
        if links.is_empty() || links.len() > MAX_LINKS {
            return None;
        }
        let mut arr = [Link {
            length: 0.0,
            mass: 0.0,
            com: 0.0,
            inertia: 0.0,
        }; MAX_LINKS];
        arr[..links.len()].copy_from_slice(links);
        Some(Self {
            n: links.len(),
            links: arr,
            base,
            tool,
            gravity,
        })
    }

    /// Absolute link angles `theta_k = q1 + .. + qk`.
    #[inline]
    pub fn absolute_angles(&self, q: &[f64]) -> [f64; MAX_LINKS] {
        let mut th = [0.0; MAX_LINKS];
        let mut acc = 0.0;
        for k in 0..self.n {
            acc += q[k];
            th[k] = acc;
        }
        th
    }

    /// The sines and cosines of the absolute link angles at `q`.
    pub fn trig(&self, q: &[f64]) -> Trig {
        let th = self.absolute_angles(q);
        let mut t = Trig {
            sin: [0.0; MAX_LINKS],
            cos: [0.0; MAX_LINKS],
        };
        for k in 0..self.n {
            (t.sin[k], t.cos[k]) = th[k].sin_cos();
        }
        t
    }

    /// Joint positions `p_1 .. p_n` and the tool point.
    pub fn joint_points(&self, q: &[f64]) -> ([[f64; 2]; MAX_LINKS + 1], ToolPose) {
        let th = self.absolute_angles(q);
        let mut pts = [[0.0; 2]; MAX_LINKS + 1];
        pts[0] = self.base;
        for k in 0..self.n {
            let (s, c) = th[k].sin_cos();
            pts[k + 1] = [
                pts[k][0] + self.links[k].length * c,
                pts[k][1] + self.links[k].length * s,
            ];
        }
        let last = self.n - 1;
        let (s, c) = th[last].sin_cos();
        let tool = [pts[last][0] + self.tool * c, pts[last][1] + self.tool * s];
        (
            pts,
            ToolPose {
                p: tool,
                theta: th[last],
            },
        )
    }

    /// Forward kinematics of the tool point.
    pub fn tool_pose(&self, q: &[f64]) -> ToolPose {
        self.joint_points(q).1
    }

    /// Length used for kinematics of link `k` (the tool distance for the last one).
    #[inline]
    fn kin_length(&self, k: usize) -> f64 {
        if k + 1 == self.n {
            self.tool
        } else {
            self.links[k].length
        }
    }

    /// Tool velocity `(xdot, ydot, thetadot)` and the acceleration bias `Jdot qd`
    /// (tool acceleration at `qdd = 0`), for joint rates `qd`.
    pub fn tool_rates(&self, q: &[f64], qd: &[f64]) -> ([f64; 3], [f64; 3]) {
        self.tool_rates_trig(&self.trig(q), qd)
    }

    /// [`Chain::tool_rates`] from the configuration's [`Trig`].
    pub fn tool_rates_trig(&self, t: &Trig, qd: &[f64]) -> ([f64; 3], [f64; 3]) {
        let mut v = [0.0; 3];
        let mut bias = [0.0; 3];
        let mut w = 0.0;
        for k in 0..self.n {
            w += qd[k];
            let (s, c) = (t.sin[k], t.cos[k]);
            let l = self.kin_length(k);
            v[0] += -l * s * w;
            v[1] += l * c * w;
            bias[0] += -l * c * w * w;
            bias[1] += -l * s * w * w;
        }
        v[2] = w;
        (v, bias)
    }

    /// Jacobian column `j` of the tool pose `(x, y, theta)` with respect to `q_j`: the columns
    /// are written to `jac[row][col]` for `col < n`.
    pub fn tool_jacobian(&self, q: &[f64], jac: &mut [[f64; MAX_LINKS]; 3]) {
        self.tool_jacobian_trig(&self.trig(q), jac);
    }

    /// [`Chain::tool_jacobian`] from the configuration's [`Trig`].
    pub fn tool_jacobian_trig(&self, t: &Trig, jac: &mut [[f64; MAX_LINKS]; 3]) {
        // d p / d q_j = sum_{k >= j} l_k (-sin th_k, cos th_k).
        let mut sx = 0.0;
        let mut sy = 0.0;
        for k in (0..self.n).rev() {
            let (s, c) = (t.sin[k], t.cos[k]);
            let l = self.kin_length(k);
            sx += -l * s;
            sy += l * c;
            jac[0][k] = sx;
            jac[1][k] = sy;
            jac[2][k] = 1.0;
        }
    }

    /// Inverse dynamics (recursive Newton-Euler): joint torques for `q`, `qd`, `qdd`, with
    /// gravity scaled by `gravity_scale` (1 for the full model, 0 for inertial terms only).
    /// `tau[k]` is written for `k < n`.
    pub fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], gravity_scale: f64, tau: &mut [f64]) {
        self.rnea_trig(&self.trig(q), qd, qdd, gravity_scale, tau);
    }

    /// [`Chain::rnea`] from the configuration's [`Trig`].
    pub fn rnea_trig(
        &self,
        t: &Trig,
        qd: &[f64],
        qdd: &[f64],
        gravity_scale: f64,
        tau: &mut [f64],
    ) {
        // The dual arm's chains have three links: fixed-size scratch (nothing to clear beyond
        // them) and unrolled loops, the same operations in the same order.
        match self.n {
            3 => self.rnea_fixed::<3>(t, qd, qdd, gravity_scale, tau),
            _ => self.rnea_fixed::<MAX_LINKS>(t, qd, qdd, gravity_scale, tau),
        }
    }

    /// [`Chain::rnea_trig`] with scratch of `N >= n` links (the loops run over `n`; the
    /// compiler unrolls them where `N` is `n`).
    fn rnea_fixed<const N: usize>(
        &self,
        t: &Trig,
        qd: &[f64],
        qdd: &[f64],
        gravity_scale: f64,
        tau: &mut [f64],
    ) {
        let n = if N == self.n { N } else { self.n.min(N) };
        let mut a = [0.0; N];
        let mut e = [[0.0; 2]; N];
        let mut acc_com = [[0.0; 2]; N];
        // Gravity as a fictitious upward acceleration of the base.
        let mut acc_joint = [0.0, self.gravity * gravity_scale];
        let mut wk = 0.0;
        let mut ak = 0.0;
        for k in 0..n {
            wk += qd[k];
            ak += qdd[k];
            a[k] = ak;
            let (s, c) = (t.sin[k], t.cos[k]);
            e[k] = [c, s];
            let perp = [-s, c];
            let link = &self.links[k];
            let tang = |r: f64| {
                [
                    r * (ak * perp[0] - wk * wk * c),
                    r * (ak * perp[1] - wk * wk * s),
                ]
            };
            let ac = tang(link.com);
            acc_com[k] = [acc_joint[0] + ac[0], acc_joint[1] + ac[1]];
            let aj = tang(link.length);
            acc_joint = [acc_joint[0] + aj[0], acc_joint[1] + aj[1]];
        }
        // Backward: f = force on link k from link k-1 at joint k; nm = moment about joint k.
        let mut f_next = [0.0; 2];
        let mut n_next = 0.0;
        for k in (0..n).rev() {
            let link = &self.links[k];
            let fm = [link.mass * acc_com[k][0], link.mass * acc_com[k][1]];
            let f = [fm[0] + f_next[0], fm[1] + f_next[1]];
            let rc = [link.com * e[k][0], link.com * e[k][1]];
            let rl = [link.length * e[k][0], link.length * e[k][1]];
            let nm = link.inertia * a[k] + cross(rc, fm) + cross(rl, f_next) + n_next;
            tau[k] = nm;
            f_next = f;
            n_next = nm;
        }
    }

    /// The joint-space mass matrix at the pose of `t` for a chain of `N` links (`N` fixed at
    /// compile time so the sums unroll; `N` must be the chain's `n`, else `None`), in closed
    /// form (the planar composite-rigid-body sum): with `p_i` the joints and `c_k` the centres
    /// of mass, `M_ij = sum_{k >= max(i, j)} m_k (c_k - p_i) . (c_k - p_j) + I_k`.
    /// Equal to [`Chain::rnea_trig`] at rest without gravity for unit `qdd` (column by column)
    /// up to rounding, at a fraction of the cost of those `n` calls.
    pub fn mass_matrix_trig<const N: usize>(&self, t: &Trig) -> Option<[[f64; N]; N]> {
        if N != self.n || N > MAX_LINKS {
            return None;
        }
        let mut p = [[0.0; 2]; N];
        let mut c = [[0.0; 2]; N];
        let mut joint = self.base;
        for k in 0..N {
            let link = &self.links[k];
            let e = [t.cos[k], t.sin[k]];
            p[k] = joint;
            c[k] = [joint[0] + link.com * e[0], joint[1] + link.com * e[1]];
            joint = [joint[0] + link.length * e[0], joint[1] + link.length * e[1]];
        }
        let mut m = [[0.0; N]; N];
        for k in 0..N {
            let link = &self.links[k];
            for i in 0..=k {
                let ri = [c[k][0] - p[i][0], c[k][1] - p[i][1]];
                for j in i..=k {
                    let rj = [c[k][0] - p[j][0], c[k][1] - p[j][1]];
                    m[i][j] += link.mass * (ri[0] * rj[0] + ri[1] * rj[1]) + link.inertia;
                }
            }
        }
        for i in 0..N {
            for j in 0..i {
                m[i][j] = m[j][i];
            }
        }
        Some(m)
    }

    /// Kinetic and potential energy (J) at `q`, `qd`.
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> (f64, f64) {
        let th = self.absolute_angles(q);
        let mut joint = self.base;
        let mut vj = [0.0; 2];
        let mut w = 0.0;
        let mut kin = 0.0;
        let mut pot = 0.0;
        for k in 0..self.n {
            w += qd[k];
            let (s, c) = th[k].sin_cos();
            let link = &self.links[k];
            let vc = [vj[0] - link.com * s * w, vj[1] + link.com * c * w];
            let yc = joint[1] + link.com * s;
            kin += 0.5 * link.mass * (vc[0] * vc[0] + vc[1] * vc[1]) + 0.5 * link.inertia * w * w;
            pot += link.mass * self.gravity * yc;
            vj = [vj[0] - link.length * s * w, vj[1] + link.length * c * w];
            joint = [joint[0] + link.length * c, joint[1] + link.length * s];
        }
        (kin, pot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm3() -> Chain {
        Chain::new(
            &[
                Link::rod(0.5, 1.0),
                Link::rod(0.6, 1.0),
                Link::rod(0.3, 0.3),
            ],
            [-0.7, 0.0],
            0.4,
            9.81,
        )
        .expect("3 links")
    }

    /// d/dt of the energy equals the power of the joint torques: tau . qd = dE/dt
    /// along any motion (checked at a point by finite differences of a short motion).
    #[test]
    fn rnea_power_balance() {
        let ch = arm3();
        let q = [1.3, -0.4, -0.9];
        let qd = [0.7, -1.1, 0.5];
        let qdd = [2.0, 0.3, -1.5];
        let mut tau = [0.0; 3];
        ch.rnea(&q, &qd, &qdd, 1.0, &mut tau);
        let h = 1e-6;
        let state = |t: f64| {
            let mut qq = [0.0; 3];
            let mut vv = [0.0; 3];
            for k in 0..3 {
                qq[k] = q[k] + qd[k] * t + 0.5 * qdd[k] * t * t;
                vv[k] = qd[k] + qdd[k] * t;
            }
            let (kk, pp) = ch.energy(&qq, &vv);
            kk + pp
        };
        let de = (state(h) - state(-h)) / (2.0 * h);
        let power: f64 = (0..3).map(|k| tau[k] * qd[k]).sum();
        assert!(
            (de - power).abs() < 1e-6 * (1.0 + power.abs()),
            "dE/dt {de} vs power {power}"
        );
    }

    /// The mass matrix from RNEA columns is symmetric and gives the kinetic energy.
    #[test]
    fn mass_matrix_symmetric_and_energy() {
        let ch = arm3();
        let q = [0.4, 0.8, -1.2];
        let mut m = [[0.0; 3]; 3];
        for j in 0..3 {
            let mut e = [0.0; 3];
            e[j] = 1.0;
            let mut col = [0.0; 3];
            ch.rnea(&q, &[0.0; 3], &e, 0.0, &mut col);
            for i in 0..3 {
                m[i][j] = col[i];
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                assert!((m[i][j] - m[j][i]).abs() < 1e-12);
            }
        }
        let qd = [0.3, -0.2, 0.9];
        let mut quad = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                quad += 0.5 * qd[i] * m[i][j] * qd[j];
            }
        }
        let (kin, _) = ch.energy(&q, &qd);
        assert!((kin - quad).abs() < 1e-12);
    }

    /// Gravity torque is the gradient of the potential energy.
    #[test]
    fn gravity_is_potential_gradient() {
        let ch = arm3();
        let q = [1.1, -0.5, 0.2];
        let mut g = [0.0; 3];
        ch.rnea(&q, &[0.0; 3], &[0.0; 3], 1.0, &mut g);
        for j in 0..3 {
            let h = 1e-6;
            let mut qp = q;
            let mut qm = q;
            qp[j] += h;
            qm[j] -= h;
            let dv = (ch.energy(&qp, &[0.0; 3]).1 - ch.energy(&qm, &[0.0; 3]).1) / (2.0 * h);
            assert!(
                (dv - g[j]).abs() < 1e-7,
                "joint {j}: dV/dq {dv} vs g {}",
                g[j]
            );
        }
    }

    /// The closed-form mass matrix times `qdd` is the RNEA at rest without gravity.
    #[test]
    fn closed_form_mass_matrix_is_rnea_at_rest_without_gravity() {
        let ch = arm3();
        let mut worst: f64 = 0.0;
        for i in 0..100 {
            let t = i as f64;
            let q = [
                (0.7 * t).sin() * 3.0,
                (1.3 * t).cos() * 2.0,
                (0.4 * t).sin(),
            ];
            let qdd = [
                (2.1 * t).cos() * 5.0,
                (0.9 * t).sin(),
                -(1.7 * t).cos() * 3.0,
            ];
            let trig = ch.trig(&q);
            let mut full = [0.0; 3];
            ch.rnea_trig(&trig, &[0.0; 3], &qdd, 0.0, &mut full);
            let m = ch.mass_matrix_trig::<3>(&trig).expect("3 links");
            assert!(
                ch.mass_matrix_trig::<2>(&trig).is_none(),
                "wrong size refused"
            );
            let scale = full.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
            for r in 0..3 {
                let mq: f64 = (0..3).map(|c| m[r][c] * qdd[c]).sum();
                worst = worst.max((mq - full[r]).abs() / scale);
                assert_eq!(m[r][(r + 1) % 3], m[(r + 1) % 3][r], "symmetric");
            }
        }
        assert!(worst < 1e-13, "M qdd vs RNEA: {worst:e} relative");
    }

    #[test]
    fn jacobian_and_bias_match_finite_differences() {
        let ch = arm3();
        let q = [1.2, -0.6, -0.7];
        let qd = [0.9, 0.4, -1.3];
        let mut jac = [[0.0; MAX_LINKS]; 3];
        ch.tool_jacobian(&q, &mut jac);
        let (v, bias) = ch.tool_rates(&q, &qd);
        let h = 1e-6;
        let pose_at = |t: f64| {
            let qq = [q[0] + qd[0] * t, q[1] + qd[1] * t, q[2] + qd[2] * t];
            ch.tool_pose(&qq)
        };
        let (p0, pp, pm) = (pose_at(0.0), pose_at(h), pose_at(-h));
        for r in 0..2 {
            let fd_v = (pp.p[r] - pm.p[r]) / (2.0 * h);
            let jv: f64 = (0..3).map(|k| jac[r][k] * qd[k]).sum();
            assert!((fd_v - v[r]).abs() < 1e-8 && (jv - v[r]).abs() < 1e-12);
            let fd_a = (pp.p[r] - 2.0 * p0.p[r] + pm.p[r]) / (h * h);
            assert!(
                (fd_a - bias[r]).abs() < 1e-3,
                "bias {r}: fd {fd_a} vs {}",
                bias[r]
            );
        }
    }
}
