//! Probe: along the circle's optimal profile, sddot bounds at the profile's state vs its sddot.
use common::constraints::{Constraints, Rows};
use common::dual_arm::DualArm;
use common::path::Path;
use common::reference::{GridRows, Reachability};
use common::robot::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut cons = Constraints::new(Model::DualArm(DualArm::paper()), Path::paper_circle())?;
    let p = Reachability::new(GridRows::new(&mut cons, 1000)?).solve()?;
    let mut rows = Rows::default();
    for i in (100..560).step_by(20) {
        let s = p.s[i];
        cons.rows(s, &mut rows)?;
        let x = p.sdot[i] * p.sdot[i];
        let b = rows.accel_bounds(x);
        let b2 = rows.accel_bounds(x * 0.98);
        println!(
            "s={s:.3} sdot={:.4} mvc={:.4} u={:8.3} lo={:8.3} hi={:8.3} arc={:?}  lo@0.98x={:8.3} hi@0.98x={:8.3}",
            p.sdot[i], p.mvc[i], p.sddot[i], b.lo, b.hi, p.arcs[i], b2.lo, b2.hi
        );
    }
    Ok(())
}
