//! `[output]`: what `firn run` writes per frame, checked before any particle exists.

use crate::bodies::Prepared;
use crate::ctx::Ctx;
use crate::error::SceneError;
use crate::format::Scene;
use crate::settings::Settings;
use firn_material::{FixedCorotated, Snapshot};
use firn_math::{Num, Real};

/// Naming conventions of the output files (`output.profile`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Profile {
    /// firn's own: frame `N` (frame 0 the initial state) in files numbered `N`, the VDB
    /// velocity grid `v`.
    Firn,
    /// Houdini's: files numbered `$F4` from 1 (frame `N` in file `N + 1`, so a file's number
    /// is Houdini's `$F` at time `$T = ($F - 1) / $FPS`), the VDB velocity grid `vel`, a
    /// `pscale` PLY column.
    Houdini,
}

impl Profile {
    /// Every profile with its name in scene files.
    pub const ALL: [(&'static str, Profile); 2] =
        [("firn", Profile::Firn), ("houdini", Profile::Houdini)];

    /// The number in the names of frame `frame`'s files (`particles_NNNN.ply`, ...).
    pub fn file_number(self, frame: u32) -> u32 {
        match self {
            Profile::Firn => frame,
            Profile::Houdini => frame + 1,
        }
    }

    /// The name of the VDB velocity grid when it is not firn's `v`.
    pub fn velocity_grid(self) -> Option<&'static str> {
        match self {
            Profile::Firn => None,
            Profile::Houdini => Some("vel"),
        }
    }

    /// Whether the PLY carries a `pscale` column (particle radius, m).
    pub fn pscale(self) -> bool {
        self == Profile::Houdini
    }
}

/// An opt-in per-particle PLY quantity (`output.ply_fields`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyField {
    /// Cauchy stress (Pa): six columns `stress_xx stress_yy stress_zz stress_xy stress_yz
    /// stress_xz`.
    Stress,
    /// Hencky strain: six columns `strain_xx` ... `strain_xz`.
    Strain,
    /// Pressure `-tr(sigma) / D` (Pa).
    Pressure,
    /// Von Mises equivalent stress `sqrt(3/2 s:s)` of the 3x3 stress (Pa).
    VonMisesStress,
    /// Speed `|v|` (m/s).
    Speed,
}

impl PlyField {
    /// Every field with its name in scene files.
    pub const ALL: [(&'static str, PlyField); 5] = [
        ("stress", PlyField::Stress),
        ("strain", PlyField::Strain),
        ("pressure", PlyField::Pressure),
        ("von_mises_stress", PlyField::VonMisesStress),
        ("speed", PlyField::Speed),
    ];

    /// The field's name in scene files (and the stem of its PLY columns).
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, f)| *f == self)
            .map_or("", |(n, _)| n)
    }
}

/// The validated `[output]` section.
pub(crate) struct OutputSettings {
    pub ply: bool,
    pub preview: bool,
    pub preview_size: [u32; 2],
    pub preview_colour: Option<String>,
    pub vdb: bool,
    pub voxel_size: Real,
    pub vdb_extras: Vec<String>,
    pub checkpoint_every: u32,
    pub vtk: bool,
    pub ply_fields: Vec<PlyField>,
    pub profile: Profile,
}

/// Read and check `[output]`; `vdb_extras` must name distinct scalars of the scene's models,
/// `preview_colour` "body", "speed" or one of those scalars.
pub(crate) fn output<const D: usize>(
    cx: &Ctx<'_>,
    scene: &Scene,
    set: &Settings<D>,
    bodies: &[Prepared<D>],
) -> Result<OutputSettings, SceneError>
where
    FixedCorotated: Snapshot<D>,
{
    let out = &scene.output;
    let preview_size = out
        .preview_size
        .as_ref()
        .map(|p| *p.get_ref())
        .unwrap_or([640, 480]);
    if preview_size.iter().any(|&p| !(16..=8192).contains(&p)) {
        let span = out.preview_size.as_ref().map(|p| p.span()).unwrap_or(0..0);
        return Err(cx.invalid(
            span,
            "output.preview_size",
            format!("{preview_size:?}"),
            "each side must be 16 ..= 8192 pixels",
        ));
    }
    let voxel_size = match &out.voxel_size {
        Some(v) => cx.positive(v, "output.voxel_size")?,
        None => set.dx,
    };
    let cells = (0..D)
        .map(|a| ((set.max[a] - set.min[a]) / voxel_size) as f64)
        .fold(1.0, |p, n| p * n.max(1.0));
    if cells > 1e12 {
        let span = out.voxel_size.as_ref().map(|v| v.span()).unwrap_or(0..0);
        return Err(cx.invalid(
            span,
            "output.voxel_size",
            Num(voxel_size),
            format!(
                "gives {} voxels over the domain; use at most 1e12 (a coarser voxel)",
                Num(cells.round())
            ),
        ));
    }
    let mut known = vec!["J"];
    for c in bodies.iter().flat_map(|b| b.model.columns()) {
        if !known.contains(&c.name) {
            known.push(c.name);
        }
    }
    let preview_colour = match &out.preview_colour {
        None => None,
        Some(v) if v.get_ref() == "body" => None,
        Some(v) if v.get_ref() == "speed" || known.contains(&v.get_ref().as_str()) => {
            Some(v.get_ref().clone())
        }
        Some(v) => {
            return Err(cx.invalid(
                v.span(),
                "output.preview_colour",
                format!("{:?}", v.get_ref()),
                format!(
                    "is neither \"body\" nor a field of this scene (known: body, speed, {})",
                    known.join(", ")
                ),
            ));
        }
    };
    let mut vdb_extras: Vec<String> = Vec::new();
    if let Some(list) = &out.vdb_extras {
        for name in list.get_ref() {
            if !known.contains(&name.as_str()) {
                return Err(cx.invalid(
                    list.span(),
                    "output.vdb_extras",
                    format!("{name:?}"),
                    format!(
                        "is not a per-particle scalar of this scene's materials (known: {})",
                        known.join(", ")
                    ),
                ));
            }
            if vdb_extras.contains(name) {
                return Err(cx.invalid(
                    list.span(),
                    "output.vdb_extras",
                    format!("{name:?}"),
                    "is listed twice; name each scalar once",
                ));
            }
            vdb_extras.push(name.clone());
        }
    }
    let checkpoint_every = cx.ranged(
        &out.checkpoint_every,
        "output.checkpoint_every",
        0..=1_000_000,
        10,
    )? as u32;
    let mut ply_fields = Vec::new();
    if let Some(list) = &out.ply_fields {
        for name in list.get_ref() {
            let Some(&(_, f)) = PlyField::ALL.iter().find(|(n, _)| n == name) else {
                let known: Vec<&str> = PlyField::ALL.iter().map(|(n, _)| *n).collect();
                return Err(cx.invalid(
                    list.span(),
                    "output.ply_fields",
                    format!("{name:?}"),
                    format!("is not a PLY field (known: {})", known.join(", ")),
                ));
            };
            if ply_fields.contains(&f) {
                return Err(cx.invalid(
                    list.span(),
                    "output.ply_fields",
                    format!("{name:?}"),
                    "is listed twice; name each field once",
                ));
            }
            ply_fields.push(f);
        }
    }
    let profile = match &out.profile {
        None => Profile::Firn,
        Some(p) => match Profile::ALL.iter().find(|(n, _)| n == p.get_ref()) {
            Some(&(_, profile)) => profile,
            None => {
                let known: Vec<&str> = Profile::ALL.iter().map(|(n, _)| *n).collect();
                return Err(cx.invalid(
                    p.span(),
                    "output.profile",
                    format!("{:?}", p.get_ref()),
                    format!("is not an output profile (known: {})", known.join(", ")),
                ));
            }
        },
    };
    Ok(OutputSettings {
        ply: out.ply,
        preview: out.preview,
        preview_size,
        preview_colour,
        vdb: out.vdb,
        voxel_size,
        vdb_extras,
        checkpoint_every,
        vtk: out.vtk,
        ply_fields,
        profile,
    })
}
