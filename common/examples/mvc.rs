//! Prints MVC(s) at s = 0, 0.25, 0.5, 0.75, 1 for the paper's line and circle.
use common::constraints::Constraints;
use common::dual_arm::DualArm;
use common::path::Path;
use common::robot::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for (name, path) in [
        ("line", Path::paper_line()),
        ("circle", Path::paper_circle()),
    ] {
        let mut cons = Constraints::new(Model::DualArm(DualArm::paper()), path)?;
        let mut line = format!("{name:6}");
        for s in [0.0, 0.25, 0.5, 0.75, 1.0] {
            line += &format!("  MVC({s:.2}) = {:8.4}", cons.mvc(s)?);
        }
        println!("{line}");
    }
    Ok(())
}
