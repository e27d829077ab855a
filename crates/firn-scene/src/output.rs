//! `[output]`: what `firn run` writes per frame, checked before any particle exists.

use crate::bodies::Prepared;
use crate::ctx::Ctx;
use crate::error::SceneError;
use crate::format::Scene;
use crate::settings::Settings;
use firn_material::{FixedCorotated, Snapshot};
use firn_math::{Num, Real};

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
    Ok(OutputSettings {
        ply: out.ply,
        preview: out.preview,
        preview_size,
        preview_colour,
        vdb: out.vdb,
        voxel_size,
        vdb_extras,
        checkpoint_every,
    })
}
