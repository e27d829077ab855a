//! The failure modes of how a body is sampled and bounded: numerical fracture of a stretched
//! bar at few particles per cell, one particle per cell's ringing, and the kernels next to a
//! wall. Run after the map, before the other failure modes.

use super::drop::Run;
use super::fracture::{self, Tear};
use super::walls::{self, WallRun};
use super::{Plan, Tally, ringing};
use crate::StudyError;
use crate::chart::Chart;

/// What the three failure modes measured.
#[derive(Clone, Debug)]
pub(super) struct Sampled {
    /// The pulled bars, per particles per cell.
    pub tears: Vec<Tear>,
    /// The jelly drops through their first flight, per particles per cell.
    pub rings: Vec<(u32, Run)>,
    /// The settled columns, per resolution and kernel.
    pub walls: Vec<WallRun>,
}

/// How many runs [`run`] makes.
pub(super) fn runs(plan: &Plan) -> usize {
    fracture::ppcs(plan).len() + ringing::runs() + walls::runs(plan)
}

/// Runs the three failure modes; `after` runs of the study follow them.
pub(super) fn run(plan: &Plan, tally: &mut Tally<'_>, after: usize) -> Result<Sampled, StudyError> {
    let mut left = runs(plan);
    let rings = ringing::run(plan, tally, after + left - ringing::runs())?;
    left -= ringing::runs();
    let pool = tally.opts.pool.clone();
    let mut record = |p| {
        left = left.saturating_sub(1);
        tally.record(p, after + left);
    };
    let mut tears = Vec::new();
    for &ppc in fracture::ppcs(plan) {
        let t = fracture::run(plan, ppc, pool.clone())?;
        record(t.point.clone());
        tears.push(t);
    }
    let walls = walls::run(plan, &pool, &mut record)?;
    Ok(Sampled {
        tears,
        rings,
        walls,
    })
}

impl Sampled {
    /// The charts: fracture, ringing, wall stress.
    pub(super) fn charts(&self) -> Vec<Chart> {
        vec![
            fracture::chart(&self.tears),
            ringing::chart(&self.rings),
            walls::chart(&self.walls),
        ]
    }

    /// The summary's paragraphs.
    pub(super) fn markdown(&self, plan: &Plan) -> String {
        fracture::paragraph(plan, &self.tears)
            + &ringing::paragraph(&self.rings)
            + &walls::paragraph(&self.walls)
    }
}
