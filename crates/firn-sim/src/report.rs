//! The divergence guard's reports: the error that names step, body, particle and cause of the
//! first fault of all ranks, with the advice that fits what happened.

use crate::config::Face;
use crate::error::SimError;
use crate::halo::Candidate;
use crate::simulation::Simulation;
use crate::transfer::Fault;
use firn_material::Failure;

impl<const D: usize> Simulation<D> {
    /// The error that names step, body, particle and cause of the first fault of all ranks;
    /// `body_speed` holds each body's fastest particle speed in the step (m/s, all ranks).
    pub(crate) fn fault_error(&self, first: Option<Candidate>, body_speed: &[f64]) -> SimError {
        let Some(c) = first else {
            return self.diverged(0, 0, "a rank reported a fault it could not name".into());
        };
        match c.fault {
            Some(Fault::LeftDomain) => self.left_domain(c),
            Some(Fault::Material(f @ Failure::NonFinite)) => {
                self.diverged(c.set, c.index, f.to_string())
            }
            Some(Fault::Material(f)) => {
                let speed = body_speed.get(c.set).copied().unwrap_or(0.0);
                self.diverged(c.set, c.index, self.crushed(c.set, f, speed))
            }
            Some(Fault::NonFiniteVelocity) | None => self.diverged(
                c.set,
                c.index,
                "velocity became NaN or infinite (unstable step: lower cfl or dt)".into(),
            ),
            Some(Fault::Runaway(s)) => self.diverged(
                c.set,
                c.index,
                format!(
                    "runaway speed {s:.3e} m/s exceeds the guard limit {:.3e} m/s \
                     (unstable step: lower cfl or dt, or raise max_speed)",
                    self.runaway
                ),
            ),
        }
    }

    /// The cause of a collapse or an inversion of body `set`, whose fastest particle moved at
    /// `speed` (m/s) in the step, with the advice that fits: a body faster than its material's
    /// wave speed was crushed by a supersonic impact (the strain it asks for, about speed over
    /// wave speed, is more than a material takes); otherwise the step was too long for the
    /// deformation, or the material too soft for its load.
    fn crushed(&self, set: usize, f: Failure, speed: f64) -> String {
        let c = f64::from(self.bodies[set].wave_speed());
        if speed > c {
            format!(
                "{f} in a supersonic impact: the body moves at {} m/s, {:.1} times its wave \
                 speed {} m/s; lower the impact speed, use a stiffer material (a wave speed above \
                 the impact speed), or lower cfl or refine dx",
                sig3(speed),
                speed / c,
                sig3(c)
            )
        } else {
            format!(
                "{f}: the step is too long for this deformation or the material too soft for its \
                 load; lower dt or cfl, refine dx, or use a stiffer material"
            )
        }
    }

    /// The report of a particle that left the domain at `c.position`: the face it crossed, its
    /// wall, and how it got through (every face has a wall layer that stops motion into it).
    fn left_domain(&self, c: Candidate) -> SimError {
        let ctx = self.step_ctx(0.0);
        let xg: Vec<f32> = (0..D)
            .map(|a| (c.position.get(a).copied().unwrap_or(f32::NAN) - ctx.origin[a]) * ctx.inv_dx)
            .collect();
        let (axis, upper) = (0..D)
            .find_map(|a| {
                if xg[a].is_nan() || xg[a] < ctx.lo {
                    Some((a, false))
                } else if xg[a] > ctx.hi[a] {
                    Some((a, true))
                } else {
                    None
                }
            })
            .unwrap_or((0, false));
        let walls = self.config.walls;
        SimError::LeftDomain {
            step: self.steps,
            time: self.time,
            body: self.bodies[c.set].name().to_string(),
            particle: c.index,
            position: c.position,
            face: Face::of(axis, upper),
            wall: walls.face(axis, upper),
            wall_thickness: walls.thickness,
            colliders: !self.config.colliders.is_empty(),
        }
    }

    /// The report of emitter `k`, which owes `per_step` particles this step.
    pub(crate) fn emission_too_large(&self, k: usize, per_step: f64) -> SimError {
        let e = &self.config.emitters[k];
        SimError::EmissionTooLarge {
            step: self.steps,
            time: self.time,
            emitter: k,
            body: self
                .bodies
                .get(e.body)
                .map(|b| b.name().to_string())
                .unwrap_or_default(),
            rate: e.rate,
            per_step,
            limit: crate::emitter::MAX_EMITTED_PER_STEP,
        }
    }

    /// A [`SimError::Diverged`] of particle `i` of body `set` at the current step.
    pub(crate) fn diverged(&self, set: usize, i: usize, cause: String) -> SimError {
        SimError::Diverged {
            step: self.steps,
            time: self.time,
            body: self
                .bodies
                .get(set)
                .map(|b| b.name().to_string())
                .unwrap_or_default(),
            particle: i,
            cause,
        }
    }
}

/// `x` to three significant digits (`50.0`, `11.6`, `0.0469`).
fn sig3(x: f64) -> String {
    let decimals = if x.is_finite() && x > 0.0 {
        (2 - x.log10().floor() as i32).clamp(0, 9) as usize
    } else {
        1
    };
    format!("{x:.decimals$}")
}
