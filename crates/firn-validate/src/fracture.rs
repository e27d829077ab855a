//! Fracture validation (damage model of `firn_material::Fracture`, 2D plane strain): energy
//! balance of a fast glass impact, fragment counts against impact speed, a notched plate
//! cracking from its notch tip, and the dissipated fracture energy at two resolutions.
//!
//! The scenarios are public functions so that `tests/fracture.rs` can run them cheaply (coarse
//! grid, short times) and the `firn validate` cases expensively.

use crate::report::{CaseReport, ValidateError};
use firn_material::{FixedCorotated, Fracture, FractureState};
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{
    AnyBody, Body, BodyDyn, Collider, ColliderShape, ContactKind, SimConfig, Simulation,
};
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

/// Particles per cell of every fracture scenario (2 x 2 in 2D).
const PPC: u32 = 4;

/// Damage above which a particle counts as cracked (fragments, crack paths).
pub const CRACKED: Real = 0.5;

/// The `glass` preset's constants (E = 1e7 Pa, nu = 0.22, rho = 2500 kg/m^3, f_t = 5e4 Pa,
/// G_f = 5 J/m^2) with the crack band on the grid spacing `dx` (m).
pub fn glass(dx: Real) -> Result<Fracture, ValidateError> {
    Fracture::new(1e7, 0.22, 2500.0, 5e4, 5.0, dx).map_err(|e| ValidateError::Setup(e.to_string()))
}

/// The fracture body of `sim` (body 0) with its states.
fn fracture_body(sim: &Simulation<2>) -> Result<&Body<2, Fracture>, ValidateError> {
    sim.bodies()
        .first()
        .and_then(|b| b.as_any().downcast_ref::<Body<2, Fracture>>())
        .ok_or_else(|| ValidateError::Setup("body 0 is not a 2D fracture body".into()))
}

/// Energy per unit volume (J/m^3) dissipated by the linear softening law of `m` once the
/// history strain is `kappa`: the area under the uniaxial curve `sigma = E e (1 - d(e))` up to
/// `kappa` less the elastic energy still recoverable there, `1/2 E (1 - d) kappa^2`. It is
/// `G_f / h` for a fully broken particle (Bazant and Oh 1983).
pub fn dissipated_density(m: &Fracture, kappa: Real) -> f64 {
    let (e0, ef) = (m.eps_0 as f64, m.eps_f as f64);
    let e = youngs(m);
    let k = (kappa as f64).max(0.0);
    if k <= e0 {
        return 0.0;
    }
    // sigma(e) = f_t (ef - e) / (ef - e0) on [e0, ef]: the work is the triangle's area up to k.
    let ft = e * e0;
    let kk = k.min(ef);
    let sigma_k = ft * (ef - kk) / (ef - e0);
    let work = 0.5 * ft * e0 + 0.5 * (ft + sigma_k) * (kk - e0);
    work - 0.5 * sigma_k * kk
}

/// Young's modulus (Pa) of `m` from its Lamé parameters.
fn youngs(m: &Fracture) -> f64 {
    let (mu, l) = (m.lame.mu as f64, m.lame.lambda as f64);
    mu * (3.0 * l + 2.0 * mu) / (l + mu)
}

/// Connected pieces of intact material: particles with damage below [`CRACKED`] joined when
/// closer than `link` (m). Returns the piece sizes, largest first.
pub fn fragments(x: &[Vector2], damage: &[Real], link: Real) -> Vec<usize> {
    let labels = pieces(x, damage, link);
    let mut sizes: HashMap<usize, usize> = HashMap::new();
    for l in labels.into_iter().flatten() {
        *sizes.entry(l).or_default() += 1;
    }
    let mut out: Vec<usize> = sizes.into_values().collect();
    out.sort_unstable_by(|a, b| b.cmp(a));
    out
}

/// The piece of every particle as in [`fragments`] (`None` for cracked particles).
pub fn pieces(x: &[Vector2], damage: &[Real], link: Real) -> Vec<Option<usize>> {
    let intact: Vec<usize> = (0..x.len()).filter(|&i| damage[i] < CRACKED).collect();
    let cell = |p: &Vector2| ((p.x / link).floor() as i64, (p.y / link).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (k, &i) in intact.iter().enumerate() {
        grid.entry(cell(&x[i])).or_default().push(k);
    }
    let mut parent: Vec<usize> = (0..intact.len()).collect();
    fn root(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    let link2 = link * link;
    for (k, &i) in intact.iter().enumerate() {
        let (cx, cy) = cell(&x[i]);
        for ox in -1..=1 {
            for oy in -1..=1 {
                let Some(near) = grid.get(&(cx + ox, cy + oy)) else {
                    continue;
                };
                for &n in near {
                    if n > k && (x[intact[n]] - x[i]).norm_squared() < link2 {
                        let (a, b) = (root(&mut parent, k), root(&mut parent, n));
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
    }
    let mut labels = vec![None; x.len()];
    for (k, &i) in intact.iter().enumerate() {
        labels[i] = Some(root(&mut parent, k));
    }
    labels
}

/// Positions and damage of the fracture body.
fn damage_field(b: &Body<2, Fracture>) -> (Vec<Vector2>, Vec<Real>) {
    let m = b.material();
    let d: Vec<Real> = b.states().iter().map(|s| m.damage_of(s)).collect();
    (b.positions().to_vec(), d)
}

/// Whether any particle is within `cells` grid cells of the domain walls.
fn near_walls(sim: &Simulation<2>, cells: Real) -> bool {
    let c = sim.config();
    let margin = cells * c.dx;
    sim.bodies().iter().any(|b| {
        b.positions().iter().any(|p| {
            (0..2).any(|a| p[a] < c.domain_min[a] + margin || p[a] > c.domain_max[a] - margin)
        })
    })
}

/// What a pane impact did.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactOutcome {
    /// Largest excess of `KE + elastic energy` over the collider's work, over all steps (J/m;
    /// > 0 means energy was created).
    pub max_excess: f64,
    /// Work done by the collider at the end (J/m).
    pub work: f64,
    /// Kinetic plus elastic energy at the end (J/m).
    pub energy: f64,
    /// Intact pieces with at least [`MIN_FRAGMENT`] particles at the end.
    pub fragments: usize,
    /// Particles with damage >= 1 at the end.
    pub broken: usize,
    /// Particles in the pane.
    pub particles: usize,
    /// Simulated time reached (s); short of the requested end when fragments neared a wall.
    pub time: f64,
}

/// Smallest intact piece counted as a fragment (particles; 4 = one cell's worth at 4 per cell).
pub const MIN_FRAGMENT: usize = 4;

/// A free glass pane (0.6 m x 0.04 m, 2D, no gravity) hit in the middle by a sphere collider
/// (radius 0.05 m, `separate` contact) moving down at `speed` (m/s), run to `t_end` (s) or
/// until material comes within 6 cells of a wall. The collider's work is
/// `V . (P(t) - P(0))`: it is the only external force (no gravity, walls not reached).
pub fn pane_impact(
    pool: Arc<rayon::ThreadPool>,
    speed: Real,
    dx: Real,
    t_end: f64,
) -> Result<ImpactOutcome, ValidateError> {
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.gravity = [0.0, 0.0];
    let (top, radius) = (0.49, 0.05);
    let vel = [0.0, -speed];
    cfg.colliders.push(Collider {
        shape: ColliderShape::Sphere {
            centre: [0.5, top + radius + dx],
            radius,
        },
        kind: ContactKind::Separate,
        friction: 0.0,
        velocity: vel,
    });
    let shape = Shape::Box {
        min: Vector2::new(0.2, 0.45),
        max: Vector2::new(0.8, top),
    };
    let (x, vol) = sample(&shape, dx, PPC, Sampling::Jittered, 1);
    let v = vec![Vector2::zeros(); x.len()];
    let body: AnyBody<2> = Box::new(Body::new("pane", glass(dx)?, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let p0 = sim.diagnostics().momentum;
    let balance = |sim: &Simulation<2>| {
        let d = sim.diagnostics();
        let work: f64 = (0..2)
            .map(|a| vel[a] as f64 * (d.momentum[a] - p0[a]))
            .sum();
        (d.kinetic_energy + d.elastic_energy, work)
    };
    let mut max_excess = f64::MIN;
    let (mut energy, mut work) = (0.0, 0.0);
    while sim.time() < t_end && !near_walls(&sim, 6.0) {
        let dt = sim.stable_dt().min(t_end - sim.time());
        sim.step(dt)?;
        (energy, work) = balance(&sim);
        max_excess = max_excess.max(energy - work);
    }
    let b = fracture_body(&sim)?;
    let (x, d) = damage_field(b);
    let pieces = fragments(&x, &d, 1.5 * dx / 2.0);
    Ok(ImpactOutcome {
        max_excess,
        work,
        energy,
        fragments: pieces.iter().filter(|&&n| n >= MIN_FRAGMENT).count(),
        broken: d.iter().filter(|&&d| d >= 1.0).count(),
        particles: x.len(),
        time: sim.time(),
    })
}

/// What the notched plate did.
#[derive(Clone, Debug, PartialEq)]
pub struct NotchOutcome {
    /// The notch tip (m).
    pub tip: Vector2,
    /// Particles that first passed [`CRACKED`] (all those of the first step where any did).
    pub first: Vec<Vector2>,
    /// Largest distance of those from the notch's end face (the tip, m).
    pub first_distance: Real,
    /// Fraction of the one-cell-wide columns between the tip and the far edge that hold a
    /// cracked particle within a quarter plate height of the notch line.
    pub crossed: f64,
    /// Mean `|y - y_notch|` of the cracked particles beyond the tip (m).
    pub crack_offset: Real,
    /// Intact pieces (>= [`MIN_FRAGMENT`] particles) at the end.
    pub pieces: usize,
    /// Whether no intact piece reaches both the upper and the lower quarter of the plate
    /// (a crack has cut it in two).
    pub separated: bool,
    /// Simulated time (s).
    pub time: f64,
}

/// A 2D glass plate (0.2 m x 0.2 m) with an edge notch (from the left edge to the tip at
/// x = 0.06 m, mid height; 0.03 m wide, so its faces are clear of each other's grid nodes)
/// pulled apart along y: elastic tabs (fixed-corotated, the glass's E, nu and rho) 0.02 m
/// tall continue it above and below, and sticky grips on the tabs' outer halves move at
/// +-0.1 m/s. Everything starts at the matching uniform strain rate (0.83 /s), so no wave
/// runs from the grips, and the grips' corners stress the tough tabs, not the glass. Runs to
/// `t_end` (s).
pub fn notched_plate(
    pool: Arc<rayon::ThreadPool>,
    dx: Real,
    t_end: f64,
) -> Result<NotchOutcome, ValidateError> {
    let (lo, side, tab) = (Vector2::new(0.4, 0.4), 0.2, 0.02);
    let (depth, width) = (0.06, 0.03);
    let yc = lo.y + 0.5 * side;
    let tip = Vector2::new(lo.x + depth, yc);
    let pull = 0.1;
    let rate = 2.0 * pull / (side + 2.0 * tab);
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.gravity = [0.0, 0.0];
    for (y0, y1, v) in [
        (lo.y - 2.0 * tab, lo.y - 0.5 * tab, -pull),
        (lo.y + side + 0.5 * tab, lo.y + side + 2.0 * tab, pull),
    ] {
        cfg.colliders.push(Collider {
            shape: ColliderShape::Box {
                min: [lo.x - tab, y0],
                max: [lo.x + side + tab, y1],
            },
            kind: ContactKind::Sticky,
            friction: 0.0,
            velocity: [0.0, v],
        });
    }
    let stretching = |x: &[Vector2]| -> Vec<Vector2> {
        x.iter()
            .map(|p| Vector2::new(0.0, rate * (p.y - yc)))
            .collect()
    };
    let shape = Shape::Box {
        min: lo,
        max: lo + Vector2::new(side, side),
    };
    let (x, vol) = sample(&shape, dx, PPC, Sampling::Lattice, 0);
    let x: Vec<Vector2> = x
        .into_iter()
        .filter(|p| !(p.x < tip.x && (p.y - yc).abs() < 0.5 * width))
        .collect();
    let v = stretching(&x);
    let mut bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("plate", glass(dx)?, x, v, vol))];
    let tough =
        FixedCorotated::new(1e7, 0.22, 2500.0).map_err(|e| ValidateError::Setup(e.to_string()))?;
    for y0 in [lo.y - tab, lo.y + side] {
        let shape = Shape::Box {
            min: Vector2::new(lo.x, y0),
            max: Vector2::new(lo.x + side, y0 + tab),
        };
        let (x, vol) = sample(&shape, dx, PPC, Sampling::Lattice, 0);
        let v = stretching(&x);
        bodies.push(Box::new(Body::new("tab", tough, x, v, vol)));
    }
    let mut sim = Simulation::new(cfg, bodies, pool)?;
    let columns = ((lo.x + side - tip.x) / dx).floor() as usize;
    let crossing = |x: &[Vector2], d: &[Real]| {
        let mut hit = vec![false; columns];
        for (p, &di) in x.iter().zip(d) {
            if di >= CRACKED && p.x >= tip.x && (p.y - yc).abs() < 0.25 * side {
                let c = ((p.x - tip.x) / dx) as usize;
                if c < columns {
                    hit[c] = true;
                }
            }
        }
        hit.iter().filter(|&&h| h).count() as f64 / columns as f64
    };
    let mut first = Vec::new();
    let mut crossed = 0.0;
    while sim.time() < t_end {
        let dt = sim.stable_dt().min(t_end - sim.time());
        sim.step(dt)?;
        let (x, d) = damage_field(fracture_body(&sim)?);
        if first.is_empty() {
            first = (0..x.len())
                .filter(|&i| d[i] >= CRACKED)
                .map(|i| x[i])
                .collect();
        }
        crossed = crossing(&x, &d);
    }
    let (x, d) = damage_field(fracture_body(&sim)?);
    let beyond: Vec<Real> = (0..x.len())
        .filter(|&i| d[i] >= CRACKED && x[i].x >= tip.x)
        .map(|i| (x[i].y - yc).abs())
        .collect();
    let crack_offset = beyond.iter().sum::<Real>() / beyond.len().max(1) as Real;
    let link = 1.5 * dx / 2.0;
    let labels = pieces(&x, &d, link);
    let (mut upper, mut lower) = (HashSet::new(), HashSet::new());
    for (p, l) in x.iter().zip(&labels) {
        match l {
            Some(l) if p.y > yc + 0.25 * side => {
                upper.insert(*l);
            }
            Some(l) if p.y < yc - 0.25 * side => {
                lower.insert(*l);
            }
            _ => {}
        }
    }
    let separated = upper.is_disjoint(&lower);
    // Distance to the notch's end face, the segment x = tip.x, |y - yc| <= width / 2.
    let to_tip = |p: &Vector2| {
        let dy = ((p.y - yc).abs() - 0.5 * width).max(0.0);
        (p.x - tip.x).hypot(dy)
    };
    Ok(NotchOutcome {
        tip,
        first_distance: first.iter().map(to_tip).fold(Real::NAN, Real::max),
        first,
        crossed,
        crack_offset,
        pieces: fragments(&x, &d, link)
            .iter()
            .filter(|&&n| n >= MIN_FRAGMENT)
            .count(),
        separated,
        time: sim.time(),
    })
}

/// What the bar pulled apart dissipated.
#[derive(Clone, Debug, PartialEq)]
pub struct BarOutcome {
    /// Energy dissipated by softening, `sum_p V_p dissipated_density(kappa_p)` (J/m).
    pub dissipated: f64,
    /// `dissipated` per unit crack area (J/m^2): divided by the net section (m).
    pub per_area: f64,
    /// Particles with damage >= 1.
    pub broken: usize,
    /// Intact pieces (>= [`MIN_FRAGMENT`] particles) at the end.
    pub pieces: usize,
}

/// A 2D glass bar (0.6 m x 0.1 m) with two opposite notches 0.02 m deep at mid length, pulled
/// apart along x by sticky grips on its ends moving at +-0.3 m/s from the matching uniform
/// strain rate, run to `t_end` (s). The notches (given in metres) are resolution independent,
/// so the dissipated energy per crack area should not depend on `dx`.
pub fn notched_bar(
    pool: Arc<rayon::ThreadPool>,
    dx: Real,
    t_end: f64,
) -> Result<BarOutcome, ValidateError> {
    let (lo, len, h) = (Vector2::new(0.2, 0.45), 0.6, 0.1);
    let (depth, width) = (0.02, 0.01);
    let xc = lo.x + 0.5 * len;
    let pull = 0.05;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.gravity = [0.0, 0.0];
    let grip = 2.0 * dx;
    for (x0, x1, v) in [
        (lo.x - grip, lo.x + grip, -pull),
        (lo.x + len - grip, lo.x + len + grip, pull),
    ] {
        cfg.colliders.push(Collider {
            shape: ColliderShape::Box {
                min: [x0, lo.y - grip],
                max: [x1, lo.y + h + grip],
            },
            kind: ContactKind::Sticky,
            friction: 0.0,
            velocity: [v, 0.0],
        });
    }
    let shape = Shape::Box {
        min: lo,
        max: lo + Vector2::new(len, h),
    };
    let (x, vol) = sample(&shape, dx, PPC, Sampling::Lattice, 0);
    let x: Vec<Vector2> = x
        .into_iter()
        .filter(|p| {
            !((p.x - xc).abs() < 0.5 * width && (p.y < lo.y + depth || p.y > lo.y + h - depth))
        })
        .collect();
    let rate = 2.0 * pull / len;
    let v = x
        .iter()
        .map(|p| Vector2::new(rate * (p.x - xc), 0.0))
        .collect();
    let body: AnyBody<2> = Box::new(Body::new("bar", glass(dx)?, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    sim.advance_to(t_end)?;
    let b = fracture_body(&sim)?;
    let m = b.material();
    let vp = b.particle_volume() as f64;
    let states: &[FractureState<2>] = b.states();
    let dissipated: f64 = states
        .iter()
        .map(|s| vp * dissipated_density(m, s.kappa))
        .sum();
    let (x, d) = damage_field(b);
    let pieces = fragments(&x, &d, 1.5 * dx / 2.0);
    Ok(BarOutcome {
        dissipated,
        per_area: dissipated / (h - 2.0 * depth) as f64,
        broken: d.iter().filter(|&&d| d >= 1.0).count(),
        pieces: pieces.iter().filter(|&&n| n >= MIN_FRAGMENT).count(),
    })
}

/// `fracture-energy-balance`: kinetic plus elastic energy of a glass pane hit at 8 m/s never
/// exceeds the work the collider did (dissipation makes it smaller).
pub(crate) fn energy_balance_case(
    pool: Arc<rayon::ThreadPool>,
) -> Result<CaseReport, ValidateError> {
    let o = pane_impact(pool, 8.0, 1.0 / 256.0, 0.02)?;
    Ok(CaseReport::new(
        "fracture-energy-balance",
        "max over steps of (KE + elastic - collider work) / final work",
        o.max_excess,
        0.0,
        o.max_excess / o.work,
        1e-3,
        format!(
            "8 m/s, dx 1/256: work {:.1} J/m, KE + elastic {:.1} J/m at t = {:.4} s; {} of {} \
             particles broken, {} fragments",
            o.work, o.energy, o.time, o.broken, o.particles, o.fragments
        ),
    ))
}

/// `fracture-fragments`: the number of intact pieces rises with impact speed from 0.5 to
/// 4 m/s; 8 m/s is reported too (most of the pane is then fully damaged).
pub(crate) fn fragments_case(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let speeds = [0.5, 1.0, 2.0, 4.0];
    let mut counts = Vec::new();
    for s in speeds {
        counts.push(pane_impact(pool.clone(), s, 1.0 / 256.0, 0.015)?.fragments);
    }
    let fast = pane_impact(pool, 8.0, 1.0 / 256.0, 0.015)?;
    let rising = counts.windows(2).all(|w| w[1] > w[0]);
    let (first, last) = (counts[0], counts[counts.len() - 1]);
    let mut r = CaseReport::new(
        "fracture-fragments",
        "fragments at 4 m/s (reference: at 0.5 m/s); must rise strictly",
        last as f64,
        first as f64,
        0.0,
        0.0,
        format!(
            "speeds {speeds:?} m/s -> fragments {counts:?} (dx 1/256, t = 15 ms); at 8 m/s {} \
             fragments with {} of {} particles fully broken",
            fast.fragments, fast.broken, fast.particles
        ),
    );
    r.pass = rising;
    Ok(r)
}

/// `fracture-notch`: a notched plate under tension cracks from the notch tip, across.
pub(crate) fn notch_case(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let dx = 1.0 / 256.0;
    let o = notched_plate(pool, dx, 0.02)?;
    let mut r = CaseReport::new(
        "fracture-notch",
        "distance of the first cracked particles from the notch tip (m)",
        o.first_distance as f64,
        0.0,
        o.first_distance as f64,
        (3.0 * dx) as f64,
        format!(
            "{} first cracked particles; {:.0}% of the columns past the tip cracked within a \
             quarter height (must be >= 95%); cut in two: {} (must be); mean crack offset {:.4} \
             m; {} intact pieces; dx 1/256, t = {:.4} s",
            o.first.len(),
            100.0 * o.crossed,
            o.separated,
            o.crack_offset,
            o.pieces,
            o.time
        ),
    );
    r.pass = r.pass && o.crossed >= 0.95 && o.separated;
    Ok(r)
}

/// `fracture-energy-resolution`: the energy dissipated per crack area by a notched bar pulled
/// apart at dx and dx/2 agree within 20%.
pub(crate) fn resolution_case(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let coarse = notched_bar(pool.clone(), 1.0 / 128.0, 0.03)?;
    let fine = notched_bar(pool, 1.0 / 256.0, 0.03)?;
    let err = (fine.per_area - coarse.per_area).abs() / coarse.per_area;
    Ok(CaseReport::new(
        "fracture-energy-resolution",
        "dissipated energy per crack area at dx/2 vs dx (J/m^2)",
        fine.per_area,
        coarse.per_area,
        err,
        0.2,
        format!(
            "dx 1/128: {:.2} J/m^2 ({} broken, {} pieces); dx 1/256: {:.2} J/m^2 ({} broken, {} \
             pieces); G_f = 5 J/m^2",
            coarse.per_area, coarse.broken, coarse.pieces, fine.per_area, fine.broken, fine.pieces
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fully_broken_particle_has_dissipated_g_f_per_band_volume() {
        let h = 1.0 / 128.0;
        let m = glass(h).unwrap();
        assert_eq!(dissipated_density(&m, 0.5 * m.eps_0), 0.0);
        let mid = dissipated_density(&m, 0.5 * (m.eps_0 + m.eps_f));
        let full = dissipated_density(&m, 2.0 * m.eps_f);
        assert!(mid > 0.0 && mid < full, "{mid} {full}");
        assert!(
            (full * h as f64 - 5.0).abs() < 1e-3 * 5.0,
            "{}",
            full * h as f64
        );
    }

    #[test]
    fn a_cracked_row_splits_a_lattice_into_two_fragments() {
        let s = 0.01;
        let x: Vec<Vector2> = (0..20)
            .flat_map(|i| (0..11).map(move |j| Vector2::new(i as Real * s, j as Real * s)))
            .collect();
        let intact = vec![0.0; x.len()];
        assert_eq!(fragments(&x, &intact, 1.5 * s), vec![x.len()]);
        let cracked: Vec<Real> = x
            .iter()
            .map(|p| {
                if (p.y - 5.0 * s).abs() < 0.5 * s {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        assert_eq!(fragments(&x, &cracked, 1.5 * s), vec![100, 100]);
    }
}
