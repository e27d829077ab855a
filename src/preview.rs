//! `preview_NNNN.png`: the particles coloured by body or by a field (with its legend), the
//! colliders in grey at their current position, and the frame stamp (drawn, and recorded as
//! PNG text for `firn render`); from a simulation that holds the whole scene ([`write`]), or
//! with `--parts` rendered by the ranks in parts without gathering the particles
//! ([`write_parts`]): the same bytes either way.
//!
//! In parts, the ranks add up the fixed-point sums that place the key light (integers), join
//! their shadow maps by a texel-wise maximum and the range of the colouring field by a
//! maximum (exact, in any order); each rank splats its own particles, in its share of the
//! file order, into a canvas of the whole image and sends rank 0 only the pixels they cover
//! (depth, colour and body of each). Rank 0 joins them into its canvas by depth, equal
//! depths going to the earlier particle in the file (body by body, rank by rank:
//! [`firn_io::PreviewCanvas::composite`]), and draws the colliders, outlines, legend and
//! stamp as one process does. No rank holds another's particles; a rank's message is at most
//! its covered pixels.

use crate::frame::{Column, FrameLayout, flatten, particle_columns};
use crate::run::RunError;
use firn_io::{
    ColourScale, FrameStamp, PointSum, PreviewRender, PreviewScene, PreviewSettings, Rgb8Image,
    render_preview, write_png_with_text,
};
use firn_math::{Real, Vector};
use firn_mpi::{Comm, CommExt};
use firn_scene::BuiltScene;
use firn_sim::{ColliderShape, Simulation};
use std::path::{Path, PathBuf};

/// The preview of `b` frames its domain at the scene's preview size.
fn settings<const D: usize>(b: &BuiltScene<D>) -> PreviewSettings {
    let cfg = b.sim.config();
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    lo[..D].copy_from_slice(&cfg.domain_min);
    hi[..D].copy_from_slice(&cfg.domain_max);
    PreviewSettings {
        width: b.preview_size[0],
        height: b.preview_size[1],
        bounds_min: lo,
        bounds_max: hi,
        dim: D,
    }
}

/// Whether the preview of `b` is coloured by a per-particle column (from
/// [`particle_columns`]) rather than by body or speed.
pub(crate) fn needs_columns<const D: usize>(b: &BuiltScene<D>) -> bool {
    b.preview && b.preview_colour.as_deref().is_some_and(|c| c != "speed")
}

/// The field the preview is coloured by, with its unit and each particle's value (`v` the
/// velocities, `cols` the columns when [`needs_columns`]); `None` to colour by body.
fn field<'a, const D: usize>(
    b: &'a BuiltScene<D>,
    v: &[[f32; 3]],
    cols: &[Column],
) -> Option<(&'a str, &'static str, Vec<f32>)> {
    let name = b.preview_colour.as_deref()?;
    Some(if name == "speed" {
        let speed = v
            .iter()
            .map(|q| q.iter().map(|c| c * c).sum::<f32>().sqrt())
            .collect();
        (name, "m/s", speed)
    } else {
        let values = cols
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, values)| values.clone())
            .unwrap_or_default();
        (name, "", values)
    })
}

/// Each particle's colour: on `scale` from its value, or its body's (`id`).
fn colours(
    layout: &FrameLayout,
    id: &[u32],
    scale: Option<&(ColourScale, Vec<f32>)>,
) -> Vec<[u8; 3]> {
    match scale {
        Some((scale, values)) => values.iter().map(|&q| scale.colour(q)).collect(),
        None => id.iter().map(|&i| layout.colours[i as usize]).collect(),
    }
}

/// The legend of `scale` and the frame stamp drawn on `img`, written to `path`.
fn save<const D: usize>(
    b: &BuiltScene<D>,
    path: &Path,
    frame: u32,
    mut img: Rgb8Image,
    scale: Option<&ColourScale>,
) -> Result<(), RunError> {
    if let Some(scale) = scale {
        scale.draw_legend(&mut img);
    }
    let stamp = FrameStamp {
        frame,
        time: Some(b.sim.time()),
    };
    stamp.draw(&mut img);
    write_png_with_text(path, &img, &stamp.to_png_text())?;
    Ok(())
}

/// The preview of a simulation that holds the whole scene (`x`, `v` and body ids as from
/// [`flatten`], `cols` from [`particle_columns`] when [`needs_columns`]).
pub(crate) fn write<const D: usize>(
    b: &BuiltScene<D>,
    layout: &FrameLayout,
    path: &Path,
    frame: u32,
    (x, v, id): (&[[f32; 3]], &[[f32; 3]], &[u32]),
    cols: &[Column],
) -> Result<(), RunError> {
    let scale = field(b, v, cols)
        .map(|(name, unit, values)| (ColourScale::fit(name, unit, &values), values));
    let colours = colours(layout, id, scale.as_ref());
    let colliders = collider_points(&b.sim).concat();
    let scene = PreviewScene {
        positions: x,
        colours: &colours,
        bodies: id,
        colliders: &colliders,
        radius: 0.5 * b.sim.config().dx,
    };
    let img = render_preview(&settings(b), &scene);
    save(b, path, frame, img, scale.as_ref().map(|s| &s.0))
}

/// The range of the finite values of every rank's `range` (a maximum of the negated least and
/// of the greatest: exact).
fn global_range(comm: &mut dyn Comm, range: Option<(f32, f32)>) -> Option<(f32, f32)> {
    let mut v = range.map_or([f64::NEG_INFINITY; 2], |(lo, hi)| {
        [-f64::from(lo), f64::from(hi)]
    });
    comm.max_f64(&mut v);
    (v[0] > f64::NEG_INFINITY).then(|| (-v[0] as f32, v[1] as f32))
}

/// The sum of every rank's `sum` (integers: exact).
fn global_sum(comm: &mut dyn Comm, sum: PointSum) -> PointSum {
    let words = [sum.sum[0], sum.sum[1], sum.sum[2], sum.count];
    comm.all_gather_u64(&words)
        .iter()
        .map(|w| PointSum {
            sum: [w[0], w[1], w[2]],
            count: w[3],
        })
        .fold(PointSum::default(), |a, b| a + b)
}

/// Every rank's shadow map joined into the whole scene's: the texel-wise maximum (f32 values
/// as f64, exactly).
fn join_shadows(comm: &mut dyn Comm, heights: &mut [f32]) {
    let mut wide: Vec<f64> = heights.iter().map(|&h| f64::from(h)).collect();
    comm.max_f64(&mut wide);
    for (h, w) in heights.iter_mut().zip(wide) {
        *h = w as f32;
    }
}

/// `--parts`: the preview of `frame` rendered in parts (module docs). Collective; rank 0
/// writes `preview_NNNN.png` and returns its path, the other ranks `None`.
pub(crate) fn write_parts<const D: usize>(
    comm: &mut dyn Comm,
    b: &mut BuiltScene<D>,
    layout: &FrameLayout,
    out: &Path,
    frame: u32,
) -> Result<Option<PathBuf>, RunError> {
    b.sim.sort_particles();
    let (x, v, id) = flatten(&b.sim);
    let cols = if needs_columns(b) {
        particle_columns(&b.sim, &layout.columns)
    } else {
        Vec::new()
    };
    let scale = field(b, &v, &cols).map(|(name, unit, values)| {
        let range = global_range(comm, ColourScale::finite_range(&values));
        (ColourScale::spanning(name, unit, range), values)
    });
    let colours = colours(layout, &id, scale.as_ref());
    let colliders = collider_points(&b.sim).concat();
    let scene = PreviewScene {
        positions: &x,
        colours: &colours,
        bodies: &id,
        colliders: &colliders,
        radius: 0.5 * b.sim.config().dx,
    };
    let settings = settings(b);
    let material = global_sum(comm, PointSum::of(&settings, &x));
    let mut render = PreviewRender::prepare(&settings, &scene, material);
    join_shadows(comm, render.shadow_heights_mut());
    let mut canvas = render.canvas();
    render.splat_particles(&mut canvas, &scene);
    if comm.rank() != 0 {
        comm.exchange(vec![(0, canvas.fragments())]);
        return Ok(None);
    }
    for (_, part) in comm.exchange(Vec::new()) {
        canvas.composite(&part)?;
    }
    let img = render.finish(canvas, &colliders);
    let path = out.join(layout.file("preview", frame, "png"));
    save(b, &path, frame, img, scale.as_ref().map(|s| &s.0))?;
    Ok(Some(path))
}

/// Most lattice points examined per collider when drawing it.
const COLLIDER_LATTICE_MAX: f64 = 4e6;

/// Per collider, the points on a lattice of spacing about dx/2 lying in a one-spacing shell
/// just inside its surface (at the current time), clipped to the domain: what a preview draws
/// for the walls and spheres material hits.
fn collider_points<const D: usize>(sim: &Simulation<D>) -> Vec<Vec<[f32; 3]>> {
    let cfg = sim.config();
    let t = sim.time() as Real;
    let mut all = Vec::with_capacity(cfg.colliders.len());
    for c in &cfg.colliders {
        let mut pts = Vec::new();
        // Lattice over the collider's bounds (planes: the whole domain), clipped to the domain.
        let shift = Vector::<D>::from(c.velocity) * t;
        let (mut lo, mut hi) = (
            Vector::<D>::from(cfg.domain_min),
            Vector::<D>::from(cfg.domain_max),
        );
        let bounds = match &c.shape {
            ColliderShape::Plane { .. } => None,
            ColliderShape::Box { min, max } => Some((Vector::from(*min), Vector::from(*max))),
            ColliderShape::Sphere { centre, radius } => {
                let cen = Vector::<D>::from(*centre);
                Some((cen.add_scalar(-radius), cen.add_scalar(*radius)))
            }
        };
        if let Some((a, b)) = bounds {
            for ax in 0..D {
                lo[ax] = lo[ax].max(a[ax] + shift[ax]);
                hi[ax] = hi[ax].min(b[ax] + shift[ax]);
            }
        }
        if (0..D).any(|ax| hi[ax] <= lo[ax]) {
            all.push(pts);
            continue;
        }
        let mut h = 0.5 * cfg.dx;
        let count = |h: Real| {
            (0..D)
                .map(|ax| ((hi[ax] - lo[ax]) / h) as f64 + 1.0)
                .product::<f64>()
        };
        while count(h) > COLLIDER_LATTICE_MAX {
            h *= 1.5;
        }
        let n: Vec<usize> = (0..D)
            .map(|ax| ((hi[ax] - lo[ax]) / h) as usize + 1)
            .collect();
        let total: usize = n.iter().product();
        for flat in 0..total {
            let mut x = Vector::<D>::zeros();
            let mut rem = flat;
            for ax in 0..D {
                x[ax] = lo[ax] + (rem % n[ax]) as Real * h;
                rem /= n[ax];
            }
            let (d, _) = c.sdf(&x, t);
            if d <= 0.0 && d > -h {
                let mut p = [0.0; 3];
                p[..D].copy_from_slice(x.as_slice());
                pts.push(p);
            }
        }
        all.push(pts);
    }
    all
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::pool;
    use firn_scene::Scene;

    #[test]
    fn colliders_are_drawn_as_a_shell_inside_their_surface() {
        let src = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.03125
[[body]]
name = "drop"
preset = "water"
[body.shape]
type = "sphere"
centre = [0.5, 0.7]
radius = 0.1
[[collider]]
[collider.shape]
type = "box"
min = [0.2, 0.2]
max = [0.6, 0.4]
[[collider]]
velocity = [1.0, 0.0]
[collider.shape]
type = "sphere"
centre = [0.2, 0.7]
radius = 0.05
"#;
        let path = Path::new("colliders.toml");
        let scene = Scene::parse(src, path).unwrap();
        let mut b = scene.build::<2>(src, path, pool(1)).unwrap();
        b.sim.advance_to(0.1).unwrap();
        let pts = collider_points(&b.sim);
        assert_eq!(pts.len(), 2);
        let h = 0.5 * 0.03125;
        for (k, points) in pts.iter().enumerate() {
            for p in points {
                let x = Vector::<2>::new(p[0], p[1]);
                let (d, _) = b.sim.config().colliders[k].sdf(&x, 0.1);
                assert!(d <= 0.0 && d > -h, "point {p:?} at distance {d}");
                if k == 1 {
                    // The sphere moved 0.1 m along x.
                    assert!((x - Vector::<2>::new(0.3, 0.7)).norm() <= 0.05 + 1e-6);
                }
            }
        }
        let (boxed, round) = (pts[0].len(), pts[1].len());
        // About one point per spacing along each outline.
        let perimeter = 2.0 * (0.4 + 0.2) / h;
        assert!(
            (boxed as f32) > 0.8 * perimeter && (boxed as f32) < 1.3 * perimeter,
            "{boxed}"
        );
        assert!(round > 10, "{round}");
    }
}
