//! The optimiser's initial guess from the Coupling Map (thesis §3.3, "future work": a path
//! planned on the map as the start of the optimisation).

use crate::{plan, CouplingError, CouplingMap, MapSpec, PathTrajectory, PlanOptions, Speed};
use flex_multibody::Model;

/// Grid points per joint of the map the start is planned on: fine enough that the planned path
/// is within a fraction of a degree of the continuous one (coupling-map.md), cheap enough
/// (~0.05 s for the testbed) to run before every optimisation.
pub const START_GRID: usize = 201;

/// Joint accelerations (rad/s²) at `knot_times` (s), time-major (`out[k * moving.len() + c]` is
/// joint `moving[c]` at `knot_times[k]`), of the least-coupling path of `model` from the joint
/// angles `start` to `goal` (rad, all joints) in `duration` s: a [`START_GRID`]² map of the
/// first two `moving` joints over at least ±180°, the λ_max metric, and the quintic's speed on
/// each piece between the path's corners (at rest at the corners). The other moving joints
/// follow their quintics.
///
/// Errors: fewer than two moving joints, or the map or planner failing (e.g. a model without
/// elastic coordinates).
pub fn least_coupling_start(
    model: &Model,
    start: &[f64],
    goal: &[f64],
    moving: &[usize],
    duration: f64,
    knot_times: &[f64],
) -> Result<Vec<f64>, CouplingError> {
    if moving.len() < 2 {
        return Err(CouplingError::Invalid(format!(
            "{} joint(s) move; a Coupling Map start needs two",
            moving.len()
        )));
    }
    let (i, j) = (moving[0], moving[1]);
    let pi = std::f64::consts::PI;
    let range = |k: usize| {
        (
            start[k].min(goal[k]).min(-pi),
            start[k].max(goal[k]).max(pi),
        )
    };
    let map = CouplingMap::compute(
        model,
        MapSpec {
            joints: [i, j],
            ranges: [range(i), range(j)],
            grid: [START_GRID, START_GRID],
            base: start.to_vec(),
        },
    )?;
    let path = plan(
        &map,
        [start[i], start[j]],
        [goal[i], goal[j]],
        &PlanOptions::default(),
    )?;
    let history = PathTrajectory::from_plan(&path, Speed::RestAtCorners, start, goal, duration)?;
    history.accelerations_of(knot_times, moving)
}
