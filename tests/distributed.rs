//! A distributed run gives the same bits as one process: the in-process transport at 1, 2, 3,
//! 4 and 7 ranks (one thread each) on small scenes, compared byte for byte with the saved state
//! of a one-process run; skewed partitions, re-partitioning every step, restarts across rank
//! counts, and a diverging scene that reports the one-process error on every rank.

use firn::material::{FixedCorotated, Snapshot};
use firn::mpi::gather::gather_to_root;
use firn::mpi::{Comm, DistributedHalo, LocalComm, Partition, Rebalance, local};
use firn::scene::{BuiltScene, Scene};
use firn::sim::SimError;
use std::path::Path;

mod common;
use common::ranks::{POUR_2D, options, run_ranks, run_ranks_with, walk};

fn build<const D: usize>(src: &str) -> BuiltScene<D>
where
    FixedCorotated: Snapshot<D>,
{
    let path = Path::new("distributed.toml");
    let scene = Scene::parse(src, path).unwrap();
    scene.build::<D>(src, path, firn::run::pool(1)).unwrap()
}

/// The state after `steps` adaptive steps in one process (particles in binned order).
fn one_process<const D: usize>(src: &str, steps: usize) -> Result<Vec<u8>, SimError>
where
    FixedCorotated: Snapshot<D>,
{
    let mut b = build::<D>(src);
    for _ in 0..steps {
        let dt = b.sim.stable_dt();
        b.sim.step(dt)?;
    }
    b.sim.sort_particles();
    Ok(b.sim.save_state())
}

/// How the ranks split the scene.
#[derive(Clone, Copy)]
enum Split {
    /// The balanced partition of the scene.
    Balanced,
    /// Rank 0 gets almost nothing: cuts at the given fractions of the sorted block list.
    Skewed,
}

/// The gathered state after `steps` steps on `ranks` in-process ranks (rank 0's result), or
/// every rank's error; the halo overlaps its exchanges with interior work (the default).
fn distributed<const D: usize>(
    src: &str,
    steps: usize,
    ranks: usize,
    split: Split,
    policy: Rebalance,
    start: Option<&[u8]>,
) -> Vec<Result<Option<Vec<u8>>, SimError>>
where
    FixedCorotated: Snapshot<D>,
{
    distributed_with(src, steps, ranks, (split, policy, true), start)
}

/// [`distributed`] with the halo's overlap on or off.
fn distributed_with<const D: usize>(
    src: &str,
    steps: usize,
    ranks: usize,
    (split, policy, overlap): (Split, Rebalance, bool),
    start: Option<&[u8]>,
) -> Vec<Result<Option<Vec<u8>>, SimError>>
where
    FixedCorotated: Snapshot<D>,
{
    let out = local::run(ranks, |comm: LocalComm| {
        let mut b = build::<D>(src);
        if let Some(state) = start {
            b.sim.restore_state(state).unwrap();
        }
        b.sim.bin();
        let mut halo = match split {
            Split::Balanced => DistributedHalo::balanced(comm, policy, &mut b.sim).unwrap(),
            Split::Skewed => {
                let blocks = firn::mpi::partition::block_weights(b.sim.bodies());
                let cuts = (1..ranks)
                    .map(|r| {
                        blocks[(blocks.len() * r * r / (ranks * ranks)).min(blocks.len() - 1)].0
                    })
                    .collect();
                let part = Partition::from_cuts(cuts).unwrap();
                DistributedHalo::new(comm, part, policy, &mut b.sim).unwrap()
            }
        };
        halo.set_overlap(overlap);
        let mut result = Ok(());
        for _ in 0..steps {
            let dt = b.sim.stable_dt();
            if let Err(e) = b.sim.step_with(dt, &mut halo) {
                result = Err(e);
                break;
            }
        }
        result?;
        let rank = halo.comm().rank();
        let mut whole = (rank == 0).then(|| build::<D>(src));
        gather_to_root(halo.comm(), &mut b.sim, whole.as_mut().map(|w| &mut w.sim)).unwrap();
        Ok(whole.map(|mut w| {
            w.sim.sort_particles();
            w.sim.save_state()
        }))
    });
    out.into_iter().map(|r| r.unwrap()).collect()
}

fn assert_same<const D: usize>(
    src: &str,
    steps: usize,
    ranks: &[usize],
    split: Split,
    policy: Rebalance,
) where
    FixedCorotated: Snapshot<D>,
{
    let reference = one_process::<D>(src, steps).unwrap();
    for &n in ranks {
        let got = distributed::<D>(src, steps, n, split, policy, None);
        let state = got[0].as_ref().unwrap().as_ref().unwrap();
        assert!(
            state == &reference,
            "{n} ranks: the gathered state differs from one process ({} vs {} bytes)",
            state.len(),
            reference.len()
        );
    }
}

const WATER_JELLY_2D: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
walls = "slip"
[[body]]
name = "water"
preset = "water"
[body.shape]
type = "box"
min = [0.1, 0.1]
max = [0.9, 0.4]
[[body]]
name = "jelly"
preset = "jelly"
velocity = [1.0, -2.0]
[body.shape]
type = "sphere"
centre = [0.4, 0.6]
radius = 0.12
"#;

#[test]
fn water_and_jelly_2d_match_one_process_at_every_rank_count() {
    assert_same::<2>(
        WATER_JELLY_2D,
        50,
        &[1, 2, 3, 4, 7],
        Split::Balanced,
        Rebalance::Never,
    );
}

/// The halo's waits without overlap: the step runs the same passes one after the other.
#[test]
fn a_halo_without_overlap_matches_one_process_too() {
    let reference = one_process::<2>(WATER_JELLY_2D, 30).unwrap();
    for n in [2, 3] {
        let got = distributed_with::<2>(
            WATER_JELLY_2D,
            30,
            n,
            (Split::Skewed, Rebalance::Never, false),
            None,
        );
        assert!(
            got[0].as_ref().unwrap().as_ref() == Some(&reference),
            "{n} ranks without overlap differ from one process"
        );
    }
}

/// FLIP (extra grid channels) with the cubic kernel (a wider stencil in the same blocks).
#[test]
fn flip_with_the_cubic_kernel_matches_one_process() {
    let src = WATER_JELLY_2D.replace(
        "walls = \"slip\"\n",
        "walls = \"slip\"\n[sim]\ntransfer = \"flip\"\nkernel = \"cubic\"\n",
    );
    assert_same::<2>(&src, 40, &[2, 3, 4, 7], Split::Balanced, Rebalance::Never);
}

const WATER_JELLY_3D: &str = r#"
dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]
dx = 0.04
walls = "separate"
[[body]]
name = "water"
preset = "water"
[body.shape]
type = "box"
min = [0.1, 0.1, 0.1]
max = [0.9, 0.35, 0.9]
[[body]]
name = "jelly"
preset = "jelly"
velocity = [0.5, -2.0, 0.3]
[body.shape]
type = "sphere"
centre = [0.45, 0.6, 0.5]
radius = 0.15
"#;

#[test]
fn water_and_jelly_3d_match_one_process() {
    assert_same::<3>(
        WATER_JELLY_3D,
        30,
        &[2, 3, 4],
        Split::Balanced,
        Rebalance::Never,
    );
}

/// Jelly and water pressed into a corner of clamped planes (a floor on a node, a wall half way
/// between nodes): the mirror nodes behind them read nodes other ranks own, and the images fold
/// into tiles on either side of the cuts.
const CLAMPED_2D: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
walls = "slip"
[[collider]]
contact = "clamped"
[collider.shape]
type = "plane"
point = [0.0, 0.25]
normal = [0.0, 1.0]
[[collider]]
contact = "clamped"
[collider.shape]
type = "plane"
point = [0.2109375, 0.0]
normal = [1.0, 0.0]
[[body]]
name = "jelly"
preset = "jelly"
velocity = [-1.0, -1.5]
[body.shape]
type = "box"
min = [0.22, 0.26]
max = [0.8, 0.45]
[[body]]
name = "water"
preset = "water"
velocity = [-0.5, -1.0]
[body.shape]
type = "box"
min = [0.3, 0.5]
max = [0.7, 0.7]
"#;

#[test]
fn clamped_planes_match_one_process_at_every_rank_count() {
    // The clamped planes act: the same scene with sticky ones ends elsewhere.
    let sticky = CLAMPED_2D.replace("\"clamped\"", "\"sticky\"");
    assert!(one_process::<2>(&sticky, 40).unwrap() != one_process::<2>(CLAMPED_2D, 40).unwrap());
    assert_same::<2>(
        CLAMPED_2D,
        40,
        &[2, 3, 4, 7],
        Split::Balanced,
        Rebalance::Never,
    );
    assert_same::<2>(CLAMPED_2D, 40, &[3, 4], Split::Skewed, Rebalance::Never);
    let flip = CLAMPED_2D.replace(
        "walls = \"slip\"\n",
        "walls = \"slip\"\n[sim]\ntransfer = \"flip\"\nkernel = \"cubic\"\n",
    );
    assert_same::<2>(&flip, 40, &[2, 4], Split::Balanced, Rebalance::Never);
    // Clamped domain faces: a jelly thrown into the corner of the x_min and y_min faces.
    let sticky = CLAMPED_FACES_2D.replace("\"clamped\"", "\"sticky\"");
    assert!(
        one_process::<2>(&sticky, 40).unwrap() != one_process::<2>(CLAMPED_FACES_2D, 40).unwrap()
    );
    assert_same::<2>(
        CLAMPED_FACES_2D,
        40,
        &[2, 3, 4],
        Split::Balanced,
        Rebalance::Never,
    );
}

const CLAMPED_FACES_2D: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
walls = "clamped"
[[body]]
name = "jelly"
preset = "jelly"
velocity = [-2.0, -3.0]
[body.shape]
type = "box"
min = [0.04, 0.04]
max = [0.5, 0.2]
[[body]]
name = "water"
preset = "water"
velocity = [-0.5, -1.0]
[body.shape]
type = "box"
min = [0.1, 0.3]
max = [0.5, 0.5]
"#;

/// Sand poured by an emitter onto a water pool, across the cut of the partition, past a moving
/// sphere collider.

#[test]
fn an_emitter_and_a_moving_collider_across_rank_boundaries_match_one_process() {
    assert_same::<2>(
        POUR_2D,
        50,
        &[2, 3, 4, 7],
        Split::Balanced,
        Rebalance::Never,
    );
    assert_same::<2>(POUR_2D, 50, &[3, 4], Split::Skewed, Rebalance::Never);
}

#[test]
fn skewed_partitions_and_repartitioning_every_step_match_one_process() {
    assert_same::<2>(
        WATER_JELLY_2D,
        40,
        &[2, 3, 4, 7],
        Split::Skewed,
        Rebalance::Never,
    );
    assert_same::<2>(
        WATER_JELLY_2D,
        40,
        &[2, 3, 4],
        Split::Skewed,
        Rebalance::EveryStep,
    );
}

/// The state of a one-process run after `steps` steps from `state`.
fn one_process_from(src: &str, state: &[u8], steps: usize) -> Vec<u8> {
    let mut b = build::<2>(src);
    b.sim.restore_state(state).unwrap();
    for _ in 0..steps {
        let dt = b.sim.stable_dt();
        b.sim.step(dt).unwrap();
    }
    b.sim.sort_particles();
    b.sim.save_state()
}

#[test]
fn restarts_across_rank_counts_continue_with_the_same_bits() {
    let src = POUR_2D;
    let reference = one_process::<2>(src, 40).unwrap();
    let half = one_process::<2>(src, 20).unwrap();
    let state = |v: &[Result<Option<Vec<u8>>, SimError>]| v[0].clone().unwrap().unwrap();
    // 1 -> 4: a one-process checkpoint continued on four ranks.
    let b = distributed::<2>(src, 20, 4, Split::Balanced, Rebalance::Never, Some(&half));
    assert!(state(&b) == reference, "1 -> 4 ranks differs");
    // 4 -> 1: four ranks' gathered state continued in one process.
    let a = distributed::<2>(src, 20, 4, Split::Balanced, Rebalance::Never, None);
    assert!(
        state(&a) == half,
        "the gathered 4-rank state differs at step 20"
    );
    assert!(
        one_process_from(src, &state(&a), 20) == reference,
        "4 -> 1 ranks differs"
    );
    // 2 -> 3.
    let a = distributed::<2>(src, 20, 2, Split::Balanced, Rebalance::Never, None);
    let b = distributed::<2>(
        src,
        20,
        3,
        Split::Skewed,
        Rebalance::Never,
        Some(&state(&a)),
    );
    assert!(state(&b) == reference, "2 -> 3 ranks differs");
}

#[test]
fn a_diverging_scene_gives_the_one_process_error_on_every_rank() {
    // A guard limit below the speed the jelly reaches: a runaway on some particle.
    let src = WATER_JELLY_2D.replace(
        "walls = \"slip\"\n",
        "walls = \"slip\"\n[sim]\nmax_speed = 2.5\n",
    );
    let expected = one_process::<2>(&src, 200).expect_err("the scene must diverge");
    assert!(expected.to_string().contains("runaway"), "{expected}");
    for n in [2, 3, 4] {
        for (rank, r) in distributed::<2>(&src, 200, n, Split::Balanced, Rebalance::Never, None)
            .into_iter()
            .enumerate()
        {
            assert_eq!(
                r.unwrap_err().to_string(),
                expected.to_string(),
                "rank {rank} of {n}"
            );
        }
    }
}

/// Issue 13's jelly disc thrown at 50 m/s into the x_min wall: it collapses within frame 1.
const SUPERSONIC_DISC_2D: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
walls = "separate"
[[body]]
name = "disc"
velocity = [-50.0, 0.0]
[body.material]
model = "fixed-corotated"
youngs_modulus = 1.0e5
poisson_ratio = 0.3
density = 1000.0
[body.shape]
type = "sphere"
centre = [0.5, 0.5]
radius = 0.1
"#;

#[test]
fn a_collapse_gives_the_one_process_error_on_one_and_three_ranks() {
    let expected = one_process::<2>(SUPERSONIC_DISC_2D, 200).expect_err("the disc must collapse");
    let text = expected.to_string();
    assert!(
        text.contains("collapsed") && text.contains("supersonic"),
        "{text}"
    );
    for n in [1, 3] {
        for (rank, r) in distributed::<2>(
            SUPERSONIC_DISC_2D,
            200,
            n,
            Split::Balanced,
            Rebalance::Never,
            None,
        )
        .into_iter()
        .enumerate()
        {
            assert_eq!(r.unwrap_err(), expected, "rank {rank} of {n}");
        }
    }
}

/// Every file under `a` equals the one of the same name under `b`, and both hold the same names.
fn assert_same_files(a: &Path, b: &Path) {
    let list = |d: &Path| {
        let mut v: Vec<String> = walk(d)
            .into_iter()
            .map(|p| p.strip_prefix(d).unwrap().display().to_string())
            .collect();
        v.sort();
        v
    };
    let (la, lb) = (list(a), list(b));
    assert_eq!(la, lb, "different file names");
    assert!(la.iter().any(|n| n.ends_with(".vdb")) && la.iter().any(|n| n.ends_with(".ply")));
    for n in &la {
        let (x, y) = (
            std::fs::read(a.join(n)).unwrap(),
            std::fs::read(b.join(n)).unwrap(),
        );
        assert!(x == y, "{n} differs ({} vs {} bytes)", x.len(), y.len());
    }
}

#[test]
fn firn_run_on_several_ranks_writes_the_one_process_files_byte_for_byte() {
    let dir = common::tempdir("distributed-run");
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, format!("{POUR_2D}[sim]\nfps = 48\n")).unwrap();
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, 3, false)).unwrap();
    for n in [2, 3] {
        let out = dir.join(format!("ranks{n}"));
        run_ranks(n, &scene, &out, 3, false);
        assert_same_files(&one, &out);
    }
    // No frames: frame 0 and its checkpoint, written before the scene is split.
    let (zero_one, zero) = (dir.join("zero-one"), dir.join("zero"));
    firn::run::run(&options(&scene, &zero_one, 0, false)).unwrap();
    run_ranks(3, &scene, &zero, 0, false);
    assert_same_files(&zero_one, &zero);
    // Restart across rank counts: 2 frames on 2 ranks, resumed to 3 frames on 4 ranks.
    let out = dir.join("restart");
    run_ranks(2, &scene, &out, 2, false);
    run_ranks(4, &scene, &out, 3, true);
    assert_same_files(&one, &out);
}

#[test]
fn firn_partition_predicts_the_ghost_blocks_a_step_sends() {
    let n = 3;
    // The pour scene without its emitter (the plan sees the scene's particles only).
    let src = POUR_2D.split("[[emitter]]").next().unwrap().to_string();
    let mut b = build::<2>(&src);
    let plan = firn::plan::plan("pour", &mut b.sim, n, 1, &[]).unwrap();
    assert_eq!(plan.particles as usize, b.sim.num_particles());
    assert!(plan.ghost_blocks > 0 && plan.imbalance < 1.1, "{plan}");
    let steps = local::run(n, |comm| {
        let mut b = build::<2>(&src);
        let mut halo = DistributedHalo::balanced(comm, Rebalance::Never, &mut b.sim).unwrap();
        let dt = b.sim.stable_dt();
        let s = b.sim.step_with(dt, &mut halo).unwrap();
        (halo.stats().ghost_blocks as usize, s.interior_particles)
    });
    let measured: Vec<(usize, usize)> = steps.into_iter().map(|g| g.unwrap()).collect();
    let planned: Vec<(usize, usize)> = plan
        .per_rank
        .iter()
        .map(|r| (r.ghost_blocks, r.interior_particles as usize))
        .collect();
    assert_eq!(measured, planned);
    // Ghosts lie on the + side only, so the last rank has none and all its particles overlap
    // the exchange; on the others some do and some wait for it.
    let (last, below) = plan.per_rank.split_last().unwrap();
    assert_eq!(last.interior_particles, last.particles, "{plan}");
    for r in below {
        assert!(
            0 < r.interior_particles && r.interior_particles < r.particles,
            "{plan}"
        );
    }
    // One rank: nothing to exchange.
    let one = firn::plan::plan("pour", &mut b.sim, 1, 1, &[]).unwrap();
    assert_eq!(
        (one.ghost_blocks, one.max_peers, one.max_bytes_per_step),
        (0, 0, 0)
    );
    assert_eq!(one.per_rank[0].interior_particles, one.particles);
    assert_eq!(one.min_interior_share, 1.0);
}

#[test]
fn per_rank_parts_merge_into_the_one_process_files() {
    let dir = common::tempdir("distributed-parts");
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, format!("{POUR_2D}[sim]\nfps = 48\n")).unwrap();
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, 3, false)).unwrap();
    let out = dir.join("parts");
    run_ranks_with(
        3,
        firn::run::RunOptions {
            parts: true,
            ..options(&scene, &out, 3, false)
        },
    );
    // Every frame is parts, frame 0 included; so are the checkpoints
    // (tests/checkpoint_parts.rs). The preview is rendered in parts and written whole, the
    // one-process file (more scenes in tests/preview_parts.rs; the volume built in parts is
    // tests/volume_parts.rs).
    assert!(out.join("particles_0002.part_0001.ply").exists());
    assert!(!out.join("particles_0002.ply").exists() && !out.join("particles_0000.ply").exists());
    for name in ["preview_0000.png", "preview_0002.png"] {
        let (a, b) = (std::fs::read(one.join(name)), std::fs::read(out.join(name)));
        assert!(a.unwrap() == b.unwrap(), "{name} differs from one process");
    }
    let merged = firn::parts::merge(&out, false).unwrap();
    assert_eq!(merged.frames, vec![0, 1, 2, 3]);
    assert!(
        !out.join("particles_0002.part_0001.ply").exists(),
        "parts are removed"
    );
    for f in 0..=3 {
        let name = format!("particles_{f:04}.ply");
        let (a, b) = (
            std::fs::read(one.join(&name)).unwrap(),
            std::fs::read(out.join(&name)).unwrap(),
        );
        assert!(a == b, "{name} differs after merging");
    }
    // A damaged part is refused with its name.
    run_ranks_with(
        2,
        firn::run::RunOptions {
            parts: true,
            ..options(&scene, &out, 1, false)
        },
    );
    let part = out.join("particles_0001.part_0001.ply");
    let bytes = std::fs::read(&part).unwrap();
    std::fs::write(&part, &bytes[..bytes.len() - 3]).unwrap();
    let e = firn::parts::merge(&out, false).unwrap_err().to_string();
    assert!(e.contains("part_0001"), "{e}");
}

#[test]
fn houdini_parts_with_opt_in_columns_merge_into_the_one_process_files() {
    let dir = common::tempdir("distributed-houdini-parts");
    let scene = dir.join("pour.toml");
    let output = "[output]\nprofile = \"houdini\"\nply_fields = [\"stress\", \"speed\"]\n";
    std::fs::write(&scene, format!("{POUR_2D}[sim]\nfps = 48\n{output}")).unwrap();
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, 2, false)).unwrap();
    let out = dir.join("parts");
    run_ranks_with(
        2,
        firn::run::RunOptions {
            parts: true,
            ..options(&scene, &out, 2, false)
        },
    );
    // Frame 2's parts and manifest carry its file number, 3.
    assert!(out.join("particles_0003.part_0001.ply").exists());
    assert!(out.join("particles_0003.parts").exists());
    let merged = firn::parts::merge(&out, false).unwrap();
    assert_eq!(merged.frames, vec![0, 1, 2]);
    assert_eq!(
        merged.files,
        vec![
            out.join("particles_0001.ply"),
            out.join("particles_0002.ply"),
            out.join("particles_0003.ply")
        ]
    );
    for f in 1..=3 {
        let name = format!("particles_{f:04}.ply");
        let (a, b) = (
            std::fs::read(one.join(&name)).unwrap(),
            std::fs::read(out.join(&name)).unwrap(),
        );
        assert!(a == b, "{name} differs after merging");
    }
}

#[test]
fn per_rank_vtk_pieces_hold_the_one_process_particles_and_the_collection_lists_them() {
    let dir = common::tempdir("distributed-vtk-parts");
    let scene = dir.join("pour.toml");
    let output = "[output]\nvtk = true\n";
    std::fs::write(&scene, format!("{POUR_2D}[sim]\nfps = 48\n{output}")).unwrap();
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, 2, false)).unwrap();
    let out = dir.join("parts");
    run_ranks_with(
        3,
        firn::run::RunOptions {
            parts: true,
            ..options(&scene, &out, 2, false)
        },
    );
    // Every frame is three pieces; merging the PLY parts leaves the pieces, which the
    // collection names.
    firn::parts::merge(&out, false).unwrap();
    assert!(!out.join("particles_0000.vtu").exists() && !out.join("particles_0001.vtu").exists());
    let script = format!(
        r#"
import json, numpy, meshio, xml.etree.ElementTree as ET
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
out, one = {out:?}, {one:?}
sets = [(float(e.get("timestep")), int(e.get("part")), e.get("file"))
        for e in ET.parse(out + "/particles.pvd").getroot().iter("DataSet")]
def read(path):
    r = vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    m = meshio.read(path)
    return r.GetErrorCode(), r.GetOutput().GetNumberOfPoints(), m
same = []
for f in range(3):
    pieces = [read(out + "/" + name) for (_, _, name) in sets if name.startswith("particles_%04d" % f)]
    whole = meshio.read(one + "/particles_%04d.vtu" % f)
    points = numpy.concatenate([m.points for (_, _, m) in pieces])
    ok = all(e == 0 and n == len(m.points) for (e, n, m) in pieces)
    ok = ok and numpy.array_equal(points, whole.points) and all(
        numpy.array_equal(numpy.concatenate([m.point_data[k] for (_, _, m) in pieces]), v)
        for k, v in whole.point_data.items())
    same.append(bool(ok))
print(json.dumps(dict(sets=sets, same=same)))
"#,
        out = out.display().to_string(),
        one = one.display().to_string(),
    );
    let o = std::process::Command::new("/usr/bin/python3")
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let expect = serde_json::json!([
        [0.0, 0, "particles_0000.part_0000.vtu"],
        [0.0, 1, "particles_0000.part_0001.vtu"],
        [0.0, 2, "particles_0000.part_0002.vtu"],
        [1.0 / 48.0, 0, "particles_0001.part_0000.vtu"],
        [1.0 / 48.0, 1, "particles_0001.part_0001.vtu"],
        [1.0 / 48.0, 2, "particles_0001.part_0002.vtu"],
        [2.0 / 48.0, 0, "particles_0002.part_0000.vtu"],
        [2.0 / 48.0, 1, "particles_0002.part_0001.vtu"],
        [2.0 / 48.0, 2, "particles_0002.part_0002.vtu"],
    ]);
    assert_eq!(v["sets"], expect);
    // Rank by rank, the pieces are the one-process frame: the same rows and values.
    assert_eq!(v["same"], serde_json::json!([true, true, true]));
}

/// A small box of every preset (every material model and state layout: fluid, viscous,
/// elastic, snow, sand, von Mises, fracture), plus sand with the volume correction and snow
/// of varied hardness (one more state word each), thrown at each other.
fn every_model_2d() -> String {
    let presets = [
        "water", "honey", "jelly", "rubber", "metal", "glass", "concrete", "snow", "sand", "soil",
    ];
    let mut s = String::from(
        "dim = 2\n[domain]\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\ndx = 0.015625\n\
         walls = \"sticky\"\n",
    );
    for (k, p) in presets.iter().enumerate() {
        let x0 = 0.05 + 0.09 * k as f64;
        let vx = if k % 2 == 0 { 2.0 } else { -2.0 };
        s += &format!(
            "[[body]]\nname = \"{p}\"\npreset = \"{p}\"\nvelocity = [{vx}, -1.0]\n\
             [body.shape]\ntype = \"box\"\nmin = [{x0}, 0.2]\nmax = [{}, 0.35]\n",
            x0 + 0.07
        );
    }
    s += "[[body]]\nname = \"corrected\"\nvelocity = [1.0, -2.0]\n[body.material]\n\
          model = \"sand\"\nvolume_correction = true\n[body.shape]\ntype = \"box\"\n\
          min = [0.3, 0.5]\nmax = [0.45, 0.6]\n";
    s += "[[body]]\nname = \"varied-snow\"\nvelocity = [-1.0, -2.0]\n[body.material]\n\
          model = \"snow\"\nhardening_range = [0.1, 5.0]\nhardness_variation = 0.5\n\
          hardness_length = 0.03\n[body.shape]\ntype = \"box\"\nmin = [0.55, 0.5]\n\
          max = [0.7, 0.6]\n";
    s
}

#[test]
fn every_material_model_migrates_with_its_whole_state() {
    assert_same::<2>(
        &every_model_2d(),
        40,
        &[3, 4],
        Split::Balanced,
        Rebalance::Never,
    );
}

#[test]
fn re_partitioning_above_the_threshold_restores_balance_and_keeps_the_bits() {
    let src = WATER_JELLY_2D;
    let reference = one_process::<2>(src, 40).unwrap();
    let out = local::run(3, |comm| {
        let mut b = build::<2>(src);
        b.sim.bin();
        // Rank 0 starts with almost nothing.
        let blocks = firn::mpi::partition::block_weights(b.sim.bodies());
        let n = blocks.len();
        let cuts = vec![blocks[n / 20].0, blocks[n / 10].0];
        let policy = Rebalance::Threshold { max_imbalance: 1.2 };
        let part = Partition::from_cuts(cuts).unwrap();
        let mut halo = DistributedHalo::new(comm, part, policy, &mut b.sim).unwrap();
        let before = halo.imbalance(b.sim.bodies());
        let mut after = before;
        for k in 0..40 {
            let dt = b.sim.stable_dt();
            b.sim.step_with(dt, &mut halo).unwrap();
            if k % 10 == 9 {
                halo.rebalance(b.sim.bodies_mut(), false);
                after = halo.imbalance(b.sim.bodies());
            }
        }
        let rank = halo.comm().rank();
        let repartitions = halo.stats().repartitions;
        let mut whole = (rank == 0).then(|| build::<2>(src));
        gather_to_root(halo.comm(), &mut b.sim, whole.as_mut().map(|w| &mut w.sim)).unwrap();
        let state = whole.map(|mut w| {
            w.sim.sort_particles();
            w.sim.save_state()
        });
        (before, after, repartitions, state)
    });
    let (before, after, repartitions, state) = out.into_iter().next().unwrap().unwrap();
    assert!(before > 2.0, "the skewed start is out of balance: {before}");
    // Once balanced, the hysteresis keeps it: one re-partition, not one per check.
    assert_eq!(repartitions, 1, "imbalance {before} -> {after}");
    assert!(after < 1.2, "imbalance after re-partitioning: {after}");
    assert!(
        state.unwrap() == reference,
        "the re-partitioned run differs from one process"
    );
}

#[test]
fn a_rank_builds_only_its_particles_with_the_whole_scenes_ids() {
    let src = every_model_2d();
    let whole = build::<2>(&src);
    let path = Path::new("distributed.toml");
    let scene = Scene::parse(&src, path).unwrap();
    let mut b = build::<2>(&src);
    b.sim.bin();
    let part = Partition::of_bodies(b.sim.bodies(), 3).unwrap();
    let mut seen: Vec<u32> = Vec::new();
    for rank in 0..3 {
        let keep = |_: usize, key| part.owner(key) == rank;
        let mine = scene
            .build_part::<2>(&src, path, firn::run::pool(1), &keep)
            .unwrap();
        assert!(
            mine.sim.num_particles() < whole.sim.num_particles() / 2,
            "rank {rank}"
        );
        assert_eq!(mine.sim.stable_dt(), whole.sim.stable_dt(), "rank {rank}");
        assert_eq!(
            mine.sim.runaway_speed(),
            whole.sim.runaway_speed(),
            "rank {rank}"
        );
        for (bm, bw) in mine.sim.bodies().iter().zip(whole.sim.bodies()) {
            // Every kept particle has its whole-scene id and position.
            for (id, x) in bm.ids().iter().zip(bm.positions()) {
                let k = bw.ids().iter().position(|i| i == id).unwrap();
                assert_eq!(bw.positions()[k], *x);
            }
            seen.extend_from_slice(bm.ids());
        }
    }
    seen.sort_unstable();
    let mut all: Vec<u32> = whole
        .sim
        .bodies()
        .iter()
        .flat_map(|b| b.ids().to_vec())
        .collect();
    all.sort_unstable();
    assert_eq!(seen, all, "the ranks together hold every particle once");
    // A particle too close to the boundary is the whole scene's error on every rank, kept
    // there or not.
    let bad = src.replace("min = [0.05, 0.2]", "min = [0.001, 0.2]");
    let expected = Scene::parse(&bad, path)
        .unwrap()
        .build::<2>(&bad, path, firn::run::pool(1))
        .err()
        .unwrap()
        .to_string();
    for rank in 0..3 {
        let keep = |_: usize, key| part.owner(key) == rank;
        let e = Scene::parse(&bad, path)
            .unwrap()
            .build_part::<2>(&bad, path, firn::run::pool(1), &keep)
            .err()
            .unwrap();
        assert_eq!(e.to_string(), expected);
    }
}
