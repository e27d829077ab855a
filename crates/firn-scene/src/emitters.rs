//! `[[emitter]]`: checked before any particle exists (the resource plan counts everything an
//! emitter will pour), then made into [`firn_sim::Emitter`]s.

use crate::bodies::Prepared;
use crate::build::{arr, build_shape};
use crate::ctx::Ctx;
use crate::error::SceneError;
use crate::format::Scene;
use crate::settings::Settings;
use firn_math::{Num, Real, Vector};
use firn_sim::{Emitter, InsideTest};
use std::ops::Range;
use std::sync::Arc;

/// A checked emitter.
pub(crate) struct EmitterPlan<const D: usize> {
    /// Index of the body it fills.
    pub body: usize,
    /// Source bounding box (m).
    pub lo: Vector<D>,
    /// Source bounding box (m).
    pub hi: Vector<D>,
    /// Source region inside the box (`None`: the box).
    pub inside: Option<InsideTest<D>>,
    /// Volume per second (m^3/s; m^2/s in 2D).
    pub flow: f64,
    /// Start time (s).
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Velocity of the emitted particles (m/s).
    pub velocity: [Real; D],
    /// Span of `flow_rate`, for the resource plan's errors.
    pub flow_span: Range<usize>,
}

impl<const D: usize> EmitterPlan<D> {
    /// The simulation's emitter number `k`, filling a body whose particles have volume
    /// `particle_volume`.
    pub(crate) fn into_emitter(self, k: usize, particle_volume: Real) -> Emitter<D> {
        Emitter {
            body: self.body,
            min: arr(self.lo),
            max: arr(self.hi),
            inside: self.inside,
            velocity: self.velocity,
            rate: self.flow / particle_volume as f64,
            start: self.start,
            stop: self.stop,
            seed: 0x5EED ^ k as u64,
        }
    }
}

/// Read and check every `[[emitter]]` of `scene` against the prepared bodies.
pub(crate) fn prepare_emitters<const D: usize>(
    cx: &Ctx<'_>,
    scene: &Scene,
    bodies: &[Prepared<D>],
    set: &Settings<D>,
) -> Result<Vec<EmitterPlan<D>>, SceneError> {
    let (min, max) = (set.min, set.max);
    let mut emitters = Vec::new();
    for (k, e) in scene.emitters.iter().enumerate() {
        let f = |name: &str| format!("emitter[{k}].{name}");
        let Some(body) = bodies.iter().position(|b| b.name == *e.body.get_ref()) else {
            let names: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
            return Err(cx.invalid(
                e.body.span(),
                &f("body"),
                format!("{:?}", e.body.get_ref()),
                format!("no such body; bodies are {names:?}"),
            ));
        };
        let (lo, hi, inside) = match (&e.min, &e.max, &e.shape) {
            (Some(emin), Some(emax), None) => {
                let lo = cx.vector::<D>(emin, &f("min"))?;
                let hi = cx.vector::<D>(emax, &f("max"))?;
                if (0..D).any(|a| hi[a] <= lo[a]) {
                    return Err(cx.invalid(
                        emax.span(),
                        &f("max"),
                        format!("{:?}", emax.get_ref()),
                        "the source box must exceed min on every axis",
                    ));
                }
                (lo, hi, None)
            }
            (None, None, Some(spec)) => {
                let shape = build_shape::<D>(cx, spec.get_ref(), spec.span(), &f)?;
                let (lo, hi) = shape.bounds();
                let inside: InsideTest<D> = Arc::new(move |x: &Vector<D>| shape.contains(x));
                (lo, hi, Some(inside))
            }
            _ => {
                return Err(cx.invalid(
                    e.body.span(),
                    &f("shape"),
                    "min/max/shape",
                    "give the source as a box (`min` and `max`) or as `[emitter.shape]`, \
                     not both and not neither",
                ));
            }
        };
        if (0..D).any(|a| lo[a] < min[a] || hi[a] > max[a]) {
            let span = e
                .shape
                .as_ref()
                .map(|s| s.span())
                .or(e.max.as_ref().map(|m| m.span()))
                .unwrap_or(e.body.span());
            return Err(cx.invalid(
                span,
                &f(if e.shape.is_some() { "shape" } else { "max" }),
                format!("bounds {:?} .. {:?}", lo.as_slice(), hi.as_slice()),
                "the source must lie inside the domain",
            ));
        }
        let flow = cx.positive(&e.flow_rate, &f("flow_rate"))? as f64;
        let start = e.start.as_ref().map(|s| *s.get_ref()).unwrap_or(0.0);
        let stop = e
            .stop
            .as_ref()
            .map(|s| *s.get_ref())
            .unwrap_or(f64::INFINITY);
        if !(start >= 0.0 && stop > start) {
            let span = e
                .stop
                .as_ref()
                .or(e.start.as_ref())
                .map(|s| s.span())
                .unwrap_or(e.body.span());
            return Err(cx.invalid(span, &f("stop"), Num(stop), "needs 0 <= start < stop"));
        }
        emitters.push(EmitterPlan {
            body,
            lo,
            hi,
            inside,
            flow,
            start,
            stop,
            velocity: match &e.velocity {
                Some(v) => arr(cx.vector::<D>(v, &f("velocity"))?),
                None => [0.0; D],
            },
            flow_span: e.flow_rate.span(),
        });
    }
    Ok(emitters)
}
