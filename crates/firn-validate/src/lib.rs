//! Verification cases of firn: each runs a small simulation, measures one quantity and compares
//! it with an analytic or published reference. `firn validate` prints them; the tests in
//! `tests/` assert them.

mod bar;
mod cases;
mod collapse;
mod dam_break;
mod energy_problems;
pub mod fracture;
mod granular;
mod hydrostatic;
mod mms;
mod numerics;
mod report;
mod snowball;
mod viscous;

pub use bar::{
    BAR_E, BAR_LENGTH, BAR_RHO, BAR_V0, BarEnds, BarMeasure, BarSettings, vibrating_bar_run,
};
pub use cases::{CASES, FlankAngles, repose_angles, run_case};
pub use collapse::{ColumnMeasure, column_collapse_run, column_runout, lube_2005_runout};
pub use dam_break::{DamBreakMeasure, MARTIN_MOYCE_1952, dam_break_run};
pub use energy_problems::{
    COLLISION_END, DAM_END, DAM_SURGE_TIME, DAM_WIDTH, DISC_E, DISC_NU, DISC_RADIUS, DISC_RHO,
    DISC_SPEED, EnergyHistory, EnergySample, dam_break_energy_run, elastic_collision_run,
};
pub use granular::{
    column_runout_3d, heap_slope_after, lube_2004_runout, sliding_friction, sliding_layer,
};
pub use hydrostatic::{HydrostaticMeasure, Layer, hydrostatic_run};
pub use mms::{
    MMS_AMPLITUDE, MMS_E, MMS_END_PERIODS, MMS_LENGTH, MMS_NU, MMS_RHO, MmsMeasure, mms_run,
};
pub use numerics::{Numerics, RunCost};
pub use report::{CaseReport, ValidateError};
pub use snowball::{
    SNOWBALL_RADIUS, SNOWBALL_SPEED, SNOWBALL_TIMES, SnowballMeasure, snowball_run,
};
