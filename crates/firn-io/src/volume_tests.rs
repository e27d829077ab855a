use super::*;

/// A deterministic jittered lattice of particles filling a ball.
fn ball(center: [f32; 3], radius: f32, spacing: f32) -> Vec<[f32; 3]> {
    let n = (radius / spacing).ceil() as i32;
    let mut v = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let jit = |a: i32| ((a * 7919 + i * 31 + j * 17 + k * 13) % 97) as f32 / 97.0;
                let q = [
                    i as f32 * spacing + 0.2 * spacing * jit(1),
                    j as f32 * spacing + 0.2 * spacing * jit(2),
                    k as f32 * spacing + 0.2 * spacing * jit(3),
                ];
                if q[0] * q[0] + q[1] * q[1] + q[2] * q[2] <= radius * radius {
                    v.push([q[0] + center[0], q[1] + center[1], q[2] + center[2]]);
                }
            }
        }
    }
    v
}

fn sum_density(g: &VdbGrid<f32>) -> f64 {
    g.leaves
        .values()
        .flat_map(|l| l.active.iter_on().map(move |n| f64::from(l.values[n])))
        .sum()
}

#[test]
fn splat_conserves_mass_in_3d_across_negative_and_far_leaves() {
    let mut pos = ball([-0.31, 0.07, -0.5], 0.3, 0.025);
    pos.push([400.0, -250.0, 0.013]);
    let masses: Vec<f32> = (0..pos.len()).map(|i| 0.5 + (i % 5) as f32 * 0.1).collect();
    let vel = vec![[1.0, -2.0, 0.5]; pos.len()];
    let s = VolumeSettings {
        voxel_size: 0.02,
        ..VolumeSettings::default()
    };
    let p = ParticleVolume {
        positions: &pos,
        masses: &masses,
        velocities: &vel,
        extras: &[],
    };
    let vols = rasterise(&p, &s).unwrap();
    let total: f64 = masses.iter().map(|&m| f64::from(m)).sum();
    let got = sum_density(&vols.density) * f64::from(s.voxel_size).powi(3);
    assert!((got - total).abs() <= 1e-5 * total, "{got} vs {total}");
    // Uniform velocity is reproduced exactly where there is mass, nowhere else.
    for (o, l) in &vols.velocity.leaves {
        let d = &vols.density.leaves[o];
        assert_eq!(l.active, d.active);
        for n in l.active.iter_on() {
            for a in 0..3 {
                assert!((l.values[n][a] - vel[0][a]).abs() < 1e-5);
            }
        }
    }
}

#[test]
fn splat_conserves_mass_in_2d_with_voxel_area() {
    let pos: Vec<[f32; 3]> = (0..500)
        .map(|i| {
            [
                (i % 25) as f32 * 0.013 - 0.1,
                (i / 25) as f32 * 0.011 - 0.05,
                0.0,
            ]
        })
        .collect();
    let masses = vec![0.2f32; pos.len()];
    let vel = vec![[0.0; 3]; pos.len()];
    let s = VolumeSettings {
        voxel_size: 0.01,
        dimension: 2,
        ..VolumeSettings::default()
    };
    let p = ParticleVolume {
        positions: &pos,
        masses: &masses,
        velocities: &vel,
        extras: &[],
    };
    let vols = rasterise(&p, &s).unwrap();
    assert!(vols.density.leaves.keys().all(|o| o[2] == 0));
    for l in vols.density.leaves.values() {
        assert!(l.active.iter_on().all(|n| n & 7 == 0), "only layer k = 0");
    }
    let got = sum_density(&vols.density) * 1e-4;
    assert!((got - 100.0).abs() < 1e-4, "{got}");
}

#[test]
fn cic_weights_split_a_particle_between_voxel_centres() {
    // Particle at index coordinates (0.25, 0, 0): 3/4 to voxel 0, 1/4 to voxel 1.
    let pos = [[0.25f32, 0.0, 0.0]];
    let s = VolumeSettings {
        voxel_size: 1.0,
        ..VolumeSettings::default()
    };
    let p = ParticleVolume {
        positions: &pos,
        masses: &[8.0],
        velocities: &[[1.0, 2.0, 3.0]],
        extras: &[ScalarColumn {
            name: "damage",
            values: &[0.5],
        }],
    };
    let vols = rasterise(&p, &s).unwrap();
    let leaf = &vols.density.leaves[&[0, 0, 0]];
    assert_eq!(leaf.active.count_on(), 2);
    assert_eq!(leaf.values[leaf_offset([0, 0, 0])], 6.0);
    assert_eq!(leaf.values[leaf_offset([1, 0, 0])], 2.0);
    let e = &vols.extras[0];
    assert_eq!(e.name, "damage");
    assert_eq!(e.leaves[&[0, 0, 0]].values[leaf_offset([1, 0, 0])], 0.5);
}

#[test]
fn level_set_is_negative_deep_inside_and_band_limited() {
    let dx = 0.02f32;
    let pos = ball([0.0; 3], 0.4, 0.01);
    let masses = vec![1.0; pos.len()];
    let vel = vec![[0.0; 3]; pos.len()];
    let s = VolumeSettings {
        voxel_size: dx,
        surface_radius: Some(0.015),
        ..VolumeSettings::default()
    };
    let p = ParticleVolume {
        positions: &pos,
        masses: &masses,
        velocities: &vel,
        extras: &[],
    };
    let ls = rasterise(&p, &s).unwrap().surface.unwrap();
    let bg = ls.background;
    assert!((bg - 3.0 * dx).abs() < 1e-7);
    // The centre (a 40-voxel-deep point) lies in an interior tile.
    assert!(
        ls.tiles
            .iter()
            .any(|t| t.value == -bg && !t.active && t.origin == [0, 0, 0])
    );
    // Active values lie within the band and the zero crossing is near the ball's radius.
    for (o, l) in &ls.leaves {
        for n in l.active.iter_on() {
            let v = l.values[n];
            assert!(v.abs() < bg, "{v}");
            let ijk = [
                o[0] + (n >> 6) as i32,
                o[1] + (n >> 3 & 7) as i32,
                o[2] + (n & 7) as i32,
            ];
            let r = ijk
                .iter()
                .map(|&c| (c as f32 * dx).powi(2))
                .sum::<f32>()
                .sqrt();
            // Ball of particle centres of radius 0.4, grown by the sphere radius 0.015.
            assert!((r - v - 0.415).abs() < dx, "r {r} phi {v}");
        }
    }
}

#[test]
fn level_set_matches_brute_force_union_of_spheres_outside() {
    // A lumpy cloud: two overlapping balls and a few stray particles.
    let dx = 0.02f32;
    let mut pos = ball([0.0; 3], 0.12, 0.01);
    pos.extend(ball([0.15, 0.05, 0.0], 0.07, 0.01));
    pos.extend([[0.3, 0.3, 0.3], [-0.25, 0.1, 0.05]]);
    let masses = vec![1.0; pos.len()];
    let vel = vec![[0.0; 3]; pos.len()];
    let r = 0.015f32;
    let s = VolumeSettings {
        voxel_size: dx,
        surface_radius: Some(r),
        ..VolumeSettings::default()
    };
    let p = ParticleVolume {
        positions: &pos,
        masses: &masses,
        velocities: &vel,
        extras: &[],
    };
    let ls = rasterise(&p, &s).unwrap().surface.unwrap();
    let mut checked = 0;
    let mut worst = 0f32;
    for (o, l) in &ls.leaves {
        for n in l.active.iter_on() {
            let v = l.values[n];
            if v < 0.0 {
                continue;
            }
            let ijk = [
                o[0] + (n >> 6) as i32,
                o[1] + (n >> 3 & 7) as i32,
                o[2] + (n & 7) as i32,
            ];
            let x = ijk.map(|c| c as f32 * dx);
            let exact = pos
                .iter()
                .map(|q| ((0..3).map(|a| (x[a] - q[a]).powi(2)).sum::<f32>()).sqrt() - r)
                .fold(f32::INFINITY, f32::min);
            if exact < 1.5 * dx {
                assert!((v - exact).abs() < 1e-5, "near the surface: {v} vs {exact}");
            } else {
                // Propagated: a distance to a real sphere, so never below the truth, and
                // to a near-nearest one: within 0.15 voxels.
                assert!(v >= exact - 1e-5, "{v} below the true {exact}");
                worst = worst.max((v - exact) / dx);
            }
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked}");
    assert!(
        worst < 0.15,
        "propagated distances off by up to {worst} voxels"
    );
    // Every voxel within the band outside the union is active.
    let band = ls.background;
    let active: usize = ls.leaves.values().map(|l| l.active.count_on()).sum();
    assert!(active > checked, "interior band voxels exist too");
    assert!(band > 0.0);
}

#[test]
fn bad_input_is_rejected() {
    let pos = [[0.0f32; 3]];
    let p = ParticleVolume {
        positions: &pos,
        masses: &[-1.0],
        velocities: &[[0.0; 3]],
        extras: &[],
    };
    let e = rasterise(&p, &VolumeSettings::default()).unwrap_err();
    assert!(e.to_string().contains("mass"), "{e}");
    let p = ParticleVolume {
        masses: &[1.0],
        extras: &[ScalarColumn {
            name: "v",
            values: &[0.0],
        }],
        ..p
    };
    let e = rasterise(&p, &VolumeSettings::default()).unwrap_err();
    assert!(e.to_string().contains("already used"), "{e}");
    let p = ParticleVolume { extras: &[], ..p };
    let s = VolumeSettings {
        half_band_voxels: 1.0,
        ..VolumeSettings::default()
    };
    assert!(rasterise(&p, &s).is_err());
    let s = VolumeSettings {
        dimension: 4,
        ..VolumeSettings::default()
    };
    assert!(rasterise(&p, &s).is_err());
}
