//! The plant's integrator: one step of the classical Runge-Kutta method (RK4) on the
//! second-order system `gdd = a(g, gd)` of a robot's generalized coordinates. The simulated
//! plant takes `loop.substeps` of them per tick under the torque it holds; the tests that
//! integrate a model's free motion use the same step.
//!
//! With `k1 = a(g, gd)`, `v2 = gd + h/2 k1`, `k2 = a(g + h/2 gd, v2)`, `v3 = gd + h/2 k2`,
//! `k3 = a(g + h/2 v2, v3)`, `v4 = gd + h k3`, `k4 = a(g + h v3, v4)`:
//! `g += h/6 (gd + 2 v2 + 2 v3 + v4)`, `gd += h/6 (k1 + 2 k2 + 2 k3 + k4)`. Fixed-size
//! arrays only: no allocation.

use crate::model::MAX_DOF;

/// One RK4 step of length `h` of the first `n` coordinates of `(g, gd)` under `accel`; on an
/// error of `accel` the state is left as it was.
pub fn rk4_step<E>(
    g: &mut [f64; MAX_DOF],
    gd: &mut [f64; MAX_DOF],
    n: usize,
    h: f64,
    mut accel: impl FnMut(&[f64; MAX_DOF], &[f64; MAX_DOF]) -> Result<[f64; MAX_DOF], E>,
) -> Result<(), E> {
    let n = n.min(MAX_DOF);
    let (g0, gd0) = (*g, *gd);
    let k1 = accel(&g0, &gd0)?;
    let mut g2 = g0;
    let mut v2 = gd0;
    for k in 0..n {
        g2[k] += 0.5 * h * gd0[k];
        v2[k] += 0.5 * h * k1[k];
    }
    let k2 = accel(&g2, &v2)?;
    let mut g3 = g0;
    let mut v3 = gd0;
    for k in 0..n {
        g3[k] += 0.5 * h * v2[k];
        v3[k] += 0.5 * h * k2[k];
    }
    let k3 = accel(&g3, &v3)?;
    let mut g4 = g0;
    let mut v4 = gd0;
    for k in 0..n {
        g4[k] += h * v3[k];
        v4[k] += h * k3[k];
    }
    let k4 = accel(&g4, &v4)?;
    for k in 0..n {
        g[k] += h / 6.0 * (gd0[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
        gd[k] += h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A harmonic oscillator `gdd = -g` from `(1, 0)`: after one period the error of RK4 falls
    /// by about 16 when the step is halved (fourth order), and a failing `accel` leaves the
    /// state alone.
    #[test]
    fn a_step_is_fourth_order_and_an_error_changes_nothing() {
        let run = |h: f64| {
            let (mut g, mut gd) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
            g[0] = 1.0;
            let steps = (std::f64::consts::TAU / h).round() as usize;
            for _ in 0..steps {
                rk4_step(&mut g, &mut gd, 1, h, |g, _| {
                    let mut a = [0.0; MAX_DOF];
                    a[0] = -g[0];
                    Ok::<_, ()>(a)
                })
                .expect("no error");
            }
            ((g[0] - 1.0).powi(2) + gd[0].powi(2)).sqrt()
        };
        let h = std::f64::consts::TAU / 200.0;
        let ratio = run(h) / run(h / 2.0);
        assert!((12.0..20.0).contains(&ratio), "error ratio {ratio}");
        let (mut g, mut gd) = ([0.5; MAX_DOF], [0.25; MAX_DOF]);
        let mut calls = 0;
        let r = rk4_step(&mut g, &mut gd, 2, 0.1, |_, _| {
            calls += 1;
            if calls == 3 {
                Err("out of reach")
            } else {
                Ok([1.0; MAX_DOF])
            }
        });
        assert_eq!(r, Err("out of reach"));
        assert_eq!((g, gd), ([0.5; MAX_DOF], [0.25; MAX_DOF]));
    }
}
