//! Checkpoints of `--parts` runs: every rank writes its share and rank 0 a manifest; nothing
//! is gathered. A part set restores to the one-process state bit for bit at any rank count
//! (N -> 1, 2 -> 4, 4 -> 3 ranks, parts -> whole), a damaged part sends every rank back to
//! the older checkpoint, and old sets are pruned like whole checkpoints. A whole checkpoint
//! resumed on several ranks is read by rank 0 alone, which sends each rank its share.

use firn::checkpoint::{self, Found};
use firn::checkpoint_parts::{self, manifest_path, part_path};
use firn::run::RunOptions;
use std::path::{Path, PathBuf};

mod common;
use common::ranks::{POUR_2D, options, run_ranks_with, walk};

fn parts(scene: &Path, out: &Path, frames: u32, resume: bool) -> RunOptions {
    RunOptions {
        parts: true,
        ..options(scene, out, frames, resume)
    }
}

fn same(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(x == y, "{} differs from {}", b.display(), a.display());
}

/// The state a part set of `out` restores to in one process.
fn restored_state(scene: &Path, out: &Path, frame: u32) -> Vec<u8> {
    let src = std::fs::read_to_string(scene).unwrap();
    let mut b = firn::scene::Scene::parse(&src, scene)
        .unwrap()
        .build::<2>(&src, scene, firn::run::pool(1))
        .unwrap();
    let m = checkpoint_parts::read_manifest(&manifest_path(out, frame)).unwrap();
    checkpoint_parts::check_parts(out, &m).unwrap();
    let part = checkpoint_parts::restore(&mut b.sim, out, &m, (0, 1)).unwrap();
    assert_eq!(part.ranks(), 1);
    b.sim.save_state()
}

/// A fresh directory named after `tag` holding the 2D pour at 48 fps (`pour.toml`).
fn pour_scene(tag: &str) -> (common::Scratch, PathBuf) {
    let dir = common::tempdir(tag);
    let scene = dir.join("pour.toml");
    std::fs::write(&scene, format!("{POUR_2D}[sim]\nfps = 48\n")).unwrap();
    (dir, scene)
}

/// [`pour_scene`] and its one-process run to frame 3 in `one/`, the reference of a test.
fn pour_and_one_process(tag: &str) -> (common::Scratch, PathBuf, PathBuf) {
    let (dir, scene) = pour_scene(tag);
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, 3, false)).unwrap();
    (dir, scene, one)
}

#[test]
fn part_sets_restore_the_one_process_state_at_any_rank_count() {
    let (dir, scene, one) = pour_and_one_process("checkpoint-parts");

    // 3 ranks write part sets only: no whole checkpoint, no gathering.
    let out = dir.join("three");
    run_ranks_with(3, parts(&scene, &out, 2, false));
    for f in [1, 2] {
        assert!(manifest_path(&out, f).exists(), "frame {f}'s manifest");
        assert!((0..3).all(|r| part_path(&out, f, r).exists()));
    }
    assert!(checkpoint::list(&out).is_empty(), "nothing whole");
    // The set restores to the very state of the one-process checkpoint of the same frame.
    let whole = checkpoint::read(&checkpoint::checkpoint_path(&one, 2)).unwrap();
    assert!(restored_state(&scene, &out, 2) == whole.state);
    // 3 -> 1: one process resumes from the parts and writes what the one-process run wrote.
    firn::run::run(&options(&scene, &out, 3, true)).unwrap();
    same(
        &checkpoint::checkpoint_path(&one, 3),
        &checkpoint::checkpoint_path(&out, 3),
    );
    same(
        &one.join("particles_0003.ply"),
        &out.join("particles_0003.ply"),
    );

    // 2 -> 4 ranks in parts, then 4 -> 3 ranks gathered: the one-process files again.
    let out = dir.join("two");
    run_ranks_with(2, parts(&scene, &out, 1, false));
    run_ranks_with(4, parts(&scene, &out, 2, true));
    assert!((0..4).all(|r| part_path(&out, 2, r).exists()));
    run_ranks_with(3, options(&scene, &out, 3, true));
    same(
        &checkpoint::checkpoint_path(&one, 3),
        &checkpoint::checkpoint_path(&out, 3),
    );
    for f in [0, 1, 2] {
        firn::parts::merge(&out, true).unwrap();
        same(
            &one.join(format!("particles_{f:04}.ply")),
            &out.join(format!("particles_{f:04}.ply")),
        );
    }
    same(
        &one.join("particles_0003.ply"),
        &out.join("particles_0003.ply"),
    );
}

#[test]
fn a_damaged_part_sends_every_rank_back_to_the_older_checkpoint() {
    let (dir, scene, one) = pour_and_one_process("checkpoint-parts-damaged");
    let out = dir.join("parts");
    run_ranks_with(3, parts(&scene, &out, 2, false));
    // Flip one byte inside rank 1's part of frame 2: its length and stored checksum still
    // match the manifest, so only the ranks that read it find the damage.
    let p = part_path(&out, 2, 1);
    let mut bytes = std::fs::read(&p).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    let m = checkpoint_parts::read_manifest(&manifest_path(&out, 2)).unwrap();
    checkpoint_parts::check_parts(&out, &m).unwrap();
    let Found::Parts(_) = checkpoint::load(&out, &checkpoint::candidates(&out)[0]).unwrap() else {
        panic!("frame 2 is a part set");
    };
    // Resumed on 2 ranks, every rank falls back to frame 1 and the run ends as one process's.
    run_ranks_with(2, options(&scene, &out, 3, true));
    same(
        &checkpoint::checkpoint_path(&one, 3),
        &checkpoint::checkpoint_path(&out, 3),
    );
    same(
        &one.join("particles_0002.ply"),
        &out.join("particles_0002.ply"),
    );
    // A part missing from the newest set: the set is skipped before anything is read.
    let out = dir.join("missing");
    run_ranks_with(2, parts(&scene, &out, 2, false));
    std::fs::remove_file(part_path(&out, 2, 0)).unwrap();
    let c = checkpoint::candidates(&out);
    let e = checkpoint::load(&out, &c[0]).unwrap_err();
    assert!(e.contains("part_0000"), "{e}");
    run_ranks_with(2, parts(&scene, &out, 3, true));
    firn::parts::merge(&out, true).unwrap();
    same(
        &one.join("particles_0003.ply"),
        &out.join("particles_0003.ply"),
    );
}

#[test]
fn old_part_sets_are_pruned_like_whole_checkpoints() {
    let (dir, scene) = pour_scene("checkpoint-parts-prune");
    let out = dir.join("parts");
    run_ranks_with(2, parts(&scene, &out, 1, false));
    // Orphan parts (a rank wrote one, the run died before the manifest) of frames 1 and 2.
    std::fs::write(part_path(&out, 1, 5), b"orphan").unwrap();
    std::fs::write(part_path(&out, 2, 5), b"orphan").unwrap();
    run_ranks_with(2, parts(&scene, &out, 5, true));
    let mut names: Vec<String> = walk(&checkpoint::checkpoint_dir(&out))
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut expect = Vec::new();
    for f in 6 - checkpoint::KEEP as u32..=5 {
        expect.push(format!("checkpoint_{f:04}.part_0000.firnckpt"));
        expect.push(format!("checkpoint_{f:04}.part_0001.firnckpt"));
        expect.push(format!("checkpoint_{f:04}.parts"));
    }
    expect.sort();
    assert_eq!(names, expect);
    let frames: Vec<u32> = checkpoint::candidates(&out)
        .iter()
        .map(|c| c.frame)
        .collect();
    assert_eq!(frames, vec![5, 4, 3]);
}

#[test]
fn a_whole_checkpoint_resumed_on_ranks_is_read_by_rank_0_and_sent_in_shares() {
    let (dir, scene, one) = pour_and_one_process("checkpoint-whole-on-ranks");
    // Whole checkpoints from one process; the newest damaged inside, past its header.
    let out = dir.join("whole");
    firn::run::run(&options(&scene, &out, 2, false)).unwrap();
    let p = checkpoint::checkpoint_path(&out, 2);
    let mut bytes = std::fs::read(&p).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    // 3 ranks in parts: rank 0 finds the damage, every rank falls back to frame 1 together,
    // and the run continues with the one-process bits (its part set restores to the
    // one-process state, its merged frames are the one-process files).
    run_ranks_with(3, parts(&scene, &out, 3, true));
    assert!(
        restored_state(&scene, &out, 3)
            == checkpoint::read(&checkpoint::checkpoint_path(&one, 3))
                .unwrap()
                .state
    );
    firn::parts::merge(&out, true).unwrap();
    same(
        &one.join("particles_0002.ply"),
        &out.join("particles_0002.ply"),
    );
    same(
        &one.join("particles_0003.ply"),
        &out.join("particles_0003.ply"),
    );
    // A whole checkpoint of another scene (the directory's run.toml edited to pass the
    // claim): every rank stops with rank 0's reason.
    let text = format!("{POUR_2D}[sim]\nfps = 47\n");
    let other = dir.join("other.toml");
    std::fs::write(&other, &text).unwrap();
    let out = dir.join("other");
    firn::run::run(&options(&scene, &out, 1, false)).unwrap();
    let claim = std::fs::read_to_string(out.join("run.toml")).unwrap();
    let crc = |src: &str| format!("{:#010x}", checkpoint::scene_crc(src));
    let mine = crc(&std::fs::read_to_string(&scene).unwrap());
    assert!(claim.contains(&mine), "{claim}");
    std::fs::write(out.join("run.toml"), claim.replace(&mine, &crc(&text))).unwrap();
    let opts = parts(&other, &out, 2, true);
    let errors: Vec<String> =
        firn::mpi::local::run(2, |c| firn::run::run_with(&opts, Some(Box::new(c))))
            .into_iter()
            .map(|r| r.unwrap().unwrap_err().to_string())
            .collect();
    assert!(errors[0].contains("different scene file"), "{}", errors[0]);
    assert_eq!(errors[0], errors[1]);
}
