//! A Stomakhin-2013 snowball thrown at a wall breaks into chunks; the same ball thrown gently
//! stays in one piece (the control). A 2D plane-strain version of `scenes/snowball.toml` runs in
//! seconds, and the built-in default scene (3D) runs to a quarter second: pieces are the
//! connected components of particles closer than 1.5 particle spacings, found with a hash grid
//! and union-find.

use firn::prelude::*;
use std::collections::HashMap;
use std::path::Path;

/// The scene: the paper's snow (`model = "snow"` alone), a disc of radius 0.1 m (12.8 cells)
/// thrown down at a frictional wall, as in `scenes/snowball.toml`. `VELOCITY` is replaced.
const SCENE: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.0078125
[[body]]
name = "snowball"
particles_per_cell = 4
sampling = "lattice"
velocity = VELOCITY
[body.material]
model = "snow"
[body.shape]
type = "sphere"
centre = [0.6, 0.6]
radius = 0.1
[[collider]]
contact = "separate"
friction = 0.6
[collider.shape]
type = "box"
min = [0.75, 0.05]
max = [0.9, 0.95]
"#;

/// Particle spacing of the scene (m): dx / sqrt(4 particles per cell).
const SPACING: Real = 0.0078125 / 2.0;

/// Sizes of the connected pieces of `x` (largest first), linking particles closer than `link`.
fn pieces<const D: usize>(x: &[Vector<D>], link: Real) -> Vec<usize> {
    let cell =
        |p: &Vector<D>| -> [i32; D] { std::array::from_fn(|a| (p[a] / link).floor() as i32) };
    let mut grid: HashMap<[i32; D], Vec<usize>> = HashMap::new();
    for (i, p) in x.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    let mut parent: Vec<usize> = (0..x.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let offsets = 3usize.pow(D as u32);
    for (i, p) in x.iter().enumerate() {
        let c = cell(p);
        for o in 0..offsets {
            let mut n = c;
            let mut k = o;
            for axis in n.iter_mut() {
                *axis += (k % 3) as i32 - 1;
                k /= 3;
            }
            for &j in grid.get(&n).map_or(&[][..], Vec::as_slice) {
                if j > i && (x[j] - p).norm() < link {
                    let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                    parent[ri] = rj;
                }
            }
        }
    }
    let mut size: HashMap<usize, usize> = HashMap::new();
    for i in 0..x.len() {
        *size.entry(root(&mut parent, i)).or_default() += 1;
    }
    let mut sizes: Vec<usize> = size.into_values().collect();
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    sizes
}

/// Throw the ball at `velocity` (m/s) and return the piece sizes at `t` (s) and the particle count.
fn throw(velocity: [f32; 2], t: f64) -> (Vec<usize>, usize) {
    let src = SCENE.replace("VELOCITY", &format!("{velocity:?}"));
    let path = Path::new("snowball_2d.toml");
    let scene = Scene::parse(&src, path).unwrap();
    let pool = firn::run::pool(2);
    let mut built = scene.build::<2>(&src, path, pool).unwrap();
    built.sim.advance_to(t).unwrap();
    let x = built.sim.bodies()[0].positions();
    (pieces(x, 1.5 * SPACING), x.len())
}

#[test]
fn the_piece_counter_separates_two_discs_and_joins_one() {
    let disc = |cx: Real| {
        sample(
            &Shape::Sphere {
                centre: Vector::<2>::new(cx, 0.5),
                radius: 0.05,
            },
            2.0 * SPACING,
            4,
            Sampling::Lattice,
            0,
        )
        .0
    };
    let mut two = disc(0.3);
    two.extend(disc(0.3 + 0.1 + 2.0 * SPACING));
    let n = two.len();
    assert_eq!(pieces(&two, 1.5 * SPACING), vec![n / 2, n / 2]);
    let mut touching = disc(0.3);
    touching.extend(disc(0.3 + 0.1));
    assert_eq!(pieces(&touching, 1.5 * SPACING).len(), 1);
}

#[test]
fn a_snowball_thrown_at_a_wall_breaks_into_chunks() {
    // 7.2 m/s at 34 degrees below horizontal; it hits the wall after about 0.01 s.
    let (fast, n) = throw([6.0, -4.0], 0.2);
    let chunks: Vec<usize> = fast.iter().copied().filter(|&s| s * 20 >= n).collect();
    assert!(
        chunks.len() >= 2 && chunks[0] * 10 < n * 9,
        "pieces of at least 5% of {n} particles: {chunks:?}"
    );
    assert!(fast.len() > 50, "only {} pieces: {fast:?}", fast.len());

    // Control: the same ball thrown at 0.5 m/s along the same line reaches the wall at 0.1 s
    // and stays in one piece.
    let (slow, n) = throw([0.42, -0.28], 0.2);
    assert_eq!(slow, vec![n], "slow ball split into {} pieces", slow.len());
}

#[test]
fn the_default_scene_breaks_into_four_chunks_in_3d() {
    // The built-in default scene (ball radius 9.6 cells, 8 particles per cell, hardening factor
    // capped at 5) at 0.25 s, 0.2 s after impact: measured 20546, 2574, 1537 and 1305 of 29614
    // particles (69%, 8.7%, 5.2%, 4.4%) and 1535 pieces in all. 35-45 s on 2 threads.
    let src = firn::scene::DEFAULT_SCENE;
    let path = Path::new("default.toml");
    let scene = Scene::parse(src, path).unwrap();
    let pool = firn::run::pool(2);
    let mut built = scene.build::<3>(src, path, pool).unwrap();
    built.sim.advance_to(0.25).unwrap();
    let x = built.sim.bodies()[0].positions();
    let n = x.len();
    let spacing = built.sim.config().dx / 2.0;
    let all = pieces(x, 1.5 * spacing);
    let chunks: Vec<usize> = all.iter().copied().filter(|&s| s * 100 >= 3 * n).collect();
    println!(
        "pieces of at least 3% of {n}: {chunks:?}, {} pieces in all",
        all.len()
    );
    assert!(
        chunks.len() >= 4 && chunks[0] * 4 < n * 3,
        "pieces of at least 3% of {n} particles: {chunks:?} ({} pieces)",
        all.len()
    );
}
