//! The report of one verification case.

use serde::Serialize;

/// Measured value against reference, with the tolerance that decides pass or fail.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CaseReport {
    /// Case name.
    pub case: String,
    /// What was measured, in words with units.
    pub quantity: String,
    /// Measured value.
    pub measured: f64,
    /// Reference value.
    pub reference: f64,
    /// Error used for the verdict (relative unless `quantity` says otherwise).
    pub error: f64,
    /// Tolerance on `error`.
    pub tolerance: f64,
    /// Whether `error <= tolerance` (or the case's own criterion).
    pub pass: bool,
    /// Extra detail (e.g. secondary measurements).
    pub detail: String,
}

impl CaseReport {
    /// A report whose verdict is `error <= tolerance`.
    pub fn new(
        case: &str,
        quantity: &str,
        measured: f64,
        reference: f64,
        error: f64,
        tolerance: f64,
        detail: String,
    ) -> Self {
        CaseReport {
            case: case.to_string(),
            quantity: quantity.to_string(),
            measured,
            reference,
            error,
            tolerance,
            pass: error.is_finite() && error <= tolerance,
            detail,
        }
    }
}

/// Relative error `|a - b| / |b|` of `a` against the reference `b`.
pub(crate) fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The point of a series with the largest relative error, for cases judged by their worst
/// point (a NaN error is kept, so it fails the case).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Worst {
    /// Relative error `|measured - reference| / |reference|`.
    pub error: f64,
    /// Measured value at that point.
    pub measured: f64,
    /// Reference value at that point.
    pub reference: f64,
}

impl Worst {
    /// Keeps `(measured, reference)` when its relative error is the largest so far.
    pub fn record(&mut self, measured: f64, reference: f64) {
        let error = rel(measured, reference);
        if !self.error.is_nan() && (error.is_nan() || error > self.error) {
            *self = Worst {
                error,
                measured,
                reference,
            };
        }
    }

    /// The report of `case`: this point against `tolerance` on its relative error.
    pub fn report(self, case: &str, quantity: &str, tolerance: f64, detail: String) -> CaseReport {
        CaseReport::new(
            case,
            quantity,
            self.measured,
            self.reference,
            self.error,
            tolerance,
            detail,
        )
    }
}

impl std::fmt::Display for CaseReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:<24} {} {:<40} measured {:>12.6e}  reference {:>12.6e}  error {:>9.3e} (tol {:.1e})",
            self.case,
            if self.pass { "PASS" } else { "FAIL" },
            self.quantity,
            self.measured,
            self.reference,
            self.error,
            self.tolerance
        )?;
        if !self.detail.is_empty() {
            write!(f, "  [{}]", self.detail)?;
        }
        Ok(())
    }
}

/// Why a case could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ValidateError {
    /// Unknown case name.
    #[error("unknown validation case `{0}`; known: {known}", known = crate::CASES.join(", "))]
    UnknownCase(String),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] firn_sim::SimError),
    /// The case could not be set up (e.g. no worker threads).
    #[error("setup failed: {0}")]
    Setup(String),
}
