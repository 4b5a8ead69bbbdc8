use common::config::{Config, DEFAULT_CONFIG};
use common::constraints::{Constraints, QP_RHO, Rows, TorqueAllocator, TorqueQp};
use nalgebra::{Matrix3, Vector3};

#[test]
fn debug_point() {
    let cfg = Config::from_toml(DEFAULT_CONFIG, "launch.toml").expect("config");
    let scenario = "paper-line";
    let model = cfg.model(scenario, false).unwrap();
    let path = cfg.path(scenario).unwrap();
    let (s0, sf) = (path.s0(), path.sf());
    let mut cons = Constraints::new(model, path).unwrap();
    let (lo, hi) = cons.box_limits();
    let (lo, hi) = (lo.to_vec(), hi.to_vec());
    let m = lo.len();
    let mut rows = Rows::default();
    let _ = (s0, sf);
    let s: f64 = std::env::var("S").unwrap().parse().unwrap();
    let sdot: f64 = std::env::var("SDOT").unwrap().parse().unwrap();
    let u: f64 = std::env::var("U").unwrap().parse().unwrap();
    cons.rows(s, &mut rows).unwrap();
    let x = sdot * sdot;
    let w = cons.required_force(u, x);
    let c = *cons.coeffs();
    let mut al = TorqueAllocator::new(&lo, &hi).unwrap();
    let r = al.solve(&c, &w, s).unwrap();
    let mut qp = TorqueQp::new(&lo, &hi).unwrap();
    let q = qp.solve(&c, &w, s).unwrap();
    let cols: Vec<Vector3<f64>> = (0..m).map(|j| Vector3::new(c.b[0][j], c.b[1][j], c.b[2][j])).collect();
    let wv = Vector3::new(w[0], w[1], w[2]);
    let sc: Vec<f64> = (0..m).map(|j| hi[j].abs().max(lo[j].abs())).collect();
    let f = |tau: &[f64]| {
        let mut bt = Vector3::zeros();
        for j in 0..m { bt += cols[j] * tau[j]; }
        let sig = wv - bt;
        let mut v = 0.5 * QP_RHO * sig.norm_squared();
        for j in 0..m { v += 0.5 * (tau[j] / sc[j]).powi(2); }
        (v, sig)
    };
    let (fa, sa) = f(&r.tau[..m]);
    let (fq, sq) = f(&q.tau[..m]);
    println!("alloc tau {:?}\n f {fa:.16e} sigma {sa:?}", &r.tau[..m]);
    println!("clar  tau {:?}\n f {fq:.16e} sigma {sq:?}", &q.tau[..m]);
    // brute force over 3^m sets with the 3x3 formula in f64 and objective
    let mut best = f64::INFINITY;
    let mut best_tau = vec![];
    for code in 0..3usize.pow(m as u32) {
        let mut k = Matrix3::identity() / QP_RHO;
        let mut rr = wv;
        let mut st = vec![0; m];
        let mut cc = code;
        for j in 0..m { st[j] = cc % 3; cc /= 3; }
        for j in 0..m {
            match st[j] { 0 => k += cols[j] * cols[j].transpose() * sc[j] * sc[j], 1 => rr -= cols[j] * lo[j], _ => rr -= cols[j] * hi[j] }
        }
        let l = k.cholesky().unwrap().solve(&rr);
        let tau: Vec<f64> = (0..m).map(|j| match st[j] { 0 => (sc[j]*sc[j]*cols[j].dot(&l)).clamp(lo[j], hi[j]), 1 => lo[j], _ => hi[j] }).collect();
        let (fv, _) = f(&tau);
        if fv < best { best = fv; best_tau = tau; }
    }
    println!("brute best f {best:.16e} tau {best_tau:?}");
    // KKT from sigma: v = d b . (rho sigma)
    let l = sa * QP_RHO;
    // reduced lambda with free = {1,3,4}
    let mut k = Matrix3::identity() / QP_RHO;
    let mut rr = wv;
    for j in 0..m {
        if [1usize,3,4].contains(&j) { k += cols[j] * cols[j].transpose() * sc[j]*sc[j]; } else { rr -= cols[j] * r.tau[j]; }
    }
    let free: Vec<usize> = (0..m).filter(|&j| r.tau[j] > lo[j] && r.tau[j] < hi[j]).collect();
    println!("free {free:?}");
    let mut k = Matrix3::identity() / QP_RHO;
    let mut rr = wv;
    for j in 0..m {
        if free.contains(&j) { k += cols[j] * cols[j].transpose() * sc[j]*sc[j]; } else { rr -= cols[j] * r.tau[j]; }
    }
    let lr = k.cholesky().unwrap().solve(&rr);
    println!("lambda reduced {lr:?} vs rho sigma {:?}", sa * QP_RHO);
    let dual = |l: &Vector3<f64>| {
        let mut g = l.dot(&wv) - l.norm_squared() / (2.0 * QP_RHO);
        for j in 0..m { let d = sc[j]*sc[j]; let bl = cols[j].dot(l); let t = (d*bl).clamp(lo[j], hi[j]); g += t*t/(2.0*d) - bl*t; }
        g
    };
    println!("dual(reduced) {:.16e}  f {fa:.16e} gap {:.3e}", dual(&lr), fa - dual(&lr));
    let eig = k.symmetric_eigen();
    let rs = sa * QP_RHO;
    let mut mixed = lr;
    for (i, &ev) in eig.eigenvalues.iter().enumerate() {
        if ev < 1e-3 { let u = eig.eigenvectors.column(i); println!("u {u:?} u.(rs-l) {}", u.dot(&(rs - lr))); mixed += u * u.dot(&(rs - lr)); }
    }
    println!("mixed {mixed:?} dual {:.16e} gap {:.3e}", dual(&mixed), fa - dual(&mixed));
    {
        let (a, b2) = (cols[2], cols[4]);
        let g2 = r.tau[2] / (sc[2]*sc[2]) - QP_RHO * a.dot(&sa);
        let g4 = r.tau[4] / (sc[4]*sc[4]) - QP_RHO * b2.dot(&sa);
        let h = nalgebra::Matrix2::new(1.0/(sc[2]*sc[2]) + QP_RHO*a.dot(&a), QP_RHO*a.dot(&b2), QP_RHO*a.dot(&b2), 1.0/(sc[4]*sc[4]) + QP_RHO*b2.dot(&b2));
        let g = nalgebra::Vector2::new(g2, g4);
        let st = h.try_inverse().unwrap() * g;
        println!("grad {g:?} newton step {st:?} predicted decrease {:.3e}", 0.5 * g.dot(&st));
        let mut t2 = r.tau; t2[2] -= st[0]; t2[4] -= st[1];
        println!("f after newton {:.16e} (alloc {:.16e})", f(&t2[..m]).0, fa);
        for dd in [1e-6, 1e-5, 1e-4] { for j in [2usize,4] { for sg in [-1.0, 1.0] { let mut t3 = r.tau; t3[j] += sg*dd; println!("  d{j} {:+e}: df {:.4e}", sg*dd, f(&t3[..m]).0 - fa); } } }
    }
    let nu = cols[2].cross(&cols[4]).normalize();
    let mut m2 = lr; m2 += nu * nu.dot(&(rs - lr));
    println!("cross nu {nu:?}; dual {:.16e} gap {:.3e}", dual(&m2), fa - dual(&m2));
    for t in [-2.0f64, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0] { let l = m2 + nu * t; println!(" t {t}: gap {:.4e}", fa - dual(&l)); }
    for j in 0..m { println!("j{j}: v_reduced {:.15}", sc[j]*sc[j]*cols[j].dot(&lr)); }
    println!("eig K {:?}", k.symmetric_eigenvalues());
    println!("K {k}");
    for j in 0..m { println!("j{j}: tau {:.15} v {:.15} lo {} hi {}", r.tau[j], sc[j]*sc[j]*cols[j].dot(&l), lo[j], hi[j]); }
}
