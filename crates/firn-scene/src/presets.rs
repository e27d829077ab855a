//! Named material presets (`preset = "..."` in a `[[body]]`): the parameter sets users of film
//! tools expect, each with its source.

use crate::format::MaterialSpec;

/// Names accepted by `preset`, for error messages and docs.
pub const PRESETS: &[&str] = &[
    "water", "honey", "jelly", "rubber", "metal", "glass", "concrete", "snow", "sand", "soil",
];

/// The material of preset `name`, if it exists.
pub fn preset(name: &str) -> Option<MaterialSpec> {
    Some(match name {
        // Weakly compressible water at film scale: K = 1e5 Pa (sound speed 10 m/s, about 1%
        // compression under 1 m of water) instead of water's 2.2e9 Pa, which would need a
        // 10^4 times smaller step; Tait exponent 7 (Becker and Teschner 2007).
        "water" => MaterialSpec::Fluid {
            bulk_modulus: 1e5,
            gamma: Some(7.0),
            density: 1000.0,
            viscosity: None,
        },
        // Honey: rho = 1420 kg/m^3, mu = 5 Pa s (real honey 2-10 Pa s at room temperature), at
        // water's film-scale bulk modulus (sound speed 8.4 m/s).
        "honey" => MaterialSpec::Fluid {
            bulk_modulus: 1e5,
            gamma: Some(7.0),
            density: 1420.0,
            viscosity: Some(5.0),
        },
        // A soft gelatin-like solid (fixed-corotated, as in Stomakhin 2012's jello examples).
        "jelly" => MaterialSpec::FixedCorotated {
            youngs_modulus: 2e4,
            poisson_ratio: 0.3,
            density: 1000.0,
        },
        // Soft rubber: E = 1 MPa, nearly incompressible (nu = 0.45), neo-Hookean.
        "rubber" => MaterialSpec::NeoHookean {
            youngs_modulus: 1e6,
            poisson_ratio: 0.45,
            density: 1100.0,
        },
        // A soft film-scale metal (aluminium-like density ratio of yield to stiffness, 1/250, at
        // E = 5e7 Pa instead of 7e10 so the explicit step stays practical).
        "metal" => MaterialSpec::VonMises {
            youngs_modulus: 5e7,
            poisson_ratio: 0.33,
            density: 2700.0,
            yield_stress: 2e5,
            hardening_modulus: Some(2e6),
        },
        // Brittle film-scale glass: tensile strength E / 200, small fracture energy (shatters).
        "glass" => MaterialSpec::Fracture {
            youngs_modulus: 1e7,
            poisson_ratio: 0.22,
            density: 2500.0,
            tensile_strength: 5e4,
            fracture_energy: 5.0,
        },
        // Quasi-brittle film-scale concrete: f_t / E = 1e-3, 20x the glass's fracture energy
        // per strength (cracks grow and branch less).
        "concrete" => MaterialSpec::Fracture {
            youngs_modulus: 3e7,
            poisson_ratio: 0.2,
            density: 2400.0,
            tensile_strength: 3e4,
            fracture_energy: 100.0,
        },
        // Stomakhin et al. 2013's reference snow (defaults of the `snow` model).
        "snow" => MaterialSpec::Snow {
            youngs_modulus: None,
            poisson_ratio: None,
            density: None,
            critical_compression: None,
            critical_stretch: None,
            hardening: None,
            hardening_range: None,
            hardness_variation: None,
            hardness_length: None,
            hardness_seed: None,
        },
        // Klar et al. 2016's sand (defaults of the `sand` model).
        "sand" => MaterialSpec::Sand {
            youngs_modulus: None,
            poisson_ratio: None,
            density: None,
            friction_hardening: None,
            cohesion: None,
            volume_correction: None,
            inertial: None,
            cone: None,
        },
        // A cohesive soil (damp sand / silty soil): Klar 2016's elasticity, a constant 30 degree
        // friction angle and an apex tension of 5 kPa (Mohr-Coulomb cohesion about 2.6 kPa in
        // plane strain): a vertical cut stands up to about 3.4 c / (rho g) = 1 m.
        "soil" => MaterialSpec::Sand {
            youngs_modulus: None,
            poisson_ratio: None,
            density: Some(1800.0),
            friction_hardening: Some([30.0, 0.0, 0.0, 0.0]),
            cohesion: Some(5e3),
            volume_correction: None,
            inertial: None,
            cone: None,
        },
        _ => return None,
    })
}
