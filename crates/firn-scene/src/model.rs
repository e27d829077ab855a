//! `[body.material]` or `preset` to a constitutive model, before any particle exists: the
//! resource plan reads the model's density, wave speed and bytes per particle, and the body
//! build puts the sampled particles into it.

use crate::ctx::Ctx;
use crate::error::SceneError;
use crate::field::RandomField;
use crate::format::{BodySpec, ConeSpec, MaterialSpec};
use firn_material::{
    Cone, Constitutive, CorrectedSand, FixedCorotated, Fluid, Fracture, Inertial, MaterialError,
    NeoHookean, Sand, Snapshot, Snow, VariedSnow, ViscousFluid, VonMises,
};
use firn_math::{Num, Real, Vector};
use firn_sim::{AnyBody, Body};
use std::ops::Range;

/// A body's model, with what a spatially varying one needs to give each particle its state.
pub(crate) enum Model<const D: usize> {
    Fluid(Fluid),
    Viscous(ViscousFluid),
    NeoHookean(NeoHookean),
    Corotated(FixedCorotated),
    Snow(Snow),
    /// Snow with a log-normal hardness field `h = exp(spread n(x) - spread^2 / 2)`.
    VariedSnow {
        snow: Snow,
        spread: Real,
        field: RandomField<D>,
    },
    VonMises(VonMises),
    Fracture(Fracture),
    Sand(Sand),
    CorrectedSand(CorrectedSand),
}

/// `$e` with `$m` bound to the model of every variant but varied snow (which `$v` handles,
/// with `$m` its base snow and `$t` the model type name).
macro_rules! each {
    ($model:expr, $m:ident, $t:ident => $e:expr, varied => $v:expr) => {
        match $model {
            Model::Fluid($m) => {
                type $t = Fluid;
                $e
            }
            Model::Viscous($m) => {
                type $t = ViscousFluid;
                $e
            }
            Model::NeoHookean($m) => {
                type $t = NeoHookean;
                $e
            }
            Model::Corotated($m) => {
                type $t = FixedCorotated;
                $e
            }
            Model::Snow($m) => {
                type $t = Snow;
                $e
            }
            Model::VonMises($m) => {
                type $t = VonMises;
                $e
            }
            Model::Fracture($m) => {
                type $t = Fracture;
                $e
            }
            Model::Sand($m) => {
                type $t = Sand;
                $e
            }
            Model::CorrectedSand($m) => {
                type $t = CorrectedSand;
                $e
            }
            Model::VariedSnow { snow: $m, .. } => $v,
        }
    };
}

impl<const D: usize> Model<D>
where
    FixedCorotated: Snapshot<D>,
{
    /// The model's name (`fluid`, `sand`, ...), as its bodies report it.
    pub(crate) fn name(&self) -> &'static str {
        each!(self, _m, M => <M as Constitutive<D>>::NAME, varied => <Snow as Constitutive<D>>::NAME)
    }

    /// Rest density (kg/m^3).
    pub(crate) fn density(&self) -> Real {
        each!(self, m, M => <M as Constitutive<D>>::density(m),
              varied => <Snow as Constitutive<D>>::density(m))
    }

    /// Dilational wave speed of the undeformed material (m/s); for varied snow that of the
    /// mean hardness (the hardest particles are faster, which only shortens the step).
    pub(crate) fn wave_speed(&self) -> Real {
        each!(self, m, M => <M as Constitutive<D>>::wave_speed(m),
              varied => <Snow as Constitutive<D>>::wave_speed(m))
    }

    /// Scalars the model exports beyond `J` (as [`Snapshot::COLUMNS`]).
    pub(crate) fn columns(&self) -> &'static [firn_material::Column] {
        each!(self, _m, M => <M as Snapshot<D>>::COLUMNS,
              varied => <VariedSnow as Snapshot<D>>::COLUMNS)
    }

    /// Bytes per particle of the body's arrays (see [`Body::bytes_per_particle`]).
    pub(crate) fn bytes_per_particle(&self) -> usize {
        each!(self, _m, M => Body::<D, M>::bytes_per_particle(),
              varied => Body::<D, VariedSnow>::bytes_per_particle())
    }

    /// The body of particles at `x` moving at `v`, each of volume `volume`. A varied snow
    /// scales its stiffness by the largest hardness over `all_x` (the whole body's sample,
    /// when `x` is one rank's part of it).
    pub(crate) fn into_body(
        self,
        name: String,
        x: Vec<Vector<D>>,
        v: Vec<Vector<D>>,
        volume: Real,
        all_x: Option<&[Vector<D>]>,
    ) -> Result<AnyBody<D>, MaterialError> {
        if let Model::VariedSnow {
            snow,
            spread,
            field,
        } = &self
        {
            let a = *spread;
            let h = |p: &Vector<D>| (a * field.at(p) - 0.5 * a * a).exp();
            let hardness: Vec<Real> = x.iter().map(h).collect();
            let max = all_x.unwrap_or(&x).iter().map(h).fold(1.0, Real::max);
            let m = VariedSnow::new(*snow, max)?;
            let states = hardness
                .iter()
                .map(|&h| m.rest_state_with::<D>(h))
                .collect::<Result<Vec<_>, _>>()?;
            return Ok(Box::new(Body::with_states(name, m, x, v, volume, states)));
        }
        Ok(
            each!(self, m, M => Box::new(Body::<D, M>::new(name, m, x, v, volume)),
                 varied => unreachable!("handled above: {m:?}")),
        )
    }
}

/// The model of body `i` from its `[body.material]` or `preset`, validated; also the span
/// errors about the material point at.
pub(crate) fn resolve<const D: usize>(
    cx: &Ctx<'_>,
    i: usize,
    b: &BodySpec,
    dx: Real,
) -> Result<(Model<D>, Range<usize>), SceneError> {
    let f = |name: &str| format!("body[{i}].{name}");
    let sp = b.shape.as_ref().map(|s| s.span()).unwrap_or(0..0);
    let (material, ms) = match (&b.material, &b.preset) {
        (Some(m), None) => (*m.get_ref(), m.span()),
        (None, Some(p)) => match crate::presets::preset(p.get_ref()) {
            Some(m) => (m, p.span()),
            None => {
                return Err(cx.invalid(
                    p.span(),
                    &f("preset"),
                    format!("{:?}", p.get_ref()),
                    format!("expected one of {:?}", crate::presets::PRESETS),
                ));
            }
        },
        (Some(m), Some(_)) => {
            return Err(cx.invalid(
                m.span(),
                &f("material"),
                "[body.material] and preset",
                "give either [body.material] or preset, not both",
            ));
        }
        (None, None) => {
            return Err(cx.invalid(
                sp,
                &f("material"),
                "(none)",
                "missing: give [body.material] or a preset",
            ));
        }
    };
    let merr = |e: MaterialError| cx.material_err(ms.clone(), &f("material"), e);
    let model = match material {
        MaterialSpec::Fluid {
            bulk_modulus,
            gamma,
            density,
            viscosity,
        } => {
            let m = Fluid::new(
                bulk_modulus as Real,
                gamma.unwrap_or(7.0) as Real,
                density as Real,
            )
            .map_err(merr)?;
            match viscosity {
                // Only a viscous fluid stores its viscous stress; water keeps only J.
                Some(mu) if mu != 0.0 => {
                    Model::Viscous(ViscousFluid::new(m, mu as Real, dx).map_err(merr)?)
                }
                _ => Model::Fluid(m),
            }
        }
        MaterialSpec::NeoHookean {
            youngs_modulus,
            poisson_ratio,
            density,
        } => Model::NeoHookean(
            NeoHookean::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
            )
            .map_err(merr)?,
        ),
        MaterialSpec::FixedCorotated {
            youngs_modulus,
            poisson_ratio,
            density,
        } => Model::Corotated(
            FixedCorotated::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
            )
            .map_err(merr)?,
        ),
        MaterialSpec::Snow {
            youngs_modulus,
            poisson_ratio,
            density,
            critical_compression,
            critical_stretch,
            hardening,
            hardening_range,
            hardness_variation,
            hardness_length,
            hardness_seed,
        } => {
            let p = Snow::stomakhin_2013();
            let m = Snow::new(
                youngs_modulus.map(|x| x as Real).unwrap_or(1.4e5),
                poisson_ratio.map(|x| x as Real).unwrap_or(0.2),
                density.map(|x| x as Real).unwrap_or(p.density),
                critical_compression.map(|x| x as Real).unwrap_or(p.theta_c),
                critical_stretch.map(|x| x as Real).unwrap_or(p.theta_s),
                hardening.map(|x| x as Real).unwrap_or(p.hardening),
            )
            .map_err(merr)?;
            let m = match hardening_range {
                Some([lo, hi]) => m
                    .with_hardening_range(lo as Real, hi as Real)
                    .map_err(merr)?,
                None => m,
            };
            let spread = hardness_variation.unwrap_or(0.0);
            if !(0.0..=2.0).contains(&spread) {
                return Err(cx.invalid(
                    ms,
                    &f("material.hardness_variation"),
                    Num(spread),
                    "must be 0 ..= 2 (the standard deviation of ln h)",
                ));
            }
            if spread == 0.0 {
                // Uniform snow stores no hardness.
                Model::Snow(m)
            } else {
                let Some(length) = hardness_length else {
                    return Err(cx.invalid(
                        ms,
                        &f("material.hardness_length"),
                        "(none)",
                        "missing: give the correlation length (m) of the hardness field",
                    ));
                };
                let length = cx.positive_at(length, ms.clone(), &f("material.hardness_length"))?;
                let seed = hardness_seed.unwrap_or(b.seed.unwrap_or(i as u64));
                Model::VariedSnow {
                    snow: m,
                    spread: spread as Real,
                    field: RandomField::<D>::new(length, seed),
                }
            }
        }
        MaterialSpec::VonMises {
            youngs_modulus,
            poisson_ratio,
            density,
            yield_stress,
            hardening_modulus,
        } => Model::VonMises(
            VonMises::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
                yield_stress as Real,
                hardening_modulus.unwrap_or(0.0) as Real,
            )
            .map_err(merr)?,
        ),
        MaterialSpec::Fracture {
            youngs_modulus,
            poisson_ratio,
            density,
            tensile_strength,
            fracture_energy,
        } => {
            // The crack band is one grid cell wide: softening is regularised on dx.
            Model::Fracture(
                Fracture::new(
                    youngs_modulus as Real,
                    poisson_ratio as Real,
                    density as Real,
                    tensile_strength as Real,
                    fracture_energy as Real,
                    dx,
                )
                .map_err(merr)?,
            )
        }
        MaterialSpec::Sand {
            youngs_modulus,
            poisson_ratio,
            density,
            friction_hardening,
            cohesion,
            volume_correction,
            inertial,
            cone,
        } => {
            let p = Sand::klar_2016();
            let mut m = Sand::new(
                youngs_modulus.map(|x| x as Real).unwrap_or(3.537e5),
                poisson_ratio.map(|x| x as Real).unwrap_or(0.3),
                density.map(|x| x as Real).unwrap_or(p.density),
                friction_hardening
                    .map(|h| h.map(|x| x as Real))
                    .unwrap_or(p.hardening),
                cohesion.unwrap_or(0.0) as Real,
            )
            .map_err(merr)?;
            if cone == Some(ConeSpec::PlaneStrain) {
                m.cone = Cone::PlaneStrain;
            }
            if let Some(r) = inertial {
                let r = Inertial::new(
                    r.grain_diameter as Real,
                    r.delta_mu.unwrap_or(0.26) as Real,
                    r.i0.unwrap_or(0.279) as Real,
                )
                .map_err(|e| cx.material_err(ms.clone(), &f("material.inertial"), e))?;
                m = m.with_inertial(r);
            }
            if volume_correction.unwrap_or(false) {
                Model::CorrectedSand(CorrectedSand(m))
            } else {
                Model::Sand(m)
            }
        }
    };
    Ok((model, ms))
}
