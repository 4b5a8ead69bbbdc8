//! The plant's safe stop: brake to rest within the torque limits ([`brake_torque`], in
//! [`common::sim::brake`] so that the simulated plant's drives hold the robot with the same
//! static torque).

pub use common::sim::brake::{BRAKE_RATE, BrakeError, brake_torque};

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::{Config, DEFAULT_CONFIG};
    use common::messages::MAX_ACTUATORS;
    use common::model::MAX_DOF;

    #[test]
    fn at_rest_the_brake_holds_the_dual_arm_against_gravity() {
        let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
        let model = cfg.model("paper-line", true).expect("model");
        let path = cfg.path("paper-line").expect("path");
        let p = path.at(path.s0());
        let gp = model.gen_on_path(&p, path.s0()).expect("on path");
        let gd = [0.0; MAX_DOF];
        let mut tau = [0.0; MAX_ACTUATORS];
        brake_torque(&model, &gp.g, &gd, &mut tau).expect("brake");
        // B tau = G(g): the generalized force of gravity.
        let mut grav = [0.0; MAX_DOF];
        model
            .inverse_dynamics(&gp.g, &gd, &[0.0; 3], 1.0, 0.0, &mut grav)
            .expect("id");
        let mut b = [[0.0; MAX_DOF]; MAX_DOF];
        model.input_matrix(&gp.g, 0.0, &mut b).expect("B");
        for r in 0..3 {
            let f: f64 = (0..6).map(|j| b[r][j] * tau[j]).sum();
            assert!(
                (f - grav[r]).abs() < 1e-9 * (1.0 + grav[r].abs()),
                "row {r}: {f} vs {}",
                grav[r]
            );
        }
    }
}
