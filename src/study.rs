//! `firn study`: runs a study of numerical settings ([`firn_study`], re-exported here), shows its
//! progress on stderr and writes its files.

#[doc(inline)]
pub use firn_study::*;

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// One progress line for a finished point (the display when stderr is not a terminal).
fn line(p: &Progress<'_>) -> String {
    let mut what: Vec<String> = p
        .point
        .errors
        .iter()
        .map(|(name, e)| format!("{name} error {e:.3e}"))
        .collect();
    if !p.point.completed() {
        what.push(p.point.outcome.clone());
    }
    if what.is_empty() {
        what.push("nothing measured".into());
    }
    format!(
        "[{}/{}] {} ({}) {}: {}, {:.2} s",
        p.done,
        p.total,
        p.point.problem,
        p.point.material,
        p.point.settings(),
        what.join(", "),
        p.point.wall_s
    )
}

/// Runs study `name` on `threads` workers (0: all cores) and writes its files into `out`,
/// with a bar on stderr on a terminal and a line per point otherwise. Returns the report and
/// the files written.
pub fn run_and_write(
    name: &str,
    quick: bool,
    out: &Path,
    threads: usize,
) -> Result<(StudyReport, Vec<PathBuf>), StudyError> {
    let opts = StudyOptions {
        quick,
        pool: crate::run::pool(threads),
    };
    let mut bar: Option<ProgressBar> = None;
    let terminal = std::io::stderr().is_terminal();
    let report = run_study(name, &opts, &mut |p| {
        if !terminal {
            eprintln!("{}", line(&p));
            return;
        }
        let b = bar.get_or_insert_with(|| {
            let b = ProgressBar::new(p.total as u64);
            b.set_style(
                ProgressStyle::with_template("{bar:30} point {pos}/{len}  eta {eta}  {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        });
        b.set_message(p.point.settings());
        b.set_position(p.done as u64);
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let files = write_outputs(&report, out)?;
    Ok((report, files))
}
