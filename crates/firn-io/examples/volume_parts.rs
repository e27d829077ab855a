//! What building a volume in parts costs each part, on about a million particles (a jittered
//! block of 2 particles per voxel per axis, level set included), split into 1, 2 and 4 parts
//! as a distributed run splits them: each part holds a contiguous slab of the particles and
//! owns the leaves of a balanced cut of the leaf counts. Prints, per part, its particles, the
//! ghost copies it gets, the leaves it builds and sends, its time, and checks that the joined
//! parts encode to the one-process file.
//!
//! Run: `cargo run --release -p firn-io --example volume_parts`

use std::time::Instant;

use firn_io::volume_part::{ghost_targets, leaf_weights, rasterise_part};
use firn_io::{ParticleVolume, VdbCompression, VolumeSettings, encode_vdb, rasterise};

/// Leaf origins where parts `1..parts` start, cutting `weights` (sorted) into equal sums.
fn cuts(weights: &[([i32; 3], u64)], parts: usize) -> Vec<[i32; 3]> {
    let total: u64 = weights.iter().map(|w| w.1).sum();
    let mut out = Vec::new();
    let mut sum = 0;
    for &(o, w) in weights {
        if sum >= total * (out.len() as u64 + 1) / parts as u64 && out.len() + 1 < parts {
            out.push(o);
        }
        sum += w;
    }
    out
}

fn main() {
    let spacing = 0.01f32;
    let n = 100; // 100^3 = 1M particles in a 1 m cube, x slowest: slabs along x
    let mut pos = Vec::with_capacity(n * n * n);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let h = (i * 73_856_093) ^ (j * 19_349_663) ^ (k * 83_492_791);
                let jit = |s: usize| ((h >> s) & 255) as f32 / 255.0 - 0.5;
                pos.push([
                    (i as f32 + 0.3 * jit(0)) * spacing - 0.5,
                    (j as f32 + 0.3 * jit(8)) * spacing,
                    (k as f32 + 0.3 * jit(16)) * spacing - 0.5,
                ]);
            }
        }
    }
    let masses = vec![1e-3f32; pos.len()];
    let vel: Vec<[f32; 3]> = pos.iter().map(|p| [p[1], -p[0], 0.1]).collect();
    let s = VolumeSettings {
        voxel_size: 2.0 * spacing,
        surface_radius: Some(3.0 * spacing),
        ..VolumeSettings::default()
    };
    let all = ParticleVolume {
        positions: &pos,
        masses: &masses,
        velocities: &vel,
        extras: &[],
    };
    let t = Instant::now();
    let whole = rasterise(&all, &s).expect("rasterise");
    let want = encode_vdb(&whole.grids(), VdbCompression::Zip).expect("encode");
    println!(
        "1 part: {} particles, {} density leaves, {:.2} s, file {} bytes, reach {} voxels",
        pos.len(),
        whole.density.leaves.len(),
        t.elapsed().as_secs_f64(),
        want.len(),
        firn_io::volume_part::reach_voxels(&s)
    );
    for parts in [2usize, 4] {
        let cut = cuts(&leaf_weights(&pos, &s), parts);
        let owner = |o: [i32; 3]| cut.partition_point(|c| *c <= o);
        let range = |r: usize| r * pos.len() / parts..(r + 1) * pos.len() / parts;
        let mut got: Vec<Vec<usize>> = vec![Vec::new(); parts];
        for src in 0..parts {
            let own = range(src);
            let mut send = |i: usize, to: usize| got[to].push(own.start + i);
            ghost_targets(&pos[own.clone()], &s, &owner, src, &mut send);
        }
        let mut built = Vec::new();
        for (r, ghosts) in got.iter_mut().enumerate() {
            // File order: the ghosts of lower parts, the own slab, those of higher parts.
            ghosts.extend(range(r));
            ghosts.sort_unstable();
            let t = Instant::now();
            let x: Vec<[f32; 3]> = ghosts.iter().map(|&i| pos[i]).collect();
            let v: Vec<[f32; 3]> = ghosts.iter().map(|&i| vel[i]).collect();
            let m: Vec<f32> = ghosts.iter().map(|&i| masses[i]).collect();
            let p = ParticleVolume {
                positions: &x,
                masses: &m,
                velocities: &v,
                extras: &[],
            };
            let vol = rasterise_part(&p, &s, &|o| owner(o) == r).expect("part");
            let bytes = vol.encode_part();
            println!(
                "{parts} parts, part {r}: {} own + {} ghost particles ({} B sent to it), \
                 {} density leaves, {} B of leaves, {:.2} s",
                range(r).len(),
                ghosts.len() - range(r).len(),
                (ghosts.len() - range(r).len()) * 28,
                vol.density.leaves.len(),
                bytes.len(),
                t.elapsed().as_secs_f64()
            );
            built.push((vol, bytes));
        }
        let (mut joined, _) = built.remove(0);
        for (_, bytes) in &built {
            joined.absorb_part(bytes).expect("absorb");
        }
        joined.finish_parts(&s);
        let file = encode_vdb(&joined.grids(), VdbCompression::Zip).expect("encode");
        assert!(file == want, "{parts} parts differ from the whole");
        println!("{parts} parts: joined file identical to the one-process file");
    }
}
