//! How `firn run` shows its progress on stderr: a bar on a terminal, one plain line per frame
//! otherwise (a render farm's log, `nohup`, `2>log`), nothing under `--quiet` or `--log-json`.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// One finished frame, as the progress display reports it.
pub(crate) struct FrameDone {
    /// Frame number.
    pub frame: u32,
    /// Simulated time at the end of the frame (s).
    pub time: f64,
    /// Steps the frame took.
    pub substeps: u64,
    /// Particle-steps per second of wall time over the frame.
    pub rate: f64,
}

/// The progress display of one run.
pub(crate) enum Progress {
    /// Nothing (`--quiet`, `--log-json`, a rank other than the writer).
    Hidden,
    /// An in-place bar on a terminal.
    Bar(ProgressBar),
    /// A line per frame, for logs.
    Lines {
        /// Last frame of the run.
        last: u32,
        /// Frames this process runs (`first..=last`).
        count: u32,
        /// Frames finished so far.
        done: u32,
        /// When the first frame of this process started.
        started: Instant,
    },
}

impl Progress {
    /// The display for frames `first..=last`: hidden unless `show`; a bar when stderr is a
    /// terminal, lines otherwise.
    pub(crate) fn new(show: bool, first: u32, last: u32) -> Self {
        if !show {
            return Progress::Hidden;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines {
                last,
                count: (last + 1).saturating_sub(first),
                done: 0,
                started: Instant::now(),
            };
        }
        let bar = ProgressBar::new(u64::from(last));
        bar.set_style(
            ProgressStyle::with_template("{bar:30} frame {pos}/{len}  eta {eta}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_position(u64::from(first.saturating_sub(1)));
        Progress::Bar(bar)
    }

    /// Report a finished frame.
    pub(crate) fn frame(&mut self, f: &FrameDone) {
        match self {
            Progress::Hidden => {}
            Progress::Bar(bar) => {
                bar.set_message(format!(
                    "{:.2}M particle-steps/s, {} substeps",
                    f.rate / 1e6,
                    f.substeps
                ));
                bar.inc(1);
            }
            Progress::Lines {
                last,
                count,
                done,
                started,
            } => {
                *done += 1;
                let elapsed = started.elapsed();
                let left = count.saturating_sub(*done);
                let eta = elapsed.mul_f64(f64::from(left) / f64::from((*done).max(1)));
                eprintln!(
                    "frame {}/{last}  t = {:.4} s  {} substeps  {:.2}M particle-steps/s  \
                     elapsed {}  eta {}",
                    f.frame,
                    f.time,
                    f.substeps,
                    f.rate / 1e6,
                    clock(elapsed),
                    clock(eta)
                );
            }
        }
    }

    /// The run stopped early (an error): leave the bar where it is.
    pub(crate) fn abandon(&self) {
        if let Progress::Bar(bar) = self {
            bar.abandon();
        }
    }

    /// The run finished.
    pub(crate) fn finish(&self) {
        if let Progress::Bar(bar) = self {
            bar.finish();
        }
    }
}

/// A duration as `1h02m03s`, `2m03s` or `3.2s`.
pub(crate) fn clock(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        return format!("{s:.1}s");
    }
    let whole = d.as_secs();
    let (h, m, sec) = (whole / 3600, whole / 60 % 60, whole % 60);
    if h > 0 {
        format!("{h}h{m:02}m{sec:02}s")
    } else {
        format!("{m}m{sec:02}s")
    }
}

#[cfg(test)]
mod tests {
    use super::clock;
    use std::time::Duration;

    #[test]
    fn clock_reads_as_hours_minutes_seconds() {
        assert_eq!(clock(Duration::from_millis(3240)), "3.2s");
        assert_eq!(clock(Duration::from_secs(123)), "2m03s");
        assert_eq!(clock(Duration::from_secs(3723)), "1h02m03s");
    }
}
