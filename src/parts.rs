//! Frames of runs too large to gather (`firn run --parts` under `mpirun`): every rank writes
//! its own PLY part, rank 0 a manifest, and `firn merge` turns the parts into the very file a
//! one-process run writes.
//!
//! `NNNN` is the frame's file number (the frame itself, or frame + 1 under the Houdini
//! profile: [`firn_scene::Profile::file_number`]). A part `particles_NNNN.part_RRRR.ply` holds rank `R`'s particles in binned order, body by
//! body, under the same header as the whole file but for its vertex count. The manifest
//! `particles_NNNN.parts` (JSON) names the parts and how many particles of each body each
//! holds. The whole file lists body 0's particles of rank 0, 1, ..., then body 1's, and so on
//! (the one-process binned order); merging copies rows, so it is exact.

use crate::run::RunError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The name of rank `rank`'s part of the frame whose files are numbered `number`.
pub fn part_name(number: u32, rank: usize) -> String {
    format!("particles_{number:04}.part_{rank:04}.ply")
}

/// The name of rank `rank`'s VTK piece of the frame whose files are numbered `number`: a
/// piece of `particles.pvd` (part `rank` at the frame's time), which `firn merge` leaves as it
/// is (ParaView reads the pieces as one multiblock data set).
pub fn vtu_part_name(number: u32, rank: usize) -> String {
    format!("particles_{number:04}.part_{rank:04}.vtu")
}

/// The name of the manifest of the frame whose files are numbered `number`.
pub fn manifest_name(number: u32) -> String {
    format!("particles_{number:04}.parts")
}

/// What the manifest of one frame records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The frame.
    pub frame: u32,
    /// The merged file's name, `particles_NNNN.ply` (relative to the manifest's directory).
    pub file: String,
    /// Part files, in rank order (names relative to the manifest's directory).
    pub parts: Vec<String>,
    /// `counts[rank][body]`: particles of each body in each part.
    pub counts: Vec<Vec<u64>>,
}

/// Write the manifest of `frame` atomically into `out`, its files numbered as `profile` says.
pub fn write_manifest(
    out: &Path,
    frame: u32,
    profile: firn_scene::Profile,
    counts: Vec<Vec<u64>>,
) -> Result<PathBuf, RunError> {
    let number = profile.file_number(frame);
    let m = Manifest {
        frame,
        file: format!("particles_{number:04}.ply"),
        parts: (0..counts.len()).map(|r| part_name(number, r)).collect(),
        counts,
    };
    let path = out.join(manifest_name(number));
    let text = serde_json::to_vec_pretty(&m).unwrap_or_default();
    firn_io::write_atomic(&path, &text)?;
    Ok(path)
}

fn bad(path: &Path, reason: impl Into<String>) -> RunError {
    RunError::Merge {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Header and rows of a binary PLY file, with the vertex count taken out of the header.
struct Part {
    /// The header with the vertex count line replaced by `element vertex {}`.
    header: String,
    rows: Vec<u8>,
    row: usize,
}

fn read_part(path: &Path) -> Result<Part, RunError> {
    let bytes = std::fs::read(path).map_err(|e| bad(path, e.to_string()))?;
    let end = b"end_header\n";
    let at = bytes
        .windows(end.len())
        .position(|w| w == end)
        .ok_or_else(|| bad(path, "no end_header line: not a PLY file"))?
        + end.len();
    let text = std::str::from_utf8(&bytes[..at]).map_err(|_| bad(path, "header is not text"))?;
    let mut count = None;
    let header: Vec<String> = text
        .lines()
        .map(|l| match l.strip_prefix("element vertex ") {
            Some(n) => {
                count = n.trim().parse::<usize>().ok();
                "element vertex {}".to_string()
            }
            None => l.to_string(),
        })
        .collect();
    let count = count.ok_or_else(|| bad(path, "no vertex count in the header"))?;
    let rows = bytes[at..].to_vec();
    if count == 0 && !rows.is_empty() || count > 0 && rows.len() % count != 0 {
        return Err(bad(
            path,
            format!("{} bytes of rows for {count} vertices", rows.len()),
        ));
    }
    let row = rows.len().checked_div(count).unwrap_or(0);
    Ok(Part {
        header: header.join("\n") + "\n",
        rows,
        row,
    })
}

/// What `firn merge` did.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeSummary {
    /// Frames merged.
    pub frames: Vec<u32>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Merge every frame of `dir` that has a manifest into `particles_NNNN.ply` (written
/// atomically); the parts and manifests are removed afterwards unless `keep`. `dir` is locked
/// meanwhile ([`crate::lock`]): a merge into a directory a run holds is refused.
pub fn merge(dir: &Path, keep: bool) -> Result<MergeSummary, RunError> {
    let rd = std::fs::read_dir(dir).map_err(|e| bad(dir, e.to_string()))?;
    let mut manifests: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "parts"))
        .collect();
    manifests.sort();
    if manifests.is_empty() {
        return Err(bad(
            dir,
            "no particles_NNNN.parts manifests: nothing to merge",
        ));
    }
    // Merging writes and removes run output: not while a run (or another merge) is at it.
    let lock = crate::lock::OutLock::acquire(dir)?;
    if let Some(note) = lock.takeover_note() {
        eprintln!("note: {note}");
    }
    let mut summary = MergeSummary {
        frames: Vec::new(),
        files: Vec::new(),
    };
    for mpath in manifests {
        let text = std::fs::read(&mpath).map_err(|e| bad(&mpath, e.to_string()))?;
        let m: Manifest = serde_json::from_slice(&text)
            .map_err(|e| bad(&mpath, format!("not a manifest: {e}")))?;
        if m.parts.len() != m.counts.len() || m.parts.is_empty() {
            return Err(bad(&mpath, "parts and counts do not match"));
        }
        if Path::new(&m.file).file_name() != Some(m.file.as_ref()) {
            return Err(bad(
                &mpath,
                format!("file {:?} is not a plain file name", m.file),
            ));
        }
        let parts: Vec<Part> = m
            .parts
            .iter()
            .map(|p| read_part(&dir.join(p)))
            .collect::<Result<_, _>>()?;
        let bodies = m.counts[0].len();
        for (k, (p, c)) in parts.iter().zip(&m.counts).enumerate() {
            let n: u64 = c.iter().sum();
            if c.len() != bodies
                || p.header != parts[0].header
                || p.rows.len() as u64 != n * p.row as u64
            {
                return Err(bad(
                    &dir.join(&m.parts[k]),
                    "does not match the manifest or the other parts",
                ));
            }
        }
        let total: u64 = m.counts.iter().flatten().sum();
        let row = parts.iter().map(|p| p.row).max().unwrap_or(0);
        let mut bytes = parts[0]
            .header
            .replace("element vertex {}", &format!("element vertex {total}"))
            .into_bytes();
        bytes.reserve(total as usize * row);
        for b in 0..bodies {
            for (p, c) in parts.iter().zip(&m.counts) {
                let first: u64 = c[..b].iter().sum();
                let (lo, hi) = (first as usize * p.row, (first + c[b]) as usize * p.row);
                bytes.extend_from_slice(&p.rows[lo..hi]);
            }
        }
        let out = dir.join(&m.file);
        firn_io::write_atomic(&out, &bytes)?;
        if !keep {
            for p in &m.parts {
                std::fs::remove_file(dir.join(p)).map_err(|e| bad(&dir.join(p), e.to_string()))?;
            }
            std::fs::remove_file(&mpath).map_err(|e| bad(&mpath, e.to_string()))?;
        }
        summary.frames.push(m.frame);
        summary.files.push(out);
    }
    Ok(summary)
}
