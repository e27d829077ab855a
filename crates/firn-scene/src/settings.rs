//! `[domain]` and `[sim]`: the grid, the walls and the time stepping, validated.

use crate::ctx::Ctx;
use crate::error::SceneError;
use crate::format::Scene;
use firn_math::{KernelKind, Num, Real, Vector};
use firn_sim::{Transfer, WallKind, Walls};

/// The validated `[domain]` and `[sim]` of a scene in dimension `D`.
pub(crate) struct Settings<const D: usize> {
    /// Lower corner of the domain (m).
    pub min: Vector<D>,
    /// Upper corner of the domain (m).
    pub max: Vector<D>,
    /// Grid spacing (m).
    pub dx: Real,
    /// Cells per axis.
    pub cells: [i32; D],
    /// The walls.
    pub walls: Walls,
    /// Frames per second.
    pub fps: f64,
    /// Frames.
    pub frames: u32,
    /// Kernel.
    pub kernel: KernelKind,
    /// Transfer.
    pub transfer: Transfer,
    /// CFL number.
    pub cfl: Real,
    /// Gravity (m/s^2).
    pub gravity: Vector<D>,
    /// Fixed time step (s).
    pub fixed_dt: Option<f64>,
    /// Runaway speed of the guard (m/s).
    pub max_speed: Option<Real>,
    /// The guard's floor on the volume ratio `J` (0: off).
    pub min_volume_ratio: Real,
}

/// Read and check `[domain]` and `[sim]`.
pub(crate) fn settings<const D: usize>(
    scene: &Scene,
    cx: &Ctx<'_>,
) -> Result<Settings<D>, SceneError> {
    let dom = &scene.domain;
    let min = cx.vector::<D>(&dom.min, "domain.min")?;
    let max = cx.vector::<D>(&dom.max, "domain.max")?;
    if (0..D).any(|a| max[a] <= min[a]) {
        return Err(cx.invalid(
            dom.max.span(),
            "domain.max",
            format!("{:?}", dom.max.get_ref()),
            "must exceed domain.min on every axis",
        ));
    }
    let dx = cx.positive(&dom.dx, "domain.dx")?;
    for a in 0..D {
        let cells = (max[a] - min[a]) as f64 / dx as f64;
        if (cells - cells.round()).abs() > 1e-3 * cells.max(1.0) {
            return Err(cx.invalid(
                dom.max.span(),
                "domain.max",
                format!("{:?}", dom.max.get_ref()),
                format!(
                    "the extent along axis {a} is {cells:.3} cells of dx; make it a whole number"
                ),
            ));
        }
        if cells.round() < 1.0 {
            return Err(cx.invalid(
                dom.dx.span(),
                "domain.dx",
                Num(*dom.dx.get_ref()),
                format!(
                    "is larger than the domain's extent {} m along axis {a}; the domain needs \
                     at least one cell per axis (dx a fraction of the extent)",
                    Num(max[a] - min[a])
                ),
            ));
        }
        if cells > (1u64 << 20) as f64 {
            return Err(cx.invalid(
                dom.dx.span(),
                "domain.dx",
                dx,
                format!(
                    "{cells:.0} cells along axis {a}; at most 2^20 (single-precision positions \
                     and block keys)"
                ),
            ));
        }
    }
    let wall_options = [
        ("sticky", WallKind::Sticky),
        ("slip", WallKind::Slip),
        ("separate", WallKind::Separate),
        ("clamped", WallKind::Clamped),
    ];
    let walls_kind = cx.choice(
        &dom.walls,
        "domain.walls",
        &wall_options,
        WallKind::Separate,
    )?;
    let k = &dom.wall_kinds;
    let mut faces = [[None; 2]; 3];
    for (axis, name, face) in [
        (0, "x_min", &k.x_min),
        (0, "x_max", &k.x_max),
        (1, "y_min", &k.y_min),
        (1, "y_max", &k.y_max),
        (2, "z_min", &k.z_min),
        (2, "z_max", &k.z_max),
    ] {
        let Some(v) = face else { continue };
        let field = format!("domain.wall_kinds.{name}");
        if axis >= D {
            return Err(cx.invalid(
                v.span(),
                &field,
                format!("{:?}", v.get_ref()),
                format!("a {D}D scene has no z faces"),
            ));
        }
        faces[axis][name.ends_with("max") as usize] =
            Some(cx.choice(face, &field, &wall_options, walls_kind)?);
    }
    // At least the quadratic stencil's width: thinner walls let material reach the grid edge.
    let thickness = cx.ranged(&dom.wall_thickness, "domain.wall_thickness", 3..=64, 3)? as u32;
    let s = &scene.sim;
    let fps = match &s.fps {
        // Checked as a single-precision value, kept as written (frame times are f64).
        Some(f) => cx.positive(f, "sim.fps").map(|_| *f.get_ref())?,
        None => 24.0,
    };
    let frames = cx.ranged(
        &s.frames,
        "sim.frames",
        0..=i64::from(crate::MAX_FRAMES),
        48,
    )? as u32;
    let kernel = cx.choice(
        &s.kernel,
        "sim.kernel",
        &[
            ("quadratic", KernelKind::Quadratic),
            ("cubic", KernelKind::Cubic),
        ],
        KernelKind::Quadratic,
    )?;
    let flip_alpha = cx.ranged(&s.flip_alpha, "sim.flip_alpha", 0.0..=1.0, 0.95)? as Real;
    let transfer = cx.choice(
        &s.transfer,
        "sim.transfer",
        &[
            ("mls", Transfer::Mls),
            ("apic", Transfer::Apic),
            ("pic", Transfer::Pic),
            ("flip", Transfer::Flip { alpha: flip_alpha }),
        ],
        Transfer::Mls,
    )?;
    let cfl = match &s.cfl {
        Some(c) => {
            let v = *c.get_ref();
            if !(v > 0.0 && v <= 1.0) {
                return Err(cx.invalid(c.span(), "sim.cfl", v, "must be in (0, 1]"));
            }
            v as Real
        }
        None => 0.5,
    };
    let gravity = match &s.gravity {
        Some(g) => cx.vector::<D>(g, "sim.gravity")?,
        None => {
            let mut g = Vector::<D>::zeros();
            g[1] = -9.8;
            g
        }
    };
    let fixed_dt = match &s.dt {
        Some(d) => Some(cx.positive(d, "sim.dt")? as f64),
        None => None,
    };
    let max_speed = match &s.max_speed {
        Some(m) => Some(cx.positive(m, "sim.max_speed")?),
        None => None,
    };
    let min_volume_ratio = match &s.min_volume_ratio {
        Some(m) => {
            let v = *m.get_ref();
            if !(0.0..1.0).contains(&v) {
                return Err(cx.invalid(
                    m.span(),
                    "sim.min_volume_ratio",
                    Num(v),
                    "must be in [0, 1) (0 turns the floor off)",
                ));
            }
            v as Real
        }
        None => firn_sim::DEFAULT_MIN_VOLUME_RATIO,
    };
    let mut cells = [0i32; D];
    for a in 0..D {
        cells[a] = ((max[a] - min[a]) / dx).round() as i32;
    }
    Ok(Settings {
        min,
        max,
        dx,
        cells,
        walls: Walls {
            kind: walls_kind,
            faces,
            thickness,
        },
        fps,
        frames,
        kernel,
        transfer,
        cfl,
        gravity,
        fixed_dt,
        max_speed,
        min_volume_ratio,
    })
}
