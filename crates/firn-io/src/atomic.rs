//! Crash-safe file writes: write a temporary sibling, `fsync` it, then rename it over the
//! destination, so a crash or kill never leaves a partial file under the final name.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};

/// Buffer size of the streaming writer handed to [`write_atomic_with`] callbacks (bytes).
const BUFFER_BYTES: usize = 1 << 20;

/// Writes `bytes` to `path` atomically: readers see either the old file or the complete new one.
///
/// The data goes to `.<name>.tmp-<pid>` in the same directory (same filesystem, so the rename
/// is atomic), is `sync_all`ed, and is then renamed over `path`. On failure the temporary file
/// is removed and the destination is left untouched. Concurrent writes to the *same* path from
/// one process are not supported (they share the temporary name).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Streams output into `path` atomically through a buffered writer passed to `f`.
///
/// Same guarantees as [`write_atomic`]; if `f` returns an error nothing is renamed, the
/// temporary file is removed and the error is reported against `path`.
pub fn write_atomic_with(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<()> {
    let wrap = |source: io::Error| IoError::Write {
        path: path.to_path_buf(),
        source,
    };
    let tmp = temp_sibling(path).map_err(wrap)?;
    match write_and_sync(&tmp, f) {
        Ok(()) => {}
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(wrap(e));
        }
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(wrap(e));
    }
    sync_parent_dir(path);
    Ok(())
}

/// The temporary sibling `.<name>.tmp-<pid>` of `path`.
fn temp_sibling(path: &Path) -> io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "destination path has no file name",
        )
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    Ok(path.with_file_name(tmp_name))
}

/// Removes the temporary siblings (`.<name>.tmp-<pid>`) that other processes left in `dir`
/// when they were killed mid-write; returns the files removed. Those of this process are kept.
pub fn remove_stale_temps(dir: &Path) -> Result<Vec<PathBuf>> {
    let wrap = |source: io::Error| IoError::Read {
        path: dir.to_path_buf(),
        source,
    };
    let own = format!(".tmp-{}", std::process::id());
    let mut removed = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(wrap)? {
        let entry = entry.map_err(wrap)?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let stale = name.starts_with('.')
            && name
                .rsplit_once(".tmp-")
                .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
            && !name.ends_with(&own);
        if stale && entry.file_type().map_err(wrap)?.is_file() {
            std::fs::remove_file(entry.path()).map_err(wrap)?;
            removed.push(entry.path());
        }
    }
    removed.sort();
    Ok(removed)
}

/// Creates `tmp`, runs the writer callback through a buffer, flushes and `fsync`s.
fn write_and_sync(tmp: &Path, f: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let file = File::create(tmp)?;
    let mut w = BufWriter::with_capacity(BUFFER_BYTES, file);
    f(&mut w)?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()
}

/// Best-effort `fsync` of the containing directory so the rename itself is durable (Unix only).
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::scratch;

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_content_and_leaves_no_temp_file() {
        let dir = scratch("atomic-content");
        let path = dir.path().join("frame.bin");
        write_atomic(&path, b"hello firn").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"hello firn");
        assert_eq!(entries(dir.path()), vec!["frame.bin".to_string()]);
    }

    #[test]
    fn overwrites_existing_file() {
        let dir = scratch("atomic-overwrite");
        let path = dir.path().join("f.txt");
        write_atomic(&path, b"a much longer first version").unwrap();
        write_atomic(&path, b"short").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"short");
        assert_eq!(entries(dir.path()), vec!["f.txt".to_string()]);
    }

    #[test]
    fn streaming_writer_is_buffered_and_complete() {
        let dir = scratch("atomic-stream");
        let path = dir.path().join("s.txt");
        write_atomic_with(&path, |w| {
            for i in 0..10_000 {
                writeln!(w, "{i}")?;
            }
            Ok(())
        })
        .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 10_000);
        assert_eq!(text.lines().last(), Some("9999"));
        assert_eq!(entries(dir.path()), vec!["s.txt".to_string()]);
    }

    #[test]
    fn failing_callback_keeps_old_file_and_removes_temp() {
        let dir = scratch("atomic-fail");
        let path = dir.path().join("keep.txt");
        write_atomic(&path, b"old").unwrap();
        let err = write_atomic_with(&path, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("simulated failure"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("keep.txt"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(entries(dir.path()), vec!["keep.txt".to_string()]);
    }

    #[test]
    fn missing_directory_error_names_path() {
        let dir = scratch("atomic-missing");
        let path = dir.path().join("no-such-dir").join("out.ply");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert!(matches!(err, IoError::Write { .. }));
        let msg = err.to_string();
        assert!(msg.contains(&path.display().to_string()), "{msg}");
    }

    #[test]
    fn stale_temps_of_other_processes_are_removed() {
        let dir = scratch("atomic-stale");
        let own = temp_sibling(&dir.path().join("b.ply")).unwrap();
        for name in [
            ".a.ply.tmp-1",
            "frame.ply",
            ".hidden",
            ".c.tmp-x",
            "d.ply.tmp-2",
        ] {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        std::fs::write(&own, b"x").unwrap();
        let removed = remove_stale_temps(dir.path()).unwrap();
        assert_eq!(removed, [dir.path().join(".a.ply.tmp-1")]);
        let mut left = entries(dir.path());
        left.sort();
        let own_name = own.file_name().unwrap().to_string_lossy().into_owned();
        let mut want = vec![
            ".c.tmp-x",
            ".hidden",
            "d.ply.tmp-2",
            "frame.ply",
            own_name.as_str(),
        ];
        want.sort();
        assert_eq!(left, want);
    }

    #[test]
    fn temp_name_is_hidden_sibling() {
        let tmp = temp_sibling(Path::new("/a/b/frame_0001.ply")).unwrap();
        assert_eq!(
            tmp,
            PathBuf::from(format!("/a/b/.frame_0001.ply.tmp-{}", std::process::id()))
        );
    }
}
