//! Bisection for the largest passing value of a pass/fail test, as a state machine: the caller
//! asks for the next value to try, runs its trial, and records the outcome, so every trial can
//! be reported as it finishes.
//!
//! The bracket `[lo, hi]` is halved geometrically (the midpoint is `sqrt(lo hi)`), since a CFL
//! limit is a ratio. The upper end is tried first: if it passes, the limit is at least `hi`.
//! The lower end is assumed to pass and only tried when every midpoint failed, which saves the
//! costliest trial (the smallest step) wherever the limit lies above it. Bisection assumes
//! the outcome is monotone (pass below the limit, fail above); it finds one transition where
//! it is not.

/// Where a bisection stands.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// The upper end is untried.
    Top,
    /// Halving `[lo, hi]`, with `hi` failed and `lo` passed if `lo_passed`.
    Halving,
    /// Every midpoint failed: the lower end is untried.
    Bottom,
    /// Finished.
    Done,
}

/// A bisection of `[lo, hi]` to a relative width `width`.
#[derive(Clone, Debug)]
pub(crate) struct Bisection {
    lo: f64,
    hi: f64,
    width: f64,
    lo_passed: bool,
    hi_failed: bool,
    phase: Phase,
}

/// What a finished bisection found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Found {
    /// The largest value that passed (`None`: even the lowest failed).
    pub passed: Option<f64>,
    /// The smallest value that failed (`None`: even the highest passed).
    pub failed: Option<f64>,
}

impl Bisection {
    /// A bisection of `[lo, hi]` (0 < lo < hi) until `hi / lo <= 1 + width`.
    pub(crate) fn new(lo: f64, hi: f64, width: f64) -> Bisection {
        Bisection {
            lo,
            hi,
            width,
            lo_passed: false,
            hi_failed: false,
            phase: Phase::Top,
        }
    }

    /// Halvings left from a bracket of ratio `hi / lo` to one of `1 + width`.
    fn halvings(lo: f64, hi: f64, width: f64) -> usize {
        let (mut l, target) = ((hi / lo).ln(), (1.0 + width).ln());
        let mut n = 0;
        while l > target {
            l *= 0.5;
            n += 1;
        }
        n
    }

    /// The most trials a bisection of `[lo, hi]` to `width` takes.
    pub(crate) fn max_trials(lo: f64, hi: f64, width: f64) -> usize {
        2 + Self::halvings(lo, hi, width)
    }

    /// The value to try next, `None` when finished.
    pub(crate) fn next(&self) -> Option<f64> {
        match self.phase {
            Phase::Top => Some(self.hi),
            Phase::Halving => Some((self.lo * self.hi).sqrt()),
            Phase::Bottom => Some(self.lo),
            Phase::Done => None,
        }
    }

    /// Records whether the value [`Bisection::next`] gave passed.
    pub(crate) fn record(&mut self, passed: bool) {
        let Some(x) = self.next() else { return };
        match self.phase {
            Phase::Top if passed => {
                self.lo = x;
                self.lo_passed = true;
                self.phase = Phase::Done;
            }
            Phase::Top => self.hi_failed = true,
            Phase::Halving if passed => {
                self.lo = x;
                self.lo_passed = true;
            }
            Phase::Halving => self.hi = x,
            Phase::Bottom => {
                self.lo_passed = passed;
                self.phase = Phase::Done;
                return;
            }
            Phase::Done => return,
        }
        if self.phase != Phase::Done {
            self.phase = if Self::halvings(self.lo, self.hi, self.width) > 0 {
                Phase::Halving
            } else if self.lo_passed {
                Phase::Done
            } else {
                Phase::Bottom
            };
        }
    }

    /// Trials left at most.
    pub(crate) fn remaining(&self) -> usize {
        let halving = Self::halvings(self.lo, self.hi, self.width);
        match self.phase {
            Phase::Top => 2 + halving,
            Phase::Halving => halving + usize::from(!self.lo_passed),
            Phase::Bottom => 1,
            Phase::Done => 0,
        }
    }

    /// The result, once [`Bisection::next`] gives `None`.
    pub(crate) fn found(&self) -> Option<Found> {
        (self.phase == Phase::Done).then(|| Found {
            passed: self.lo_passed.then_some(self.lo),
            failed: if !self.lo_passed {
                Some(self.lo)
            } else {
                self.hi_failed.then_some(self.hi)
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bisects `[lo, hi]` to `width` against `pass`, returning the result and the values tried.
    fn run(lo: f64, hi: f64, width: f64, pass: impl Fn(f64) -> bool) -> (Found, Vec<f64>) {
        let mut b = Bisection::new(lo, hi, width);
        let mut tried = Vec::new();
        while let Some(x) = b.next() {
            assert!(b.remaining() >= 1);
            let before = b.remaining();
            tried.push(x);
            b.record(pass(x));
            assert!(b.remaining() < before, "the bound falls with every trial");
        }
        assert!(tried.len() <= Bisection::max_trials(lo, hi, width));
        (b.found().expect("finished"), tried)
    }

    #[test]
    fn a_threshold_inside_the_bracket_is_bracketed_to_the_width() {
        for t in [0.051, 0.0731, 0.5, 0.9999, 1.0, 2.345, 7.9] {
            let (found, tried) = run(0.05, 8.0, 0.05, |x| x <= t);
            let (lo, hi) = (found.passed.expect("passed"), found.failed.expect("failed"));
            assert!(lo <= t && t < hi, "threshold {t}: [{lo}, {hi}]");
            assert!(hi / lo <= 1.05 + 1e-12, "threshold {t}: [{lo}, {hi}]");
            // Both ends of the answer were actually tried, with the outcome reported.
            assert!(tried.contains(&lo) && tried.contains(&hi), "{tried:?}");
            assert_eq!(tried[0], 8.0, "the upper end first");
        }
    }

    #[test]
    fn the_lower_end_is_tried_only_when_every_midpoint_failed() {
        let (found, tried) = run(0.05, 8.0, 0.05, |x| x <= 0.0505);
        assert_eq!(found.passed, Some(0.05));
        assert!(found.failed.expect("failed") / 0.05 <= 1.05 + 1e-12);
        assert_eq!(tried.last(), Some(&0.05));
        let (_, tried) = run(0.05, 8.0, 0.05, |x| x <= 3.0);
        assert!(!tried.contains(&0.05), "{tried:?}");
    }

    #[test]
    fn all_pass_and_all_fail_are_reported_as_such() {
        let (found, tried) = run(0.05, 8.0, 0.05, |_| true);
        assert_eq!(
            found,
            Found {
                passed: Some(8.0),
                failed: None
            }
        );
        assert_eq!(tried, vec![8.0]);
        let (found, tried) = run(0.05, 8.0, 0.05, |_| false);
        assert_eq!(
            found,
            Found {
                passed: None,
                failed: Some(0.05)
            }
        );
        assert_eq!(tried.len(), Bisection::max_trials(0.05, 8.0, 0.05));
    }

    #[test]
    fn the_trial_count_follows_the_width() {
        // ln(160) / ln(1.05) = 104: seven halvings, plus both ends.
        assert_eq!(Bisection::max_trials(0.05, 8.0, 0.05), 9);
        // ln(160) / ln(1.25) = 22.7: five halvings.
        assert_eq!(Bisection::max_trials(0.05, 8.0, 0.25), 7);
        let (_, tried) = run(0.05, 8.0, 0.25, |x| x <= 1.3);
        assert_eq!(tried.len(), 6, "{tried:?}");
    }
}
