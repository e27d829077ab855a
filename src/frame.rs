//! The files of one frame: PLY particles, the OpenVDB volume, the VTK grid (and its `.pvd`
//! collection) and the PNG preview ([`crate::preview`]), written from a simulation that holds
//! the whole scene (one process, or rank 0 of a distributed run after gathering), plus one
//! rank's PLY part (`--parts`; the volume and preview of a `--parts` frame are
//! [`crate::volume::write_parts`] and [`crate::preview::write_parts`]).

use crate::run::RunError;
use firn_io::{PlyParticles, PvdEntry, ScalarColumn, VtkArray, VtkPoints, VtkValues, write_ply};
use firn_math::Matrix;
use firn_scene::{BuiltScene, PlyField, Profile};
use firn_sim::{ParticleTensor, Simulation};
use std::path::{Path, PathBuf};

/// Colour of a body in previews, by material (water blue, snow white, sand tan, solids pink,
/// green and orange, ...): the `nth` body of a material (counting from 0) takes the
/// material's `nth` colour, and past those a tint of one towards a categorical colour, so two
/// bodies of one material differ.
fn body_colour(model: &str, nth: usize) -> [u8; 3] {
    let palette: &[[u8; 3]] = match model {
        "fluid" => &[[60, 130, 220]],
        "snow" => &[[240, 244, 250]],
        "sand" => &[[214, 180, 122]],
        "von-mises" => &[[170, 175, 185]],
        "fracture" => &[[150, 210, 225]],
        "fixed-corotated" | "neo-hookean" => &[[230, 90, 120], [120, 200, 90], [240, 180, 60]],
        _ => &[[200, 200, 200]],
    };
    let base = palette[nth % palette.len()];
    if nth < palette.len() {
        return base;
    }
    let tint = firn_io::categorical(nth - palette.len());
    std::array::from_fn(|k| ((u16::from(base[k]) * 2 + u16::from(tint[k]) * 3) / 5) as u8)
}

/// What every frame's files hold, fixed for the run: body colours, material names, the
/// per-particle columns of the scene's models, the opt-in PLY fields and the file naming.
pub(crate) struct FrameLayout {
    /// Preview colour of each body.
    pub(crate) colours: Vec<[u8; 3]>,
    materials: Vec<&'static str>,
    /// Material index of each body.
    body_material: Vec<u8>,
    pub(crate) columns: Vec<firn_material::Column>,
    ply_fields: Vec<PlyField>,
    /// How files are named and which conventions they follow.
    pub(crate) profile: Profile,
}

impl FrameLayout {
    pub(crate) fn of<const D: usize>(b: &BuiltScene<D>) -> Self {
        let bodies = b.sim.bodies();
        let mut materials: Vec<&'static str> = Vec::new();
        let mut body_material = Vec::with_capacity(bodies.len());
        for body in bodies {
            let m = body.model_name();
            let k = match materials.iter().position(|&n| n == m) {
                Some(k) => k,
                None => {
                    materials.push(m);
                    materials.len() - 1
                }
            };
            body_material.push(k as u8);
        }
        let colours = bodies
            .iter()
            .enumerate()
            .map(|(i, body)| {
                let m = body.model_name();
                let nth = bodies[..i].iter().filter(|o| o.model_name() == m).count();
                body_colour(m, nth)
            })
            .collect();
        FrameLayout {
            colours,
            materials,
            body_material,
            columns: b.sim.output_columns(),
            ply_fields: b.ply_fields.clone(),
            profile: b.profile,
        }
    }

    /// The name of `frame`'s file `STEM_NNNN.EXT`, numbered as the profile says.
    pub(crate) fn file(&self, stem: &str, frame: u32, ext: &str) -> String {
        format!("{stem}_{:04}.{ext}", self.profile.file_number(frame))
    }
}

/// Name of the VTK collection of a run's frames.
pub(crate) const PVD_NAME: &str = "particles.pvd";

/// Positions, velocities and body ids of all particles as 3D arrays (z = 0 in 2D).
pub(crate) fn flatten<const D: usize>(
    sim: &Simulation<D>,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let n = sim.num_particles();
    let mut x = Vec::with_capacity(n);
    let mut v = Vec::with_capacity(n);
    let mut id = Vec::with_capacity(n);
    for (bi, body) in sim.bodies().iter().enumerate() {
        for (p, q) in body.positions().iter().zip(body.velocities()) {
            let mut a = [0.0; 3];
            let mut c = [0.0; 3];
            a[..D].copy_from_slice(p.as_slice());
            c[..D].copy_from_slice(q.as_slice());
            x.push(a);
            v.push(c);
            id.push(bi as u32);
        }
    }
    (x, v, id)
}

/// A named per-particle column of floats.
pub(crate) type Column = (String, Vec<f32>);

/// Per-particle columns of all bodies: `J` first, then the scene's model columns.
pub(crate) fn particle_columns<const D: usize>(
    sim: &Simulation<D>,
    cols: &[firn_material::Column],
) -> Vec<Column> {
    let n = sim.num_particles();
    let mut j = Vec::with_capacity(n);
    for body in sim.bodies() {
        j.extend((0..body.len()).map(|i| body.volume_ratio(i)));
    }
    let mut out = vec![("J".to_string(), j)];
    for c in cols {
        let mut v = Vec::with_capacity(n);
        for body in sim.bodies() {
            body.column(c, &mut v);
        }
        out.push((c.name.to_string(), v));
    }
    out
}

/// `kind` of every particle as a 3x3 tensor, row by row (2D: zero z row and column).
fn tensors_3x3<const D: usize>(sim: &Simulation<D>, kind: ParticleTensor) -> Vec<[f32; 9]> {
    let embed = |m: &Matrix<D>| {
        let mut t = [0.0; 9];
        for r in 0..D {
            for c in 0..D {
                t[3 * r + c] = m[(r, c)];
            }
        }
        t
    };
    sim.particle_tensors(kind).iter().map(embed).collect()
}

/// The stress and strain tensors a frame's files need, each computed at most once.
struct Tensors {
    stress: Option<Vec<[f32; 9]>>,
    strain: Option<Vec<[f32; 9]>>,
}

impl Tensors {
    /// The tensors `ply_fields` (in the PLY, when `ply`) and the VTK grid (when `vtk`) use.
    fn of<const D: usize>(sim: &Simulation<D>, fields: &[PlyField], ply: bool, vtk: bool) -> Self {
        let wants = |f: &[PlyField]| vtk || ply && fields.iter().any(|x| f.contains(x));
        let stress = [
            PlyField::Stress,
            PlyField::Pressure,
            PlyField::VonMisesStress,
        ];
        Tensors {
            stress: wants(&stress).then(|| tensors_3x3(sim, ParticleTensor::CauchyStress)),
            strain: wants(&[PlyField::Strain])
                .then(|| tensors_3x3(sim, ParticleTensor::HenckyStrain)),
        }
    }
}

/// Row-major indices of the six components of a symmetric 3x3 tensor, with their suffixes.
const SYMMETRIC: [(&str, usize); 6] = [
    ("xx", 0),
    ("yy", 4),
    ("zz", 8),
    ("xy", 1),
    ("yz", 5),
    ("xz", 2),
];

/// The PLY's columns beyond `J` and the model scalars: `pscale` (Houdini profile), then the
/// scene's opt-in fields in its order.
fn extra_ply_columns<const D: usize>(
    sim: &Simulation<D>,
    layout: &FrameLayout,
    (v, j): (&[[f32; 3]], &[f32]),
    t: &Tensors,
) -> Vec<Column> {
    let mut out = Vec::new();
    if layout.profile.pscale() {
        let mut r = Vec::with_capacity(j.len());
        for body in sim.bodies() {
            let v0 = body.particle_volume();
            let k = r.len();
            r.extend(j[k..k + body.len()].iter().map(|&jp| radius::<D>(jp * v0)));
        }
        out.push(("pscale".to_string(), r));
    }
    let stress = t.stress.as_deref().unwrap_or(&[]);
    for f in &layout.ply_fields {
        match f {
            PlyField::Stress | PlyField::Strain => {
                let src = match f {
                    PlyField::Stress => stress,
                    _ => t.strain.as_deref().unwrap_or(&[]),
                };
                for (suffix, k) in SYMMETRIC {
                    let name = format!("{}_{suffix}", f.name());
                    out.push((name, src.iter().map(|m| m[k]).collect()));
                }
            }
            PlyField::Pressure => {
                let p = stress.iter().map(|m| -(m[0] + m[4] + m[8]) / D as f32);
                out.push((f.name().to_string(), p.collect()));
            }
            PlyField::VonMisesStress => {
                out.push((f.name().to_string(), stress.iter().map(von_mises).collect()));
            }
            PlyField::Speed => {
                let speed = v
                    .iter()
                    .map(|w| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt());
                out.push((f.name().to_string(), speed.collect()));
            }
        }
    }
    out
}

/// Radius (m) of a sphere (disc in 2D) of volume (area) `volume`.
fn radius<const D: usize>(volume: f32) -> f32 {
    if D == 2 {
        (volume / std::f32::consts::PI).sqrt()
    } else {
        (3.0 * volume / (4.0 * std::f32::consts::PI)).cbrt()
    }
}

/// Von Mises equivalent stress `sqrt(3/2 s:s)` of a 3x3 stress `m` (row-major), `s` its
/// deviator.
fn von_mises(m: &[f32; 9]) -> f32 {
    let mean = (m[0] + m[4] + m[8]) / 3.0;
    let mut ss = 0.0;
    for (k, x) in m.iter().enumerate() {
        let d = if k % 4 == 0 { x - mean } else { *x };
        ss += d * d;
    }
    (1.5 * ss).sqrt()
}

/// Write the outputs of `frame`; returns the files written.
pub(crate) fn write_frame<const D: usize>(
    b: &BuiltScene<D>,
    out: &Path,
    frame: u32,
    layout: &FrameLayout,
) -> Result<Vec<PathBuf>, RunError> {
    let mut files = Vec::new();
    if !(b.ply || b.preview || b.vdb || b.vtk) {
        return Ok(files);
    }
    let (x, v, id) = flatten(&b.sim);
    let scalar_preview = crate::preview::needs_columns(b);
    let cols = if b.ply || b.vtk || !b.vdb_extras.is_empty() || scalar_preview {
        particle_columns(&b.sim, &layout.columns)
    } else {
        Vec::new()
    };
    let tensors = Tensors::of(&b.sim, &layout.ply_fields, b.ply, b.vtk);
    if b.ply {
        let path = out.join(layout.file("particles", frame, "ply"));
        write_particles(&b.sim, layout, &path, (&x, &v, &id), &cols, &tensors)?;
        files.push(path);
    }
    if b.vtk {
        let path = out.join(layout.file("particles", frame, "vtu"));
        write_grid(&b.sim, layout, &path, (&x, &v, &id), &cols, &tensors)?;
        files.push(path);
        files.push(write_collection(out, layout, (frame, None), b.fps)?);
    }
    if b.vdb {
        let path = out.join(layout.file("volume", frame, "vdb"));
        crate::volume::write(b, layout.profile, &path, (&x, &v, &id), &cols)?;
        files.push(path);
    }
    if b.preview {
        let path = out.join(layout.file("preview", frame, "png"));
        crate::preview::write(b, layout, &path, frame, (&x, &v, &id), &cols)?;
        files.push(path);
    }
    Ok(files)
}

/// Material index and stable id of every particle, in file order (`body` from [`flatten`]).
fn materials_and_ids<const D: usize>(
    sim: &Simulation<D>,
    layout: &FrameLayout,
    body: &[u32],
) -> (Vec<u8>, Vec<u32>) {
    let material = body
        .iter()
        .map(|&i| layout.body_material[i as usize])
        .collect();
    let ids = sim.bodies().iter().flat_map(|b| b.ids()).copied().collect();
    (material, ids)
}

/// Write the PLY of `sim`'s particles (`x`, `v`, body ids and the columns as from
/// [`flatten`] and [`particle_columns`], the tensors of the opt-in fields) to `path`.
fn write_particles<const D: usize>(
    sim: &Simulation<D>,
    layout: &FrameLayout,
    path: &Path,
    (x, v, id): (&[[f32; 3]], &[[f32; 3]], &[u32]),
    cols: &[Column],
    tensors: &Tensors,
) -> Result<(), RunError> {
    let (material, particle_id) = materials_and_ids(sim, layout, id);
    let extra = extra_ply_columns(sim, layout, (v, &cols[0].1), tensors);
    let scalars: Vec<ScalarColumn> = cols
        .iter()
        .chain(&extra)
        .map(|(name, values)| ScalarColumn { name, values })
        .collect();
    let ply = PlyParticles {
        positions: x,
        velocities: v,
        body_id: id,
        id: &particle_id,
        material: &material,
        materials: &layout.materials,
        scalars: &scalars,
    };
    write_ply(path, &ply)?;
    Ok(())
}

/// Write the `.vtu` of `sim`'s particles (as [`write_particles`]) with the full stress and
/// strain tensors.
fn write_grid<const D: usize>(
    sim: &Simulation<D>,
    layout: &FrameLayout,
    path: &Path,
    (x, v, id): (&[[f32; 3]], &[[f32; 3]], &[u32]),
    cols: &[Column],
    tensors: &Tensors,
) -> Result<(), RunError> {
    let (material, particle_id) = materials_and_ids(sim, layout, id);
    let velocity: Vec<f32> = v.iter().flatten().copied().collect();
    let flat =
        |t: &Option<Vec<[f32; 9]>>| -> Vec<f32> { t.iter().flatten().flatten().copied().collect() };
    let (stress, strain) = (flat(&tensors.stress), flat(&tensors.strain));
    let float = |components, values| VtkValues::Float { components, values };
    let mut arrays = vec![
        VtkArray {
            name: "velocity",
            values: float(3, &velocity),
        },
        VtkArray {
            name: "body",
            values: VtkValues::UInt(id),
        },
        VtkArray {
            name: "id",
            values: VtkValues::UInt(&particle_id),
        },
        VtkArray {
            name: "material",
            values: VtkValues::UChar(&material),
        },
    ];
    arrays.extend(cols.iter().map(|(name, values)| VtkArray {
        name,
        values: float(1, values),
    }));
    arrays.push(VtkArray {
        name: "stress",
        values: float(9, &stress),
    });
    arrays.push(VtkArray {
        name: "strain",
        values: float(9, &strain),
    });
    let points = VtkPoints {
        positions: x,
        arrays: &arrays,
    };
    firn_io::write_vtu(path, &points)?;
    Ok(())
}

/// One rank's PLY part of `frame`, `particles_NNNN.part_RRRR.ply`: its particles in binned
/// order, body by body, with the header of the whole run's file (see [`crate::parts`]).
pub(crate) fn write_part<const D: usize>(
    sim: &mut Simulation<D>,
    layout: &FrameLayout,
    out: &Path,
    frame: u32,
    rank: usize,
    (ply, vtk): (bool, bool),
) -> Result<Vec<PathBuf>, RunError> {
    sim.sort_particles();
    let (x, v, id) = flatten(sim);
    let cols = particle_columns(sim, &layout.columns);
    let tensors = Tensors::of(sim, &layout.ply_fields, ply, vtk);
    let number = layout.profile.file_number(frame);
    let mut files = Vec::new();
    if ply {
        let path = out.join(crate::parts::part_name(number, rank));
        write_particles(sim, layout, &path, (&x, &v, &id), &cols, &tensors)?;
        files.push(path);
    }
    if vtk {
        let path = out.join(crate::parts::vtu_part_name(number, rank));
        write_grid(sim, layout, &path, (&x, &v, &id), &cols, &tensors)?;
        files.push(path);
    }
    Ok(files)
}

/// Rewrite `particles.pvd` for frames `0..=frame`: `frame` itself as written now (whole, or
/// `pieces` per-rank pieces of a `--parts` run), the frames before it from what is on disk:
/// a whole `.vtu` as part 0, or else its per-rank pieces as parts `0..ranks`, so a run that
/// mixes both (frame 0 is always whole) or was resumed on another rank count opens as one
/// time series. Returns the collection's path.
pub(crate) fn write_collection(
    out: &Path,
    layout: &FrameLayout,
    (frame, pieces): (u32, Option<usize>),
    fps: f64,
) -> Result<PathBuf, RunError> {
    let mut files: Vec<(f64, String, u32)> = Vec::new();
    for k in 0..=frame {
        let time = f64::from(k) / fps;
        let number = layout.profile.file_number(k);
        let piece = |rank: usize| crate::parts::vtu_part_name(number, rank);
        let whole = layout.file("particles", k, "vtu");
        match pieces.filter(|_| k == frame) {
            Some(ranks) => files.extend((0..ranks).map(|r| (time, piece(r), r as u32))),
            None if k == frame || out.join(&whole).is_file() => files.push((time, whole, 0)),
            None => {
                let on_disk = (0..).take_while(|&r| out.join(piece(r)).is_file());
                files.extend(on_disk.map(|r| (time, piece(r), r as u32)));
            }
        }
    }
    let entries: Vec<PvdEntry> = files
        .iter()
        .map(|(time, file, part)| PvdEntry {
            time: *time,
            file,
            part: *part,
        })
        .collect();
    let path = out.join(PVD_NAME);
    firn_io::write_pvd(&path, &entries)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::pool;
    use firn_scene::Scene;

    #[test]
    fn every_body_has_its_own_colour_even_two_of_one_material() {
        let body = |name: &str, model: &str, x: f32| {
            format!(
                "[[body]]\nname = \"{name}\"\n[body.material]\nmodel = \"{model}\"\n\
                 youngs_modulus = 1e4\npoisson_ratio = 0.3\ndensity = 400.0\n\
                 [body.shape]\ntype = \"sphere\"\ncentre = [{x}, 0.5]\nradius = 0.05\n"
            )
        };
        let src = format!(
            "dim = 2\n[domain]\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\ndx = 0.03125\n{}{}{}{}",
            body("a", "snow", 0.2),
            body("b", "snow", 0.4),
            body("c", "fixed-corotated", 0.6),
            body("d", "fixed-corotated", 0.8),
        ) + &body("e", "snow", 0.2).replace("0.5]", "0.8]")
            + &body("f", "snow", 0.4).replace("0.5]", "0.8]");
        let path = Path::new("bodies.toml");
        let scene = Scene::parse(&src, path).unwrap();
        let b = scene.build::<2>(&src, path, pool(1)).unwrap();
        let colours = FrameLayout::of(&b).colours;
        assert_eq!(colours.len(), 6);
        // The first body of a material keeps the material's colour.
        assert_eq!(colours[0], body_colour("snow", 0));
        for i in 0..6 {
            for j in i + 1..6 {
                let diff: i32 = (0..3)
                    .map(|k| (i32::from(colours[i][k]) - i32::from(colours[j][k])).abs())
                    .sum();
                assert!(
                    diff > 60,
                    "bodies {i} and {j}: {:?} {:?}",
                    colours[i],
                    colours[j]
                );
            }
        }
    }
}
