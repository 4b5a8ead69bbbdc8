//! The viewer's layout: phase plane and robot side by side, the learning curve and the path
//! deviation, one time series per joint; the time panel on `time`.

use super::style::TIME;
use rerun::EntityPath;
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, Spatial2DView,
    Spatial3DView, TimePanel, TimeSeriesView, Vertical,
};

/// The blueprint for joints `names` whose torques are logged at `torque_paths`; the robot in
/// a 3D view (`/robot3d`) for a 3D arm, else in a 2D one (`/robot`).
pub(super) fn blueprint(names: &[String], torque_paths: &[EntityPath], three_d: bool) -> Blueprint {
    let phase = Spatial2DView::new("phase plane (s, sdot)")
        .with_origin("/")
        .with_contents(["/phase/**"]);
    let robot: ContainerLike = if three_d {
        Spatial3DView::new("robot (3D)")
            .with_origin("/")
            .with_contents(["/robot3d/**"])
            .into()
    } else {
        Spatial2DView::new("robot")
            .with_origin("/")
            .with_contents(["/robot/**"])
            .into()
    };
    let learning = TimeSeriesView::new("learning (per trial)").with_origin("/learning");
    let deviation = TimeSeriesView::new("path deviation [m]").with_origin("/plant");
    let torques: Vec<ContainerLike> = names
        .iter()
        .zip(torque_paths)
        .map(|(name, path)| {
            TimeSeriesView::new(format!("torque {name} [N m]"))
                .with_origin(path.clone())
                .into()
        })
        .collect();
    let columns = u32::try_from(names.len().clamp(1, 6)).unwrap_or(6);
    let side = Vertical::new([robot, learning.into(), deviation.into()])
        .with_row_shares([2.0_f32, 1.0, 1.0]);
    let top = Horizontal::new([phase.into(), side.into()]).with_column_shares([3.0_f32, 2.0]);
    let bottom = Grid::new(torques).with_grid_columns(columns);
    let root = Vertical::new([top.into(), bottom.into()]).with_row_shares([5.0_f32, 4.0]);
    Blueprint::new(root)
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline(TIME),
        )
}
