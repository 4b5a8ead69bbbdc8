//! Scratch: arm6 candidate paths.
use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::Constraints;
use common::model::Model;
use common::path::{Path, PathPoint, Shape, Spline};
use common::reference::{GridRows, Reachability};
fn main() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let scale = args[0];
    let base: Vec<f64> = std::env::var("BASE")
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let wps0: [[f64; 6]; 4] = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.25, 0.3, 0.15, 0.1, 0.15, 0.2],
        [0.55, 0.65, 0.35, 0.2, 0.3, 0.45],
        [0.8, 1.0, 0.6, 0.3, 0.4, 0.7],
    ];
    let wps: Vec<Vec<f64>> = wps0
        .iter()
        .map(|w| (0..6).map(|k| base[k] + scale * w[k]).collect())
        .collect();
    println!("{wps:?}");
    for novel in [false, true] {
        let mut model = cfg.model("arm6", false).expect("model");
        if novel {
            if let Model::Arm3d { arm, .. } = &mut model {
                for k in 0..6 {
                    arm.set_velocity_limit(k, None);
                }
            }
        }
        let path = Path::new(Shape::Spline(Spline::new(&wps).unwrap()), 0.0, 1.0).unwrap();
        let mut cons = Constraints::new(model, path.clone()).expect("cons");
        let grid = GridRows::new(&mut cons, 1000).expect("grid");
        let mut r = Reachability::new(grid);
        let p = r.solve().expect("solve");
        let mut vmax = 0.0f64;
        let mut pt = PathPoint::zeros(6);
        for (s, sd) in p.s.iter().zip(&p.sdot) {
            path.eval(*s, &mut pt);
            for k in 0..6 {
                vmax = vmax.max(pt.dx[k].abs() * sd);
            }
        }
        let mut smin = f64::INFINITY;
        if let Model::Arm3d { arm, .. } = cons.model() {
            let mut jac = common::model::Jacobian::zeros();
            for i in 0..=100 {
                path.eval(i as f64 / 100.0, &mut pt);
                arm.jacobian(&pt.x, &mut jac);
                let j6 = jac.fixed_view::<6, 6>(0, 0).into_owned();
                smin = smin.min(j6.singular_values().min());
            }
        }
        println!("smin {smin:.4}");
        println!(
            "novel {novel}: time {:.4} switches {:?} contacts {:?} vmax {vmax:.3}",
            p.time, p.switch_points, p.mvc_contacts
        );
    }
}
