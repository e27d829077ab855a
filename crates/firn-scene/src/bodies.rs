//! `[[body]]`: a body is read and checked first ([`prepare`], no particles yet, so the
//! resource plan can run before anything large is allocated), then sampled ([`sample_body`]).

use crate::ctx::Ctx;
use crate::error::SceneError;
use crate::format::BodySpec;
use crate::model::{Model, resolve};
use crate::sampler::{Sampling, Shape, sample};
use crate::settings::Settings;
use firn_material::{FixedCorotated, Snapshot};
use firn_math::{KernelKind, Num, Real, Vector};
use firn_sim::AnyBody;
use std::ops::Range;

/// A checked `[[body]]`, before sampling.
pub(crate) struct Prepared<const D: usize> {
    /// Index in the file.
    pub index: usize,
    /// Name.
    pub name: String,
    /// The region it fills (`None`: an emitter fills it).
    pub shape: Option<Shape<D>>,
    /// Span of the shape (or of the body) for errors.
    pub span: Range<usize>,
    /// Particles per cell.
    pub ppc: u32,
    /// Sampler.
    pub sampling: Sampling,
    /// Sampler seed.
    pub seed: u64,
    /// Initial velocity (m/s).
    pub velocity: Vector<D>,
    /// Initial spin (rad/s): 1 component in 2D, 3 in 3D.
    pub omega: Vec<Real>,
    /// The material model.
    pub model: Model<D>,
    /// Span of the material, for errors.
    pub material_span: Range<usize>,
}

impl<const D: usize> Prepared<D> {
    /// Rest volume of one particle (m^3; m^2 in 2D).
    pub(crate) fn particle_volume(&self, dx: Real) -> Real {
        dx.powi(D as i32) / self.ppc as Real
    }
}

/// Smallest particle mass (kg) whose grid sums stay in single precision's normal range.
const MIN_PARTICLE_MASS: f64 = 1e-20;
/// Largest particle mass (kg) whose momenta stay finite in single precision.
const MAX_PARTICLE_MASS: f64 = 1e20;

/// Read and check body `i`: shape inside the domain, sampling, velocity, spin and model.
pub(crate) fn prepare<const D: usize>(
    cx: &Ctx<'_>,
    i: usize,
    b: &BodySpec,
    set: &Settings<D>,
) -> Result<Prepared<D>, SceneError>
where
    FixedCorotated: Snapshot<D>,
{
    let f = |name: &str| format!("body[{i}].{name}");
    let name = b.name.clone().unwrap_or_else(|| format!("body{i}"));
    // A body without a shape starts empty (an emitter fills it).
    let body_span = b
        .material
        .as_ref()
        .map(|m| m.span())
        .or(b.preset.as_ref().map(|p| p.span()))
        .unwrap_or(0..0);
    let sp = b.shape.as_ref().map(|s| s.span()).unwrap_or(body_span);
    let shape = match b.shape.as_ref() {
        None => None,
        Some(spec) => Some(crate::build::build_shape::<D>(
            cx,
            spec.get_ref(),
            sp.clone(),
            &f,
        )?),
    };
    if let Some(shape) = &shape {
        let (lo, hi) = shape.bounds();
        if (0..D).any(|a| lo[a] < set.min[a] || hi[a] > set.max[a]) {
            return Err(cx.invalid(
                sp,
                &f("shape"),
                format!("bounds {:?} .. {:?}", lo.as_slice(), hi.as_slice()),
                "the body must lie inside the domain",
            ));
        }
    }
    let ppc = cx.ranged(
        &b.particles_per_cell,
        &f("particles_per_cell"),
        1..=1000,
        1 << D,
    )? as u32;
    let sampling = cx.choice(
        &b.sampling,
        &f("sampling"),
        &[
            ("lattice", Sampling::Lattice),
            ("jittered", Sampling::Jittered),
            ("random", Sampling::Random),
        ],
        Sampling::Jittered,
    )?;
    if sampling != Sampling::Random {
        let per_axis = (ppc as f64).powf(1.0 / D as f64).round() as u32;
        if per_axis.pow(D as u32) != ppc {
            let span = b
                .particles_per_cell
                .as_ref()
                .map(|p| p.span())
                .unwrap_or(sp.clone());
            return Err(cx.invalid(
                span,
                &f("particles_per_cell"),
                ppc,
                format!(
                    "lattice and jittered sampling need a perfect {} (e.g. {}); use sampling = \"random\" for other counts",
                    if D == 2 { "square" } else { "cube" },
                    if D == 2 { "1, 4, 9, 16" } else { "1, 8, 27, 64" }
                ),
            ));
        }
    }
    let velocity = match &b.velocity {
        Some(v) => cx.vector::<D>(v, &f("velocity"))?,
        None => Vector::<D>::zeros(),
    };
    let omega = match &b.angular_velocity {
        Some(w) => {
            let need = if D == 2 { 1 } else { 3 };
            if w.get_ref().len() != need {
                return Err(cx.invalid(
                    w.span(),
                    &f("angular_velocity"),
                    format!("{:?}", w.get_ref()),
                    format!("needs {need} components for dim = {D}"),
                ));
            }
            if w.get_ref().iter().any(|c| !c.is_finite()) {
                return Err(cx.invalid(
                    w.span(),
                    &f("angular_velocity"),
                    format!("{:?}", w.get_ref()),
                    "components must be finite",
                ));
            }
            w.get_ref().iter().map(|&c| c as Real).collect::<Vec<_>>()
        }
        None => vec![0.0; if D == 2 { 1 } else { 3 }],
    };
    let (model, material_span) = resolve::<D>(cx, i, b, set.dx)?;
    // Grid masses and momenta are single-precision sums of mass times weights (down to
    // ~1e-3 each): a particle mass far from 1 kg's range underflows or overflows them.
    let mass = f64::from(model.density()) * (set.dx as f64).powi(D as i32) / ppc as f64;
    if !(MIN_PARTICLE_MASS..=MAX_PARTICLE_MASS).contains(&mass) {
        return Err(cx.invalid(
            material_span,
            &f("material.density"),
            Num(model.density()),
            format!(
                "gives particles of {} kg at domain.dx = {} m and {ppc} per cell; \
                 single-precision grid sums need {} ..= {} kg per particle: give the density \
                 in kg/m^3 (water is 1000) and dx in metres",
                firn_math::Approx(mass),
                Num(set.dx),
                Num(MIN_PARTICLE_MASS),
                Num(MAX_PARTICLE_MASS)
            ),
        ));
    }
    Ok(Prepared {
        index: i,
        name,
        shape,
        span: sp,
        ppc,
        sampling,
        seed: b.seed.unwrap_or(i as u64),
        velocity,
        omega,
        model,
        material_span,
    })
}

/// Which sampled particles a build keeps, and the domain every particle is checked against.
pub(crate) struct Placement<'a, const D: usize> {
    pub origin: Vector<D>,
    pub dx: Real,
    pub cells: [i32; D],
    pub kernel: KernelKind,
    pub keep: &'a dyn Fn(usize, firn_grid::BlockKey) -> bool,
}

/// What a body's sampling held before the build kept its part.
pub(crate) struct Sampled {
    /// Particles sampled.
    pub full: usize,
    /// Indices (in sampling order) of the particles kept.
    pub kept: Vec<u32>,
    /// Fastest initial speed over all sampled particles (m/s).
    pub max_speed: Real,
    /// The first sampled particle whose stencil would start off the grid.
    pub outside: Option<firn_sim::SimError>,
}

/// Sample the prepared body and keep this build's part of it.
pub(crate) fn sample_body<const D: usize>(
    cx: &Ctx<'_>,
    p: Prepared<D>,
    place: &Placement<'_, D>,
) -> Result<(AnyBody<D>, Sampled), SceneError>
where
    FixedCorotated: Snapshot<D>,
{
    let i = p.index;
    let f = |name: &str| format!("body[{i}].{name}");
    let volume = p.particle_volume(place.dx);
    let x = match &p.shape {
        Some(shape) => sample(shape, place.dx, p.ppc, p.sampling, p.seed).0,
        None => Vec::new(),
    };
    if x.is_empty()
        && let Some(shape) = &p.shape
    {
        let (lo, hi) = shape.bounds();
        return Err(cx.invalid(
            p.span,
            &f("shape"),
            format!("bounds {:?} .. {:?}", lo.as_slice(), hi.as_slice()),
            format!(
                "holds no particle at domain.dx = {} m and {} particles per cell: make the \
                 shape larger or refine domain.dx",
                firn_math::Num(place.dx),
                p.ppc
            ),
        ));
    }
    let centroid = x.iter().fold(Vector::<D>::zeros(), |s, q| s + q) / (x.len().max(1)) as Real;
    let (v0, omega) = (p.velocity, &p.omega);
    let v: Vec<Vector<D>> = x
        .iter()
        .map(|q| {
            let r = q - centroid;
            let mut v = v0;
            if D == 2 {
                v[0] -= omega[0] * r[1];
                v[1] += omega[0] * r[0];
            } else {
                v[0] += omega[1] * r[2] - omega[2] * r[1];
                v[1] += omega[2] * r[0] - omega[0] * r[2];
                v[2] += omega[0] * r[1] - omega[1] * r[0];
            }
            v
        })
        .collect();
    // Check every sampled particle, then keep this build's part.
    let mut sampled = Sampled {
        full: x.len(),
        kept: Vec::new(),
        max_speed: v.iter().map(|v| v.norm()).fold(0.0, Real::max),
        outside: None,
    };
    for (k, q) in x.iter().enumerate() {
        let at = (p.name.as_str(), k);
        if let Err(e) =
            firn_sim::place::check_start(&place.origin, place.dx, place.cells, place.kernel, at, q)
        {
            sampled.outside = Some(e);
            break;
        }
    }
    let keys: Vec<bool> = x
        .iter()
        .map(|q| {
            (place.keep)(
                i,
                firn_sim::place::particle_key(&place.origin, place.dx, place.kernel, q),
            )
        })
        .collect();
    sampled.kept = (0..x.len() as u32).filter(|&k| keys[k as usize]).collect();
    // What a model derives from all of the body's particles (snow's largest hardness) reads
    // `all_x`: the whole sample when only a part is kept.
    let (x, v, all_x): (Vec<Vector<D>>, Vec<Vector<D>>, Option<Vec<Vector<D>>>) =
        if sampled.kept.len() == x.len() {
            (x, v, None)
        } else {
            let (kx, kv) = sampled
                .kept
                .iter()
                .map(|&k| (x[k as usize], v[k as usize]))
                .unzip();
            (kx, kv, Some(x))
        };
    let ms = p.material_span.clone();
    let body = p
        .model
        .into_body(p.name, x, v, volume, all_x.as_deref())
        .map_err(|e| cx.material_err(ms, &f("material"), e))?;
    Ok((body, sampled))
}
