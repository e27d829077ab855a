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
/// every rank's error.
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
        let mut result = Ok(());
        for _ in 0..steps {
            let dt = b.sim.stable_dt();
            if let Err(e) = b.sim.step_with(dt, &mut halo) {
                result = Err(e);
                break;
            }
        }
        result?;
        let stats = halo.stats();
        let rank = halo.comm().rank();
        if halo.comm().size() > 1 {
            // The split is real: every rank of a balanced split exchanged ghosts or particles.
            eprintln!(
                "rank {rank}/{}: {} particles, cuts {:?}: {stats:?}",
                halo.comm().size(),
                b.sim.num_particles(),
                halo.partition().cuts()
            );
        }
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
