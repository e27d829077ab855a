//! Checkpoint files: a versioned, checksummed container around [`firn_sim::Simulation::save_state`].
//!
//! `DIR/checkpoint/checkpoint_NNNN.firnckpt`, where `NNNN` is the frame it was taken after.
//! Layout (little-endian):
//!
//! ```text
//! magic    8 bytes  "FIRNCKPT"
//! version  u32      FORMAT_VERSION
//! frame    u32      the last frame written before the snapshot
//! scene    u32      CRC-32 of the scene file's text (resuming needs the same scene)
//! length   u64      bytes of state that follow
//! state    length bytes, Simulation::save_state
//! crc      u32      CRC-32 of every byte above
//! ```
//!
//! Files are written atomically, so a kill leaves either the whole file or none under the final
//! name; the checksum catches the rest (a disk or copy that truncated or altered it). The newest
//! [`KEEP`] checkpoints are kept so there is always an older one to fall back on.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Container format version; bump when the layout or the state encoding changes.
pub const FORMAT_VERSION: u32 = 2;
/// Number of newest checkpoints kept; older ones are removed after each write.
pub const KEEP: usize = 3;
const MAGIC: &[u8; 8] = b"FIRNCKPT";
const HEADER: usize = 8 + 4 + 4 + 4 + 8;
/// Extension of checkpoint files (whole, and the parts of a part set).
pub const EXT: &str = "firnckpt";

/// A checkpoint read back and verified.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The last frame written before the snapshot.
    pub frame: u32,
    /// CRC-32 of the scene text it was written for.
    pub scene_crc: u32,
    /// The simulation state ([`firn_sim::Simulation::restore_state`]).
    pub state: Vec<u8>,
}

/// Directory of the checkpoints of output directory `out`.
pub fn checkpoint_dir(out: &Path) -> PathBuf {
    out.join("checkpoint")
}

/// Path of the checkpoint taken after `frame`.
pub fn checkpoint_path(out: &Path, frame: u32) -> PathBuf {
    checkpoint_dir(out).join(format!("checkpoint_{frame:04}.{EXT}"))
}

/// CRC-32 of a scene's text, which a checkpoint records so it is resumed only with its scene.
pub fn scene_crc(src: &str) -> u32 {
    crc32fast::hash(src.as_bytes())
}

/// The container bytes of a checkpoint.
pub fn encode(c: &Checkpoint) -> Vec<u8> {
    let mut b = Vec::with_capacity(HEADER + c.state.len() + 4);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    b.extend_from_slice(&c.frame.to_le_bytes());
    b.extend_from_slice(&c.scene_crc.to_le_bytes());
    b.extend_from_slice(&(c.state.len() as u64).to_le_bytes());
    b.extend_from_slice(&c.state);
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// The file length a container of `size` bytes starting with `head` (at least a header)
/// must have by its header; the error says what is wrong (magic bytes, version, length).
fn promised_len(head: &[u8], size: u64) -> Result<u64, String> {
    if head.len() < HEADER || size < (HEADER + 4) as u64 {
        return Err(format!("truncated: {size} bytes, less than a header"));
    }
    if &head[..8] != MAGIC {
        return Err("not a firn checkpoint (bad magic bytes)".into());
    }
    let version = u32::from_le_bytes([head[8], head[9], head[10], head[11]]);
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}; this firn reads version {FORMAT_VERSION}"
        ));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&head[20..28]);
    let expected = (HEADER as u64 + 4).saturating_add(u64::from_le_bytes(len));
    if size != expected {
        return Err(format!(
            "truncated or padded: {size} bytes, the header promises {expected}"
        ));
    }
    Ok(expected)
}

/// Parse and verify container bytes; the error says what is wrong (truncated, checksum, version).
pub fn decode(b: &[u8]) -> Result<Checkpoint, String> {
    promised_len(b, b.len() as u64)?;
    let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let body = b.len() - 4;
    let stored = u32_at(body);
    let actual = crc32fast::hash(&b[..body]);
    if stored != actual {
        return Err(format!(
            "checksum mismatch (stored {stored:08x}, computed {actual:08x}): the file is corrupt"
        ));
    }
    Ok(Checkpoint {
        frame: u32_at(12),
        scene_crc: u32_at(16),
        state: b[HEADER..body].to_vec(),
    })
}

/// Write the checkpoint atomically under `out/checkpoint/` and remove all but the newest
/// [`KEEP`]; returns its path.
pub fn write(out: &Path, c: &Checkpoint) -> Result<PathBuf, firn_io::IoError> {
    let dir = checkpoint_dir(out);
    std::fs::create_dir_all(&dir).map_err(|source| firn_io::IoError::Write {
        path: dir.clone(),
        source,
    })?;
    let path = checkpoint_path(out, c.frame);
    firn_io::write_atomic(&path, &encode(c))?;
    prune(out, c.frame);
    Ok(path)
}

/// What a file of the checkpoint directory is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// A whole checkpoint.
    Whole,
    /// A part set's manifest.
    Manifest,
    /// A part of a part set.
    Part,
}

/// The frame a checkpoint directory entry belongs to, and what it is.
fn entry(name: &str) -> Option<(u32, Kind)> {
    let rest = name.strip_prefix("checkpoint_")?;
    let (frame, tail) = rest.split_once('.')?;
    let frame = frame.parse().ok()?;
    let kind = if tail == EXT {
        Kind::Whole
    } else if tail == crate::checkpoint_parts::MANIFEST_EXT {
        Kind::Manifest
    } else {
        Kind::Part
    };
    Some((frame, kind))
}

/// Every checkpoint file of `out` with its frame and kind, unsorted.
fn entries(out: &Path) -> Vec<(u32, Kind, PathBuf)> {
    let Ok(rd) = std::fs::read_dir(checkpoint_dir(out)) else {
        return Vec::new();
    };
    rd.filter_map(|e| e.ok())
        .filter_map(|e| {
            let (frame, kind) = entry(e.file_name().to_str()?)?;
            Some((frame, kind, e.path()))
        })
        .collect()
}

/// Remove every checkpoint file of a frame up to `newest` that is not one of the [`KEEP`]
/// newest checkpoints (whole files and part sets alike; parts without a manifest go too).
/// A file that cannot be removed only costs disk space.
pub fn prune(out: &Path, newest: u32) {
    let files: Vec<(u32, Kind, PathBuf)> =
        entries(out).into_iter().filter(|f| f.0 <= newest).collect();
    let mut frames: Vec<u32> = files
        .iter()
        .filter(|f| f.1 != Kind::Part)
        .map(|f| f.0)
        .collect();
    frames.sort_unstable();
    frames.dedup();
    let keep = &frames[frames.len().saturating_sub(KEEP)..];
    for (frame, _, path) in files {
        if !keep.contains(&frame) {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// Checkpoint files of `out` with their frame numbers, oldest first (unverified).
pub fn list(out: &Path) -> Vec<(u32, PathBuf)> {
    let mut v: Vec<(u32, PathBuf)> = entries(out)
        .into_iter()
        .filter(|f| f.1 == Kind::Whole)
        .map(|(frame, _, path)| (frame, path))
        .collect();
    v.sort();
    v
}

/// A checkpoint found on disk.
#[derive(Debug)]
pub enum Found {
    /// A whole checkpoint, read and verified.
    Whole(Checkpoint),
    /// A part set's manifest, its parts present with the lengths and checksums it lists.
    Parts(crate::checkpoint_parts::Manifest),
}

impl Found {
    /// The last frame written before the snapshot.
    pub fn frame(&self) -> u32 {
        match self {
            Found::Whole(c) => c.frame,
            Found::Parts(m) => m.frame,
        }
    }

    /// CRC-32 of the scene text it was written for.
    pub fn scene_crc(&self) -> u32 {
        match self {
            Found::Whole(c) => c.scene_crc,
            Found::Parts(m) => m.scene_crc,
        }
    }
}

/// A checkpoint on disk, not yet read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Candidate {
    /// The frame it was taken after (from its name).
    pub frame: u32,
    /// The whole checkpoint file, or a part set's manifest.
    pub path: PathBuf,
    /// Whether it is a part set.
    pub parts: bool,
}

/// The checkpoints of `out`, newest first. A frame with both a whole checkpoint and a part set
/// lists the part set first: restoring it costs each rank of a distributed run only its share.
pub fn candidates(out: &Path) -> Vec<Candidate> {
    let mut all: Vec<(u32, bool, PathBuf)> = entries(out)
        .into_iter()
        .filter(|f| f.1 != Kind::Part)
        .map(|(frame, kind, path)| (frame, kind == Kind::Manifest, path))
        .collect();
    all.sort();
    all.into_iter()
        .rev()
        .map(|(frame, parts, path)| Candidate { frame, path, parts })
        .collect()
}

/// Read and verify candidate `c` of `out`: a whole checkpoint is read whole; a part set's
/// manifest is read and its parts checked against it (lengths and checksums, not contents:
/// each rank verifies the parts it reads when it restores).
pub fn load(out: &Path, c: &Candidate) -> Result<Found, String> {
    if c.parts {
        let m = crate::checkpoint_parts::read_manifest(&c.path)?;
        crate::checkpoint_parts::check_parts(out, &m)?;
        Ok(Found::Parts(m))
    } else {
        read(&c.path).map(Found::Whole)
    }
}

/// Read and verify the checkpoint file at `path`. Only a regular file (links are followed)
/// whose length is the one its header gives is read, so a device, a pipe or a damaged header
/// costs no more memory than the header; the error says what is wrong.
pub fn read(path: &Path) -> Result<Checkpoint, String> {
    let cannot = |e: std::io::Error| format!("cannot read: {e}");
    let meta = std::fs::metadata(path).map_err(cannot)?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    let size = meta.len();
    let file = std::fs::File::open(path).map_err(cannot)?;
    let mut head = Vec::with_capacity(HEADER);
    (&file)
        .take(HEADER as u64)
        .read_to_end(&mut head)
        .map_err(cannot)?;
    let expected = promised_len(&head, size)?;
    let mut b = Vec::new();
    b.try_reserve_exact(usize::try_from(expected).unwrap_or(usize::MAX))
        .map_err(|e| format!("cannot hold its {expected} bytes in memory: {e}"))?;
    b.extend_from_slice(&head);
    // A file that grew since it was measured is read one byte past its length: "padded".
    (&file)
        .take(expected.saturating_add(1) - HEADER as u64)
        .read_to_end(&mut b)
        .map_err(cannot)?;
    decode(&b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        Checkpoint {
            frame: 7,
            scene_crc: scene_crc("fps = 24"),
            state: (0..200u8).collect(),
        }
    }

    #[test]
    fn round_trip() {
        assert_eq!(decode(&encode(&sample())).unwrap(), sample());
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_caught() {
        let b = encode(&sample());
        for n in 0..b.len() {
            assert!(decode(&b[..n]).is_err(), "truncated to {n} bytes accepted");
        }
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x10;
            assert!(decode(&c).is_err(), "flipped byte {i} accepted");
        }
    }

    #[test]
    fn only_a_regular_file_of_the_length_its_header_gives_is_read() {
        let scratch = tempfile::Builder::new()
            .prefix("firn-ckpt-read-")
            .tempdir()
            .unwrap();
        let dir = scratch.path().to_path_buf();
        let b = encode(&sample());
        let good = dir.join("good.firnckpt");
        std::fs::write(&good, &b).unwrap();
        assert_eq!(read(&good).unwrap(), sample());
        let long = dir.join("long.firnckpt");
        std::fs::write(&long, [&b[..], b"x"].concat()).unwrap();
        assert!(read(&long).unwrap_err().contains("padded"));
        // A header that promises more than the file holds is refused before reading on.
        let mut huge = b.clone();
        huge[20..28].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
        std::fs::write(&long, &huge).unwrap();
        assert!(read(&long).unwrap_err().contains("the header promises"));
        assert_eq!(
            read(Path::new("/dev/zero")).unwrap_err(),
            "not a regular file"
        );
        assert!(read(&dir).unwrap_err().contains("not a regular file"));
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let b = encode(&sample());
        assert!(decode(&b[..b.len() - 3]).unwrap_err().contains("truncated"));
        let mut c = b.clone();
        c[40] ^= 1;
        assert!(decode(&c).unwrap_err().contains("checksum"));
        let mut c = b.clone();
        c[8] = 9;
        assert!(decode(&c).unwrap_err().contains("version 9"));
        // Version 1 states have no particle ids: refused by the container, never misread.
        let mut c = b.clone();
        c[8..12].copy_from_slice(&1u32.to_le_bytes());
        let e = decode(&c).unwrap_err();
        assert!(
            e.contains("version 1") && e.contains("reads version 2"),
            "{e}"
        );
        assert!(decode(b"PLY junk and more junk here").is_err());
    }
}
