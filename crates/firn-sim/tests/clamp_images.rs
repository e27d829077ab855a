//! Clamped planes are the method of images on the grid (`clamp.rs`): a body against clamped
//! planes must get, in its first step, what the same body gets with its image bodies placed
//! behind the planes and no planes at all. An image across one plane carries the negated
//! velocity, across two the velocity itself, across three the negated one (the odd extension
//! about each plane). From rest, undeformed, without gravity, the two grids agree up to the
//! order of the sums, so every particle's new velocity and `C` agree to rounding: the images
//! behind a corner of two or three planes included.
//!
//! A clamped domain face is the clamped plane on its wall layer's innermost node: the same
//! bits as that collider, step after step.

use firn_material::{Constitutive, FixedCorotated};
use firn_math::{KernelKind, Matrix, Real, Vector};
use firn_sim::{
    AnyBody, Body, BodyDyn, Collider, ColliderShape, ContactKind, SimConfig, Simulation, Transfer,
    WallKind,
};
use std::collections::HashMap;
use std::sync::Arc;

fn pool() -> Arc<rayon::ThreadPool> {
    Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a thread pool"),
    )
}

const DX: Real = 1.0 / 32.0;
/// The planes' position on every axis: node 16.
const X0: Real = 0.5;

/// A box of `n` particles per axis, 2 per cell, from the corner `X0` on every axis, moving in
/// a field with a gradient along every axis (so that no node sum is symmetric by chance).
fn corner_box<const D: usize>(n: usize) -> (Vec<Vector<D>>, Vec<Vector<D>>) {
    let h = DX / 2.0;
    let mut x = Vec::new();
    let mut v = Vec::new();
    for k in 0..n.pow(D as u32) {
        let p = Vector::<D>::from_fn(|a, _| {
            let i = (k / n.pow(a as u32)) % n;
            X0 + (i as Real + 0.5) * h
        });
        let u = Vector::<D>::from_fn(|a, _| {
            0.2 + 0.1 * a as Real + 0.7 * (p[(a + 1) % D] - X0) - 0.4 * (p[a] - X0)
        });
        x.push(p);
        v.push(u);
    }
    (x, v)
}

/// A clamped plane across axis `axis` at `at` (m), the material on its `+axis` side.
fn clamped_plane<const D: usize>(axis: usize, at: Real) -> Collider<D> {
    let mut point = [0.0; D];
    let mut normal = [0.0; D];
    point[axis] = at;
    normal[axis] = 1.0;
    Collider {
        shape: ColliderShape::Plane { point, normal },
        kind: ContactKind::Clamped,
        friction: 0.0,
        velocity: [0.0; D],
    }
}

fn jelly() -> FixedCorotated {
    FixedCorotated::new(2e3, 0.3, 1000.0).expect("valid constants")
}

/// One step of the corner box against clamped planes on the first `planes` axes (`images`
/// false) or, with `images`, with its image bodies behind them and no planes: the box's
/// particles after it, by id, as `(x, v, C)`.
fn first_step<const D: usize>(
    transfer: Transfer,
    kernel: KernelKind,
    planes: usize,
    images: bool,
) -> HashMap<u32, (Vector<D>, Vector<D>, Matrix<D>)>
where
    FixedCorotated: Constitutive<D>,
    Body<D, FixedCorotated>: BodyDyn<D>,
{
    let mut cfg = SimConfig::<D>::unit_box(DX);
    cfg.gravity = [0.0; D];
    cfg.transfer = transfer;
    cfg.kernel = kernel;
    cfg.fixed_dt = Some(2e-4);
    let (x, v) = corner_box::<D>(8);
    let volume = (DX / 2.0).powi(D as i32);
    let real = x.len();
    let mut bodies: Vec<AnyBody<D>> = vec![Box::new(Body::new(
        "box",
        jelly(),
        x.clone(),
        v.clone(),
        volume,
    ))];
    if images {
        // Every nonempty set of the clamped axes: reflect across each, negate once per axis.
        for set in 1..(1usize << planes) {
            let flip = |a: usize| set & (1 << a) != 0;
            let sign = if set.count_ones() % 2 == 1 { -1.0 } else { 1.0 };
            let xi = x
                .iter()
                .map(|p| Vector::<D>::from_fn(|a, _| if flip(a) { 2.0 * X0 - p[a] } else { p[a] }))
                .collect();
            let vi = v.iter().map(|u| u * sign).collect();
            let name = format!("image {set}");
            bodies.push(Box::new(Body::new(name, jelly(), xi, vi, volume)));
        }
    } else {
        cfg.colliders
            .extend((0..planes).map(|a| clamped_plane::<D>(a, X0)));
    }
    let mut sim = Simulation::new(cfg, bodies, pool()).expect("a valid scene");
    sim.step(2e-4).expect("a stable step");
    let b = &sim.bodies()[0];
    assert_eq!(b.len(), real);
    // The first body's ids are 0 .. real in both runs.
    (0..real)
        .map(|i| {
            (
                b.ids()[i],
                (b.positions()[i], b.velocities()[i], b.affine()[i]),
            )
        })
        .collect()
}

/// Largest difference of `v` and of `C` between the clamped run and the imaged one, and the
/// largest `|v|` and `|C|` entry of the imaged run.
fn compare<const D: usize>(
    transfer: Transfer,
    kernel: KernelKind,
    planes: usize,
) -> ((Real, Real), (Real, Real))
where
    FixedCorotated: Constitutive<D>,
    Body<D, FixedCorotated>: BodyDyn<D>,
{
    let clamped = first_step::<D>(transfer, kernel, planes, false);
    let imaged = first_step::<D>(transfer, kernel, planes, true);
    let (mut dv, mut dc, mut v, mut c) = (0.0 as Real, 0.0 as Real, 0.0 as Real, 0.0 as Real);
    for (id, (xi, vi, ci)) in &imaged {
        let (xc, vc, cc) = &clamped[id];
        assert!(
            (xc - xi).amax() <= DX * 1e-3,
            "particle {id} moved elsewhere"
        );
        dv = dv.max((vc - vi).amax());
        dc = dc.max((cc - ci).amax());
        v = v.max(vi.amax());
        c = c.max(ci.amax());
    }
    ((dv, dc), (v, c))
}

fn assert_images<const D: usize>(transfer: Transfer, kernel: KernelKind, planes: usize)
where
    FixedCorotated: Constitutive<D>,
    Body<D, FixedCorotated>: BodyDyn<D>,
{
    let ((dv, dc), (v, c)) = compare::<D>(transfer, kernel, planes);
    eprintln!(
        "{D}D, {planes} planes, {transfer:?}, {kernel:?}: |dv| {dv:.2e} of {v:.2e}, |dC| {dc:.2e} \
         of {c:.2e}"
    );
    // Rounding of f32 sums taken in another order. Measured: |dv| <= 6e-8 of 0.46 m/s and
    // |dC| <= 1.2e-5 of 14 1/s. With the nodes behind two or three planes left sticky (before
    // corners had images) the 2D corner gave |dv| 2.8e-4 and the 3D one |dC| 6.8e-2; with the
    // node on a plane left unfolded, FLIP gave |dv| 4e-2.
    assert!(dv <= 1e-5 * v.max(1.0), "velocity: {dv:e} of {v:e}");
    assert!(dc <= 1e-5 * c.max(1.0), "affine velocity: {dc:e} of {c:e}");
}

#[test]
fn a_body_in_a_clamped_corner_moves_as_it_does_between_its_images_in_2d() {
    assert_images::<2>(Transfer::Flip { alpha: 0.0 }, KernelKind::Quadratic, 2);
    assert_images::<2>(Transfer::Pic, KernelKind::Quadratic, 2);
    assert_images::<2>(Transfer::Flip { alpha: 0.95 }, KernelKind::Quadratic, 1);
    assert_images::<2>(Transfer::Mls, KernelKind::Quadratic, 1);
    assert_images::<2>(Transfer::Mls, KernelKind::Quadratic, 2);
    assert_images::<2>(Transfer::Apic, KernelKind::Cubic, 2);
    assert_images::<2>(Transfer::Flip { alpha: 0.95 }, KernelKind::Quadratic, 2);
}

#[test]
fn a_body_in_a_clamped_corner_moves_as_it_does_between_its_images_in_3d() {
    assert_images::<3>(Transfer::Mls, KernelKind::Quadratic, 3);
    assert_images::<3>(Transfer::Flip { alpha: 0.95 }, KernelKind::Cubic, 3);
}

/// Particles after each step, in stored order: positions, velocities, `C`.
type History = Vec<(Vec<Vector<2>>, Vec<Vector<2>>, Vec<Matrix<2>>)>;

/// A beam under gravity in the corner of the domain's x_min and y_min faces: with `faces`, those
/// faces of that kind; without, separate faces and clamped collider planes on their wall
/// layers' innermost node (node `thickness - 1`).
fn corner_beam(faces: Option<WallKind>, steps: usize) -> History {
    let dx = 1.0 / 64.0;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.walls.thickness = 4;
    let x0 = 3.0 * dx;
    if faces.is_some() {
        cfg.walls.faces[0][0] = faces;
        cfg.walls.faces[1][0] = faces;
    } else {
        cfg.colliders
            .extend((0..2).map(|a| clamped_plane::<2>(a, x0)));
    }
    let h = dx / 2.0;
    let mut x = Vec::new();
    for i in 0..48 {
        for j in 0..12 {
            x.push(Vector::<2>::new(
                x0 + (i as Real + 0.5) * h,
                x0 + (j as Real + 0.5) * h,
            ));
        }
    }
    let v = vec![Vector::<2>::zeros(); x.len()];
    let body = Body::new("beam", jelly(), x, v, h * h);
    let mut sim = Simulation::new(cfg, vec![Box::new(body)], pool()).expect("a valid scene");
    let mut out = Vec::new();
    for _ in 0..steps {
        let dt = sim.stable_dt();
        sim.step(dt).expect("a stable step");
        let b = &sim.bodies()[0];
        out.push((
            b.positions().to_vec(),
            b.velocities().to_vec(),
            b.affine().to_vec(),
        ));
    }
    out
}

#[test]
fn a_clamped_domain_face_gives_the_bits_of_a_clamped_plane_on_its_innermost_wall_node() {
    let walls = corner_beam(Some(WallKind::Clamped), 40);
    let planes = corner_beam(None, 40);
    assert!(
        walls == planes,
        "the clamped faces differ from the clamped planes"
    );
    // The faces act: sticky ones give other bits.
    let sticky = corner_beam(Some(WallKind::Sticky), 40);
    assert!(sticky[39].0 != walls[39].0);
}
