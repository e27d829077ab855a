use super::*;
use crate::frame::jacobi3;
use crate::{Matrix3, Quat, SIMD_WIDTH, frame_of, quat_to_matrix, svd, svd_warm};

/// A rotation by `angle` about a fixed oblique axis.
fn rotation(angle: Real) -> Matrix3 {
    let axis = Vector3::new(1.0, -2.0, 0.5).normalize() * (0.5 * angle).sin();
    quat_to_matrix(&[(0.5 * angle).cos(), axis[0], axis[1], axis[2]])
}

/// A batch of matrices from one matrix per lane.
fn lanes_of(m: &[Matrix3; SIMD_WIDTH]) -> LaneMatrix<3> {
    std::array::from_fn(|a| {
        std::array::from_fn(|b| SimdReal::new(std::array::from_fn(|l| m[l][(a, b)])))
    })
}

/// A batch of quaternions from one per lane.
fn quat_lanes(q: &[Quat; SIMD_WIDTH]) -> [SimdReal; 4] {
    [0, 1, 2, 3].map(|c| SimdReal::new(std::array::from_fn(|l| q[l][c])))
}

/// A small deterministic generator in `[-0.5, 0.5)`.
struct Lcg(u32);

impl Lcg {
    fn next(&mut self) -> Real {
        self.0 = self.0.wrapping_mul(1664525).wrapping_add(1013904223);
        (self.0 >> 8) as Real / (1 << 24) as Real - 0.5
    }
}

fn svd_bits(d: &Svd<3>) -> Vec<u32> {
    d.u.iter()
        .chain(d.sigma.iter())
        .chain(d.v.iter())
        .map(|x| x.to_bits())
        .collect()
}

/// Batches of matrices and kept frames as a return mapping sees them: a trial one step from the
/// matrix whose frame is kept, most lanes a small step, some a large one, a stale frame, and
/// lanes that the scalar path must take (inverted, zero, NaN, infinite, a frame of another
/// matrix).
fn batches() -> Vec<([Matrix3; SIMD_WIDTH], [Quat; SIMD_WIDTH])> {
    let mut rng = Lcg(11);
    let mut out = Vec::new();
    for k in 0..96 {
        let mut fs = [Matrix3::identity(); SIMD_WIDTH];
        let mut qs = [crate::QUAT_IDENTITY; SIMD_WIDTH];
        for (l, (f, q)) in fs.iter_mut().zip(qs.iter_mut()).enumerate() {
            let t = (k * SIMD_WIDTH + l) as Real;
            let stretch = Vector3::new(1.0 + 0.3 * rng.next(), 1.0 + 0.3 * rng.next(), 0.9);
            let base = rotation(0.37 * t) * Matrix3::from_diagonal(&stretch) * rotation(-t);
            *q = frame_of(&svd(&base).v);
            let size = [0.0, 1e-5, 1e-3, 2e-2, 0.3][(k + l) % 5];
            let step = Matrix3::identity() + Matrix3::from_fn(|_, _| size * rng.next());
            *f = step * base;
        }
        match k % 6 {
            0 => fs[1] *= Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)),
            1 => fs[2] = Matrix3::zeros(),
            2 => fs[3][(1, 2)] = Real::NAN,
            3 => fs[4][(0, 0)] = Real::INFINITY,
            4 => qs[5] = crate::QUAT_IDENTITY,
            _ => {}
        }
        out.push((fs, qs));
    }
    // Batches that take the shortcuts: every lane a small step from a matrix rotated by less
    // than 120 degrees (Shepperd's first branch).
    for k in 0..24 {
        let mut fs = [Matrix3::identity(); SIMD_WIDTH];
        let mut qs = [crate::QUAT_IDENTITY; SIMD_WIDTH];
        for (l, (f, q)) in fs.iter_mut().zip(qs.iter_mut()).enumerate() {
            let t = 0.005 * (k * SIMD_WIDTH + l) as Real;
            let stretch = Vector3::new(1.3 + 0.1 * rng.next(), 1.1 + 0.1 * rng.next(), 0.9);
            let base = rotation(0.37 * t) * Matrix3::from_diagonal(&stretch) * rotation(-t);
            *q = frame_of(&svd(&base).v);
            // Steps that turn the columns (|gamma| ~ 1e-5, above the tolerance's ~2e-6) by
            // angles below 3e-4, first order (`SMALL_ANGLE` is 1e-3), or not at all.
            let size = [0.0, 1e-5, 3e-5][(k + l) % 3];
            *f = (Matrix3::identity() + Matrix3::from_fn(|_, _| size * rng.next())) * base;
        }
        out.push((fs, qs));
    }
    out
}

/// Each lane of the warm SVD on lanes is bit for bit the scalar warm SVD's, and the lanes it
/// leaves to the scalar are exactly those where the scalar Jacobi gives up.
#[test]
fn the_warm_svd_on_lanes_gives_each_lane_the_bits_of_svd_warm() {
    let (mut on_lanes, mut left) = (0, 0);
    for (fs, qs) in batches() {
        let (d, scalar) = svd_warm_lanes(&lanes_of(&fs), &quat_lanes(&qs));
        for l in 0..SIMD_WIDTH {
            let gives_up = jacobi3(&fs[l], &qs[l]).is_none();
            assert_eq!(scalar & (1 << l) != 0, gives_up, "lane {l}: {}", fs[l]);
            if gives_up {
                left += 1;
                continue;
            }
            on_lanes += 1;
            assert_eq!(
                svd_bits(&d.lane(l)),
                svd_bits(&svd_warm(&fs[l], &qs[l])),
                "lane {l}: {}",
                fs[l]
            );
        }
    }
    assert!(
        on_lanes > 4 * left && left > 0,
        "{on_lanes} on lanes, {left} left"
    );
}

/// The frame of each lane, the rebuilds, and a lane set from a scalar SVD, bit for bit.
#[test]
fn frames_and_rebuilds_on_lanes_give_each_lane_the_scalar_bits() {
    let mut rng = Lcg(5);
    // Batches whose every lane takes Shepperd's first branch, and batches that mix branches.
    let (mut first, mut mixed) = (0, 0);
    for (fs, qs) in batches() {
        let (mut d, scalar) = svd_warm_lanes(&lanes_of(&fs), &quat_lanes(&qs));
        for l in 0..SIMD_WIDTH {
            if scalar & (1 << l) != 0 {
                d.set_lane(l, &svd_warm(&fs[l], &qs[l]));
            }
        }
        let s: Column = std::array::from_fn(|_| SimdReal::new(std::array::from_fn(|_| rng.next())));
        let (rebuilt, q) = (d.rebuild(&s), frame_of_lanes(&d.v));
        if (0..SIMD_WIDTH).all(|l| svd_warm(&fs[l], &qs[l]).v.trace() > 0.0) {
            first += 1;
        } else {
            mixed += 1;
        }
        for l in 0..SIMD_WIDTH {
            let one = svd_warm(&fs[l], &qs[l]);
            assert_eq!(svd_bits(&d.lane(l)), svd_bits(&one), "lane {l}");
            let sl = Vector3::from_fn(|i, _| s[i].as_array()[l]);
            let bits = |m: Matrix3| m.map(Real::to_bits);
            assert_eq!(
                bits(crate::lane_matrix(&rebuilt, l)),
                bits(one.rebuild(&sl))
            );
            let ql: Quat = std::array::from_fn(|c| q[c].as_array()[l]);
            assert_eq!(ql.map(Real::to_bits), frame_of(&one.v).map(Real::to_bits));
        }
    }
    assert!(
        first >= 8 && mixed >= 8,
        "{first} first-branch, {mixed} mixed"
    );
    // Every branch of Shepperd's method: rotations by pi about each axis, and near identity.
    let turns = [
        Matrix3::identity(),
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0)),
        rotation(3.0),
        rotation(-2.5),
        rotation(1e-4),
        rotation(3.1),
    ];
    let q = frame_of_lanes(&lanes_of(&turns));
    for (l, m) in turns.iter().enumerate() {
        let ql: Quat = std::array::from_fn(|c| q[c].as_array()[l]);
        assert_eq!(ql.map(Real::to_bits), frame_of(m).map(Real::to_bits), "{m}");
    }
}
