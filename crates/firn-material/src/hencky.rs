//! Kirchhoff stress of isotropic energies written in principal Hencky (log) strain, made safe
//! for near-degenerate and inverted elements.

use firn_math::{Lane, Matrix, Real, Svd, SymTensor, Vector, svd};

/// Smallest principal stretch at which a Hencky energy is evaluated. Below it, and for an
/// inverted element (negative last singular value), the energy continues with its slope at
/// `SIGMA_MIN`, so the first Piola stress `P = U diag(dpsi/dsigma) V^T` still pushes the
/// element back towards positive volume instead of deeper into inversion.
pub(crate) const SIGMA_MIN: Real = 0.05;

/// `tau = P F^T = U diag(t_i sigma_i / s_i) U^T`, where `s_i = max(sigma_i, SIGMA_MIN)` and
/// `t = principal(ln s)` are the principal Kirchhoff stresses of the energy at `s`
/// (for `sigma_i >= SIGMA_MIN` this is the plain `U diag(t) U^T`).
#[inline(always)]
pub(crate) fn kirchhoff<const D: usize>(
    d: &Svd<D>,
    principal: impl Fn(&Vector<D>) -> Vector<D>,
) -> Matrix<D> {
    let sigma: [Real; D] = d.sigma.into();
    let t = principal_values(&sigma, |eps| principal(&Vector::<D>::from(*eps)).into());
    d.left_tensor(&Vector::<D>::from(t))
}

/// The values `t_i sigma_i / s_i` of [`kirchhoff`] along the singular vectors, at singular
/// values `sigma` (of a particle, or of a batch on lanes), `principal` taking the log
/// stretches `ln s_i` ([`Lane::ln`]).
#[inline(always)]
pub(crate) fn principal_values<T: Lane, const D: usize>(
    sigma: &[T; D],
    principal: impl Fn(&[T; D]) -> [T; D],
) -> [T; D] {
    let mut log = *sigma;
    for e in &mut log {
        *e = e.max(T::splat(SIGMA_MIN)).ln();
    }
    principal_values_of_log(sigma, &log, principal)
}

/// [`principal_values`] at singular values `sigma` whose logarithms `log` the caller has
/// (a return mapping's [`Projected`]); a log below `ln SIGMA_MIN` is clamped to it, as the
/// stretch is.
#[inline(always)]
pub(crate) fn principal_values_of_log<T: Lane, const D: usize>(
    sigma: &[T; D],
    log: &[T; D],
    principal: impl Fn(&[T; D]) -> [T; D],
) -> [T; D] {
    let floor = T::splat(<Real as Lane>::ln(SIGMA_MIN));
    let mut eps = *log;
    for e in &mut eps {
        *e = e.max(floor);
    }
    let t = principal(&eps);
    let least = T::splat(SIGMA_MIN);
    let mut above = sigma[0].cmp_ge(least);
    for x in &sigma[1..] {
        above = above & x.cmp_ge(least);
    }
    // Above the floor the scale `sigma_i / s_i` is 1; its divisions are skipped where no lane
    // needs them.
    if T::all(above) {
        return t;
    }
    let mut scaled = t;
    for i in 0..D {
        let s = sigma[i].max(least);
        scaled[i] = T::select(sigma[i].cmp_ge(least), t[i], t[i] * sigma[i] / s);
    }
    scaled
}

/// A Hencky model's projection of a trial's singular values, of a particle or of a batch on
/// lanes: the projected values and their logarithms, which the projection has in hand (the
/// log strain it returns to the yield surface), so that the stress and the volume
/// correction read them instead of taking the logarithms again.
#[derive(Clone, Copy, Debug)]
pub struct Projected<T, const D: usize> {
    /// The projected singular values.
    pub sigma: [T; D],
    /// Their logarithms, `ln sigma_i` to rounding; where the projection left a trial stretch
    /// as it was, `ln max(|sigma_i|, 1e-6)` (plus a volume correction's shift). NaN where
    /// `sigma_i` is: the stress's clamp of the logs at `ln 0.05` would turn a NaN log into a
    /// finite stress.
    pub log: [T; D],
}

/// The isotropic Hencky stress (St. Venant-Kirchhoff in log strain) of Lamé parameters `mu`,
/// `lambda` (Pa): `tau = U (2 mu ln S + lambda tr(ln S) I) U^T`, of sand's and von Mises' elastic
/// part (Klar 2016, eq. 26 with `tau = P F^T`).
#[inline(always)]
pub(crate) fn lame<const D: usize>(mu: Real, lambda: Real, d: &Svd<D>) -> Matrix<D> {
    let sigma: [Real; D] = d.sigma.into();
    let t = principal_values(&sigma, |eps| lame_of_log(mu, lambda, eps));
    d.left_tensor(&Vector::<D>::from(t))
}

/// [`lame`]'s stress of `fe` from its full SVD, as a state keeps it: what sand and von Mises
/// keep for a state their return mapping leaves unprojected (an inverted trial) or that is
/// built by hand.
pub(crate) fn full_stress<const D: usize>(l: &crate::Lame, fe: &Matrix<D>) -> SymTensor<D> {
    SymTensor::of(&lame(l.mu, l.lambda, &svd(fe)))
}

/// The values along the singular vectors of [`lame`]'s stress of a return mapping's
/// projection (of a particle, or of a batch on lanes), from the log strains it has.
#[inline(always)]
pub(crate) fn lame_projected<T: Lane, const D: usize>(
    mu: T,
    lambda: T,
    p: &Projected<T, D>,
) -> [T; D] {
    principal_values_of_log(&p.sigma, &p.log, |eps| lame_of_log(mu, lambda, eps))
}

/// The principal stresses `2 mu eps_i + lambda tr(eps)` of log strains `eps`.
#[inline(always)]
fn lame_of_log<T: Lane, const D: usize>(mu: T, lambda: T, eps: &[T; D]) -> [T; D] {
    let mut trace = T::splat(0.0);
    for e in eps {
        trace = trace + *e;
    }
    let (two_mu, volume) = (mu * T::splat(2.0), lambda * trace);
    let mut t = *eps;
    for t in &mut t {
        *t = *t * two_mu + volume;
    }
    t
}

/// Smallest stretch whose logarithm [`hencky_strain`] takes: a degenerate `F` gives a large
/// finite strain (`ln 1e-6 = -13.8`), never `-inf`.
const STRETCH_FLOOR: Real = 1e-6;

/// Hencky strain `ln V = U diag(ln |sigma_i|) U^T` of `f = U diag(sigma) V^T`, the left
/// stretch's logarithm (dimensionless; stretches floored at `1e-6`). Zero for a rotation.
pub fn hencky_strain<const D: usize>(f: &Matrix<D>) -> Matrix<D> {
    let d = svd(f);
    let ln = d.sigma.map(|x| x.abs().max(STRETCH_FLOOR).ln());
    d.left_tensor(&ln)
}

/// Hencky strain of a pure volume change `J`: `(ln J / D) I`, what a model that stores only
/// the volume ratio (a fluid) knows of its deformation.
pub fn volumetric_strain<const D: usize>(j: Real) -> Matrix<D> {
    Matrix::<D>::identity() * (j.max(STRETCH_FLOOR).ln() / D as Real)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        Constitutive, CorrectedSand, FixedCorotated, Fluid, Fracture, NeoHookean, Sand, Snow,
        VariedSnow, ViscousFluid, VonMises,
    };
    use firn_math::{Matrix3, Vector3, quat_to_matrix};

    /// A rotation about (1, 2, 3) by 0.7 rad.
    fn rotation() -> Matrix3 {
        let axis = Vector3::new(1.0, 2.0, 3.0).normalize() * (0.35 as Real).sin();
        quat_to_matrix(&[(0.35 as Real).cos(), axis[0], axis[1], axis[2]])
    }

    fn close(a: &Matrix3, b: &Matrix3) {
        assert!((a - b).norm() < 2e-5, "{a} vs {b}");
    }

    /// The principal stresses of a projection on lanes, bit for bit those of each lane on a
    /// real, in a batch whose lanes are all above `SIGMA_MIN` (the scale skipped) and in batches
    /// that mix lanes below it (zero and tiny stretches too), where the scale applies.
    #[test]
    fn projected_stresses_on_lanes_give_each_lane_the_bits_of_a_real() {
        use firn_math::{SIMD_WIDTH, SimdReal};
        let (mu, lambda) = (3e5 as Real, 4e5 as Real);
        let batches: [[Real; SIMD_WIDTH]; 3] = [
            [1.0, 0.9, 1.2, 0.05, 0.3, 2.0, 1.01, 0.7],
            [1.0, 0.04, 1.2, 0.0, 1e-7, 2.0, 0.049, 0.7],
            [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.5, 5.0],
        ];
        for (k, first) in batches.iter().enumerate() {
            let sigma: [[Real; SIMD_WIDTH]; 3] =
                std::array::from_fn(|i| std::array::from_fn(|l| first[(l + 3 * i) % SIMD_WIDTH]));
            let log = sigma.map(|s| s.map(|x| <Real as Lane>::ln(x.max(1e-6))));
            let lanes = Projected {
                sigma: sigma.map(SimdReal::new),
                log: log.map(SimdReal::new),
            };
            let t = lame_projected(SimdReal::splat(mu), SimdReal::splat(lambda), &lanes);
            for l in 0..SIMD_WIDTH {
                let one = Projected {
                    sigma: sigma.map(|s| s[l]),
                    log: log.map(|s| s[l]),
                };
                let want = lame_projected(mu, lambda, &one);
                let got: [Real; 3] = std::array::from_fn(|i| t[i].to_array()[l]);
                assert_eq!(
                    got.map(Real::to_bits),
                    want.map(Real::to_bits),
                    "batch {k}, lane {l}"
                );
                // Above the floor no scale; below it `t sigma / SIGMA_MIN`.
                let floor = one.log.map(|e| e.max(<Real as Lane>::ln(SIGMA_MIN)));
                let tr: Real = floor.iter().sum();
                for i in 0..3 {
                    let plain = floor[i] * (2.0 * mu) + lambda * tr;
                    let s = one.sigma[i];
                    let expect = if s >= SIGMA_MIN {
                        plain
                    } else {
                        plain * s / SIGMA_MIN
                    };
                    assert_eq!(
                        want[i].to_bits(),
                        expect.to_bits(),
                        "batch {k}, lane {l}, {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn hencky_strain_is_the_log_of_the_left_stretch() {
        let r = rotation();
        let stretch = Vector3::new(1.2, 0.9, 1.05);
        // F = V R with V = R diag R^T: ln V = R diag(ln s) R^T, whatever R F's own rotation is.
        let v = r * Matrix3::from_diagonal(&stretch) * r.transpose();
        let f = v * rotation().transpose();
        let expect = r * Matrix3::from_diagonal(&stretch.map(|s| s.ln())) * r.transpose();
        close(&hencky_strain(&f), &expect);
        close(&hencky_strain(&r), &Matrix3::zeros());
        let j: Real = 0.9;
        close(
            &volumetric_strain::<3>(j),
            &(Matrix3::identity() * (j.ln() / 3.0)),
        );
        assert!(
            hencky_strain(&Matrix3::zeros())
                .iter()
                .all(|x| x.is_finite())
        );
    }

    #[test]
    fn every_model_reports_the_strain_of_what_it_stores() {
        let r = rotation();
        let fe = r * Matrix3::from_diagonal(&Vector3::new(1.01, 0.98, 1.0));
        let want = hencky_strain(&fe);
        let fluid = Fluid::new(1e5, 7.0, 1000.0).unwrap();
        close(
            &Constitutive::<3>::strain(&fluid, &0.97),
            &volumetric_strain(0.97),
        );
        let honey = ViscousFluid::new(fluid, 5.0, 0.01).unwrap();
        let mut vs = <ViscousFluid as Constitutive<3>>::rest_state(&honey);
        vs.j = 0.97;
        close(&honey.strain(&vs), &volumetric_strain(0.97));
        let nh = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
        close(&Constitutive::<3>::strain(&nh, &fe), &want);
        let fc = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
        let mut cs = <FixedCorotated as Constitutive<3>>::rest_state(&fc);
        cs.f = fe;
        close(&fc.strain(&cs), &want);
        let fr = Fracture::new(1e6, 0.2, 2000.0, 1e4, 10.0, 0.01).unwrap();
        let mut frs = <Fracture as Constitutive<3>>::rest_state(&fr);
        frs.f = fe;
        close(&fr.strain(&frs), &want);
        // Plastic models: the elastic part only, whatever the plastic state says.
        let snow = Snow::new(1.4e5, 0.2, 400.0, 2.5e-2, 7.5e-3, 10.0).unwrap();
        close(&snow.strain(&snow.state(fe, 0.8)), &want);
        let varied = VariedSnow::new(snow, 2.0).unwrap();
        close(&varied.strain(&varied.state(fe, 0.8, 1.5).unwrap()), &want);
        let sand = Sand::new(3.5e5, 0.3, 2200.0, [35.0, 9.0, 0.2, 10.0], 0.0).unwrap();
        close(&sand.strain(&sand.state(fe, 0.3)), &want);
        let corrected = CorrectedSand(sand);
        close(&corrected.strain(&corrected.state(fe, 0.0, 0.1)), &want);
        let vm = VonMises::new(2e11, 0.3, 7800.0, 2.5e8, 0.0).unwrap();
        close(&vm.strain(&vm.state(fe, 0.01)), &want);
    }
}
