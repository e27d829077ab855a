//! `volume_NNNN.vdb`: density, velocity, the surface level set and the scene's extra grids,
//! from a simulation that holds the whole scene ([`write`]), or with `--parts` built by the
//! ranks in parts without gathering the particles ([`write_parts`]): the same bytes either way.
//!
//! In parts, each rank owns the VDB leaves of a range of leaf keys along the Morton curve, cut
//! so that the ranks own about as many particles' leaves each (the ranks all-gather how many
//! particles each leaf holds: integers, a few bytes per leaf). Every rank sends copies of its
//! particles near another rank's leaves to that rank ([`firn_io::volume_part::ghost_targets`]),
//! puts them with its own in the one-process order (body by body, rank by rank: the order of
//! the whole file), rasterises its leaves, and sends the finished leaves to rank 0, which joins
//! them and writes the file. No rank holds every particle; rank 0 holds every leaf, as the file
//! needs.

use crate::frame::{Column, FrameLayout, flatten, particle_columns};
use crate::run::RunError;
use firn_grid::BlockKey;
use firn_io::volume_part::{check_particles, ghost_targets, leaf_weights, rasterise_part};
use firn_io::{ParticleVolume, ScalarColumn, VolumeSettings, Volumes};
use firn_mpi::{Comm, CommExt, Partition};
use firn_scene::{BuiltScene, Profile};
use std::path::{Path, PathBuf};

/// What the volume is rasterised from besides positions and velocities: settings, masses and
/// the scene's extra columns.
struct Input<'a> {
    settings: VolumeSettings,
    masses: Vec<f32>,
    extras: Vec<ScalarColumn<'a>>,
}

/// Voxels of `b.voxel_size` whose (0, 0, 0) centre is the domain's lower corner, so the volume
/// lines up with the PLY particles in world space; `id` holds each particle's body.
fn input<'a, const D: usize>(b: &BuiltScene<D>, id: &[u32], cols: &'a [Column]) -> Input<'a> {
    let bodies = b.sim.bodies();
    let masses = id
        .iter()
        .map(|&i| bodies[i as usize].particle_mass())
        .collect();
    // Spheres as wide as the coarsest particle spacing, and at least 1.5 voxels (OpenVDB's
    // ParticlesToLevelSet drops narrower ones as unresolvable), so neighbours overlap.
    let spacing = bodies
        .iter()
        .map(|body| body.particle_volume().powf(1.0 / D as f32))
        .fold(0.0, f32::max);
    let extras = b
        .vdb_extras
        .iter()
        .filter_map(|name| cols.iter().find(|(n, _)| n == name))
        .map(|(name, values)| ScalarColumn { name, values })
        .collect();
    let mut origin = [0.0f64; 3];
    for a in 0..D {
        origin[a] = f64::from(b.sim.config().domain_min[a]);
    }
    let settings = VolumeSettings {
        voxel_size: b.voxel_size,
        origin,
        dimension: D,
        surface_radius: Some(spacing.max(1.5 * b.voxel_size)),
        half_band_voxels: 3.0,
    };
    Input {
        settings,
        masses,
        extras,
    }
}

/// Write the grids to `path`, the velocity grid named as `profile` says.
fn save(mut volumes: Volumes, profile: Profile, path: &Path) -> Result<(), RunError> {
    if let Some(name) = profile.velocity_grid() {
        volumes.velocity.name = name.to_string();
    }
    firn_io::write_vdb(path, &volumes.grids(), firn_io::VdbCompression::Zip)?;
    Ok(())
}

/// The volume of a simulation that holds the whole scene (`x`, `v` and body ids as from
/// [`flatten`], `cols` from [`particle_columns`]).
pub(crate) fn write<const D: usize>(
    b: &BuiltScene<D>,
    profile: Profile,
    path: &Path,
    (x, v, id): (&[[f32; 3]], &[[f32; 3]], &[u32]),
    cols: &[Column],
) -> Result<(), RunError> {
    let inp = input(b, id, cols);
    let particles = ParticleVolume {
        positions: x,
        masses: &inp.masses,
        velocities: v,
        extras: &inp.extras,
    };
    save(
        firn_io::rasterise(&particles, &inp.settings)?,
        profile,
        path,
    )
}

/// The key of a leaf (its origin divided by 8) on the Morton curve, for cutting leaves
/// between ranks.
fn leaf_key<const D: usize>(o: [i32; 3]) -> BlockKey {
    let l = o.map(|c| c >> 3);
    if D == 2 {
        BlockKey::from_coord([l[0], l[1]])
    } else {
        BlockKey::from_coord(l)
    }
}

/// Particles to rasterise, owned: positions, velocities, masses and each extra column.
struct Gathered {
    x: Vec<[f32; 3]>,
    v: Vec<[f32; 3]>,
    m: Vec<f32>,
    extras: Vec<Vec<f32>>,
}

impl Gathered {
    fn push(&mut self, p: &ParticleVolume, i: usize) {
        self.x.push(p.positions[i]);
        self.v.push(p.velocities[i]);
        self.m.push(p.masses[i]);
        for (e, col) in self.extras.iter_mut().zip(p.extras) {
            e.push(col.values[i]);
        }
    }
}

/// Floats of one ghost particle: position, velocity, mass, extras.
fn record_floats(extras: usize) -> usize {
    7 + extras
}

/// The particles `picks` (ascending indices into `p`) as a message: per body (`counts`
/// particles each, in order), the number picked, then their records.
fn encode_ghosts(picks: &[u32], counts: &[usize], p: &ParticleVolume) -> Vec<u8> {
    let mut out = Vec::with_capacity(picks.len() * 4 * record_floats(p.extras.len()));
    let mut at = 0;
    let mut end = 0;
    for &c in counts {
        end += c;
        let n = picks[at..]
            .iter()
            .take_while(|&&i| (i as usize) < end)
            .count();
        out.extend_from_slice(&(n as u64).to_le_bytes());
        for &i in &picks[at..at + n] {
            let i = i as usize;
            let floats = p.positions[i]
                .iter()
                .chain(&p.velocities[i])
                .chain(std::iter::once(&p.masses[i]))
                .chain(p.extras.iter().map(|e| &e.values[i]));
            floats.for_each(|f| out.extend_from_slice(&f.to_le_bytes()));
        }
        at += n;
    }
    out
}

fn malformed(rank: usize, reason: &str) -> RunError {
    RunError::Io(firn_io::IoError::MalformedPart {
        reason: format!("ghost particles from rank {rank}: {reason}"),
    })
}

/// This rank's particles `mine` (`counts` per body) and the ghosts `got` (by sender rank,
/// ascending) in the one-process order: body by body, and within a body rank by rank.
fn in_file_order(
    me: usize,
    counts: &[usize],
    mine: &ParticleVolume,
    got: &[(usize, Vec<u8>)],
) -> Result<Gathered, RunError> {
    let k = mine.extras.len();
    let rec = 4 * record_floats(k);
    // Upper bound of the particles (a message's counts take 8 bytes a body).
    let n = mine.positions.len() + got.iter().map(|(_, m)| m.len() / rec).sum::<usize>();
    let mut out = Gathered {
        x: Vec::with_capacity(n),
        v: Vec::with_capacity(n),
        m: Vec::with_capacity(n),
        extras: vec![Vec::with_capacity(n); k],
    };
    let mut rest: Vec<&[u8]> = got.iter().map(|(_, m)| m.as_slice()).collect();
    let mut first = 0;
    for &count in counts {
        let own = first..first + count;
        first += count;
        let mut own_done = false;
        for ((src, _), msg) in got.iter().zip(rest.iter_mut()) {
            if *src > me && !own_done {
                own.clone().for_each(|i| out.push(mine, i));
                own_done = true;
            }
            let (head, tail) = msg
                .split_at_checked(8)
                .ok_or_else(|| malformed(*src, "no count"))?;
            let n = u64::from_le_bytes(head.try_into().unwrap_or([0; 8]));
            let bytes = usize::try_from(n)
                .ok()
                .and_then(|n| n.checked_mul(rec))
                .filter(|&b| b <= tail.len())
                .ok_or_else(|| malformed(*src, "shorter than its count"))?;
            let (recs, tail) = tail.split_at(bytes);
            for r in recs.chunks_exact(rec) {
                let f: Vec<f32> = r
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect();
                out.x.push([f[0], f[1], f[2]]);
                out.v.push([f[3], f[4], f[5]]);
                out.m.push(f[6]);
                for (e, &q) in out.extras.iter_mut().zip(&f[7..]) {
                    e.push(q);
                }
            }
            *msg = tail;
        }
        if !own_done {
            own.for_each(|i| out.push(mine, i));
        }
    }
    if let Some(k) = rest.iter().position(|m| !m.is_empty()) {
        return Err(malformed(got[k].0, "longer than its counts"));
    }
    Ok(out)
}

/// This rank's leaves (those `keep` accepts), from its particles `mine` and the
/// ghosts `got` (see [`in_file_order`]).
fn rasterise_mine(
    (me, counts): (usize, &[usize]),
    mine: &ParticleVolume,
    got: &[(usize, Vec<u8>)],
    s: &VolumeSettings,
    keep: &dyn Fn([i32; 3]) -> bool,
) -> Result<Volumes, RunError> {
    let local = in_file_order(me, counts, mine, got)?;
    let extras: Vec<ScalarColumn> = mine
        .extras
        .iter()
        .zip(&local.extras)
        .map(|(c, values)| ScalarColumn {
            name: c.name,
            values,
        })
        .collect();
    let p = ParticleVolume {
        positions: &local.x,
        masses: &local.m,
        velocities: &local.v,
        extras: &extras,
    };
    Ok(rasterise_part(&p, s, keep)?)
}

/// `--parts`: the volume of `frame` built in parts (module docs). Collective; rank 0 writes
/// `volume_NNNN.vdb` and returns its path, the other ranks `None`. A rank whose particles
/// cannot be rasterised returns why, the others [`RunError::Peer`].
pub(crate) fn write_parts<const D: usize>(
    comm: &mut dyn Comm,
    b: &mut BuiltScene<D>,
    layout: &FrameLayout,
    out: &Path,
    frame: u32,
) -> Result<Option<PathBuf>, RunError> {
    b.sim.sort_particles();
    let (x, v, id) = flatten(&b.sim);
    let cols = if b.vdb_extras.is_empty() {
        Vec::new()
    } else {
        particle_columns(&b.sim, &layout.columns)
    };
    let inp = input(b, &id, &cols);
    let s = &inp.settings;
    let mine = ParticleVolume {
        positions: &x,
        masses: &inp.masses,
        velocities: &v,
        extras: &inp.extras,
    };
    let checked = check_particles(&mine, s);
    if comm.any(checked.is_err()) {
        return Err(checked
            .err()
            .map_or(RunError::Peer { frame }, RunError::from));
    }
    let (me, size) = (comm.rank(), comm.size());
    // Cut the leaves by the particles they hold.
    let weights: Vec<u64> = leaf_weights(&x, s)
        .into_iter()
        .flat_map(|(o, w)| [leaf_key::<D>(o).0, w])
        .collect();
    let all = comm.all_gather_u64(&weights);
    let pairs = all
        .iter()
        .flat_map(|w| w.chunks_exact(2).map(|c| (BlockKey(c[0]), c[1])));
    let merged = firn_mpi::partition::merge_weights(pairs.collect());
    let cut = Partition::balanced(&merged, size).map_err(|e| RunError::Plan(e.to_string()))?;
    let owner = |o: [i32; 3]| cut.owner(leaf_key::<D>(o));
    // Ghosts: copies of the particles near other ranks' leaves.
    let mut picks: Vec<Vec<u32>> = vec![Vec::new(); size];
    ghost_targets(&x, s, &owner, me, &mut |i, r| picks[r].push(i as u32));
    let counts: Vec<usize> = b.sim.bodies().iter().map(|body| body.len()).collect();
    let sends = picks
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.is_empty())
        .map(|(r, p)| (r, encode_ghosts(p, &counts, &mine)))
        .collect();
    let got = comm.exchange(sends);
    let built = rasterise_mine((me, &counts), &mine, &got, s, &|o| owner(o) == me);
    drop(got);
    // The finished leaves to rank 0, each part flagged 1 (built) or 0 (failed).
    let part = match &built {
        Ok(v) => [vec![1u8], v.encode_part()].concat(),
        Err(_) => vec![0],
    };
    if me != 0 {
        comm.exchange(vec![(0, part)]);
        return built.map(|_| None);
    }
    let parts = comm.exchange(Vec::new());
    let mut whole = built?;
    for (_, p) in parts {
        match p.split_first() {
            Some((1, leaves)) => whole.absorb_part(leaves)?,
            _ => return Err(RunError::Peer { frame }),
        }
    }
    whole.finish_parts(s);
    let path = out.join(layout.file("volume", frame, "vdb"));
    save(whole, layout.profile, &path)?;
    Ok(Some(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rank `r`'s particles of a 3-rank run, 2 of body 0 and 3 of body 1: particle `i` has
    /// every coordinate and its extra `J` equal to `10 r + i`.
    fn rank_particles(r: usize) -> Vec<f32> {
        (0..5).map(|i| (10 * r + i) as f32).collect()
    }

    /// `f` on a volume input of the particles `values` (see [`rank_particles`]).
    fn with_particles<T>(values: &[f32], f: impl FnOnce(&ParticleVolume) -> T) -> T {
        let x: Vec<[f32; 3]> = values.iter().map(|&q| [q; 3]).collect();
        let extras = [ScalarColumn { name: "J", values }];
        let masses = vec![1.0; values.len()];
        f(&ParticleVolume {
            positions: &x,
            masses: &masses,
            velocities: &x,
            extras: &extras,
        })
    }

    #[test]
    fn ghosts_and_own_particles_come_in_file_order_body_by_body_rank_by_rank() {
        let counts = [2, 3];
        // Rank 0 sends rank 1 its body-0 particle 1 and body-1 particle 4; rank 2 its body-1
        // particle 3.
        let msg = |r: usize, picks: &[u32]| {
            let bytes = with_particles(&rank_particles(r), |p| encode_ghosts(picks, &counts, p));
            (r, bytes)
        };
        let got = vec![msg(0, &[1, 4]), msg(2, &[3])];
        let order = |got: &[(usize, Vec<u8>)]| {
            with_particles(&rank_particles(1), |mine| {
                in_file_order(1, &counts, mine, got).map(|g| (g.x, g.extras))
            })
        };
        let (x, extras) = order(&got).unwrap();
        let want = vec![1.0, 10.0, 11.0, 4.0, 12.0, 13.0, 14.0, 23.0];
        assert_eq!(extras, vec![want.clone()]);
        assert_eq!(x.iter().map(|p| p[1]).collect::<Vec<_>>(), want);
        // A damaged message is refused with its sender.
        let mut bad = got.clone();
        bad[1].1.pop();
        let e = order(&bad).err().unwrap();
        assert!(e.to_string().contains("from rank 2"), "{e}");
        let mut long = got;
        long[0].1.extend_from_slice(&[0; 8]);
        let e = order(&long).err().unwrap();
        assert!(e.to_string().contains("longer than its counts"), "{e}");
    }

    #[test]
    fn leaf_keys_follow_the_morton_curve_of_leaf_coordinates() {
        assert_eq!(leaf_key::<3>([8, 0, 0]), BlockKey::from_coord([1, 0, 0]));
        assert_eq!(leaf_key::<3>([-8, 16, 0]), BlockKey::from_coord([-1, 2, 0]));
        assert_eq!(leaf_key::<2>([-16, 8, 0]), BlockKey::from_coord([-2, 1]));
    }
}
