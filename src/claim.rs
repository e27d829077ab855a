//! Which scene an output directory's frames belong to: `DIR/run.toml` names it, so that a run
//! into a directory holding another scene's frames is refused (or, with `--force`, clears
//! them first) instead of mixing two scenes' frames that `firn render` would then tile
//! together.

use crate::run::RunError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file, in the output directory, that names the scene of its frames.
pub const RUN_MANIFEST: &str = "run.toml";

/// Name prefixes of the files a run writes into its output directory (frames, their parts
/// and manifests, contact sheets, animations); `checkpoint/` holds the checkpoints.
pub const OUTPUT_PREFIXES: &[&str] = &[
    "particles",
    "volume",
    "preview",
    "contact_sheet",
    "animation",
];

/// What `run.toml` records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunManifest {
    /// The scene file as given (or `<built-in default scene>`).
    pub scene: String,
    /// CRC-32 of the scene text, as in checkpoints (`0x` and 8 hex digits).
    pub scene_crc: String,
    /// The firn that wrote the directory.
    pub firn: String,
}

impl RunManifest {
    /// The manifest of a run of the scene at `scene` whose text has CRC-32 `crc`.
    pub fn new(scene: &Path, crc: u32) -> Self {
        RunManifest {
            scene: scene.display().to_string(),
            scene_crc: format!("{crc:#010x}"),
            firn: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// Files of a run in `out` (not the lock or the manifest): what `--force` removes.
fn outputs(out: &Path) -> Result<Vec<PathBuf>, RunError> {
    let read = |dir: &Path| {
        std::fs::read_dir(dir).map_err(|source| RunError::OutDir {
            path: dir.to_path_buf(),
            source,
        })
    };
    let mut found = Vec::new();
    for entry in read(out)? {
        let entry = entry.map_err(|source| RunError::OutDir {
            path: out.to_path_buf(),
            source,
        })?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let path = entry.path();
        if name == "checkpoint" && path.is_dir() {
            for e in read(&path)?.flatten() {
                if e.file_name().to_string_lossy().starts_with("checkpoint_") {
                    found.push(e.path());
                }
            }
        } else if OUTPUT_PREFIXES.iter().any(|p| name.starts_with(p)) && path.is_file() {
            found.push(path);
        }
    }
    found.sort();
    Ok(found)
}

/// How a run claims its output directory.
pub(crate) struct Claim {
    /// The scene of the run.
    pub mine: RunManifest,
    /// `--force`: remove another scene's outputs instead of refusing.
    pub force: bool,
    /// `--resume`: the directory must hold this scene's run.
    pub resume: bool,
}

/// Claim `out` (created and locked) for a run: refuse it when it holds frames of another
/// scene, or of a run that left no `run.toml`, unless `force`, which removes them first; then
/// write `run.toml`.
pub(crate) fn claim(out: &Path, how: &Claim) -> Result<(), RunError> {
    let (mine, force) = (&how.mine, how.force);
    let path = out.join(RUN_MANIFEST);
    let theirs = match std::fs::read_to_string(&path) {
        Ok(text) => Some(toml::from_str::<RunManifest>(&text).ok()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(source) => return Err(RunError::OutDir { path, source }),
    };
    let same = theirs
        .as_ref()
        .is_some_and(|t| t.as_ref().is_some_and(|t| t.scene_crc == mine.scene_crc));
    if !same {
        let files = outputs(out)?;
        if !files.is_empty() {
            if !force {
                let holder = match &theirs {
                    Some(Some(t)) => format!(
                        "the scene {} (its text's CRC-32 is {} by {RUN_MANIFEST}; this \
                         scene's is {})",
                        t.scene, t.scene_crc, mine.scene_crc
                    ),
                    Some(None) => format!("a run whose {RUN_MANIFEST} cannot be read"),
                    None => format!("a run that left no {RUN_MANIFEST} (another firn version?)"),
                };
                return Err(RunError::OtherRun {
                    out: out.to_path_buf(),
                    files: files.len(),
                    holder,
                    hint: if how.resume {
                        "resume it with its own scene, or run this one elsewhere (another --out)"
                    } else {
                        "write elsewhere (another --out), or pass --force to remove them first"
                    },
                });
            }
            for f in &files {
                std::fs::remove_file(f).map_err(|source| RunError::OutDir {
                    path: f.clone(),
                    source,
                })?;
            }
            eprintln!(
                "note: --force: removed {} files of the previous run in {}",
                files.len(),
                out.display()
            );
        }
    }
    let text = toml::to_string(mine).map_err(|e| RunError::OutDir {
        path: path.clone(),
        source: std::io::Error::other(e),
    })?;
    firn_io::write_atomic(&path, text.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch directory with a `checkpoint/` inside, removed when the guard drops.
    fn dir(name: &str) -> tempfile::TempDir {
        let d = tempfile::Builder::new()
            .prefix(&format!("firn-claim-{name}-"))
            .tempdir()
            .unwrap();
        std::fs::create_dir_all(d.path().join("checkpoint")).unwrap();
        d
    }

    #[test]
    fn a_directory_of_another_scene_is_refused_and_force_clears_only_its_outputs() {
        let d = dir("other");
        let d = d.path().to_path_buf();
        let how = |mine: &RunManifest, force: bool| Claim {
            mine: mine.clone(),
            force,
            resume: false,
        };
        let a = RunManifest::new(Path::new("a.toml"), 1);
        claim(&d, &how(&a, false)).unwrap();
        for f in ["particles_0000.ply", "preview_0000.png", "notes.txt"] {
            std::fs::write(d.join(f), b"x").unwrap();
        }
        std::fs::write(d.join("checkpoint/checkpoint_0000.firnckpt"), b"x").unwrap();
        // The same scene again is welcome.
        claim(&d, &how(&a, false)).unwrap();
        let b = RunManifest::new(Path::new("b.toml"), 2);
        let e = claim(&d, &how(&b, false)).unwrap_err().to_string();
        assert!(e.contains("a.toml") && e.contains("--force"), "{e}");
        assert!(d.join("particles_0000.ply").exists());
        let resumed = Claim {
            resume: true,
            ..how(&b, false)
        };
        let e = claim(&d, &resumed).unwrap_err().to_string();
        assert!(e.contains("resume it with its own scene"), "{e}");
        claim(&d, &how(&b, true)).unwrap();
        assert!(!d.join("particles_0000.ply").exists());
        assert!(!d.join("checkpoint/checkpoint_0000.firnckpt").exists());
        assert!(
            d.join("notes.txt").exists(),
            "a file firn did not write is kept"
        );
        let now: RunManifest =
            toml::from_str(&std::fs::read_to_string(d.join(RUN_MANIFEST)).unwrap()).unwrap();
        assert_eq!(now, b);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn frames_without_a_manifest_are_refused() {
        let d = dir("bare");
        let d = d.path().to_path_buf();
        std::fs::write(d.join("volume_0003.vdb"), b"x").unwrap();
        let how = Claim {
            mine: RunManifest::new(Path::new("a.toml"), 1),
            force: false,
            resume: false,
        };
        let e = claim(&d, &how).unwrap_err().to_string();
        assert!(e.contains("left no run.toml"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
