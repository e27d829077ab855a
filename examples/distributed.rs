//! A distributed run from library code: the dam-break scene on four ranks of the in-process
//! transport (threads of this process; under `mpirun`, `firn::launch::world()` gives the MPI
//! communicator instead), checked against one process bit for bit.
//!
//! `cargo run --release --example distributed`

use firn::mpi::gather::gather_to_root;
use firn::mpi::{Comm, DistributedHalo, Rebalance, local};
use firn::scene::Scene;
use std::path::Path;

const SCENE: &str = include_str!("../scenes/dam_break_2d.toml");

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = Path::new("scenes/dam_break_2d.toml");
    let scene = Scene::parse(SCENE, path)?;
    let t_end = 0.05;

    // One process.
    let mut one = scene.build::<2>(SCENE, path, firn::run::pool(1))?;
    one.sim.advance_to(t_end)?;
    one.sim.sort_particles();
    let reference = one.sim.save_state();

    // Four ranks, one thread each: every rank builds the scene, keeps its part of the
    // balanced partition, steps, and rank 0 gathers the whole state.
    let results = local::run(4, |comm| -> Result<Option<Vec<u8>>, String> {
        let mut b = scene
            .build::<2>(SCENE, path, firn::run::pool(1))
            .map_err(|e| e.to_string())?;
        let policy = Rebalance::Threshold { max_imbalance: 1.2 };
        let mut halo =
            DistributedHalo::balanced(comm, policy, &mut b.sim).map_err(|e| e.to_string())?;
        b.sim
            .advance_to_with(t_end, &mut halo)
            .map_err(|e| e.to_string())?;
        println!(
            "rank {}: {} particles, {:?}",
            halo.comm().rank(),
            b.sim.num_particles(),
            halo.stats()
        );
        let mut whole = if halo.comm().rank() == 0 {
            Some(
                scene
                    .build::<2>(SCENE, path, firn::run::pool(1))
                    .map_err(|e| e.to_string())?,
            )
        } else {
            None
        };
        gather_to_root(halo.comm(), &mut b.sim, whole.as_mut().map(|w| &mut w.sim))
            .map_err(|e| e.to_string())?;
        Ok(whole.map(|mut w| {
            w.sim.sort_particles();
            w.sim.save_state()
        }))
    });
    let gathered = results
        .into_iter()
        .next()
        .ok_or("no rank 0")?
        .map_err(|panic| format!("rank 0 panicked: {panic}"))??
        .ok_or("rank 0 gathered nothing")?;
    println!(
        "one process and 4 ranks give the same {} bytes of state: {}",
        reference.len(),
        gathered == reference
    );
    if gathered != reference {
        return Err("the distributed run differs from one process".into());
    }
    Ok(())
}
