//! Scratch directories for tests.

/// A fresh, empty directory tagged `tag` under the system temp dir, removed when the returned
/// guard drops.
pub fn scratch(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("firn-io-test-{tag}-"))
        .tempdir()
        .expect("create a scratch directory")
}
