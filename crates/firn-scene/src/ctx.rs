//! Spans to errors: every refusal names the file, line, column, field and value.

use crate::error::SceneError;
use firn_material::MaterialError;
use firn_math::{Num, Real, Vector};
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// Turns spans into file:line:column errors.
pub(crate) struct Ctx<'a> {
    pub(crate) path: &'a Path,
    pub(crate) src: &'a str,
}

impl Ctx<'_> {
    pub(crate) fn invalid(
        &self,
        span: Range<usize>,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> SceneError {
        let upto = &self.src[..span.start.min(self.src.len())];
        let line = upto.matches('\n').count() + 1;
        let column = upto.len() - upto.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
        SceneError::Invalid {
            path: self.path.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn vector<const D: usize>(
        &self,
        v: &Spanned<Vec<f64>>,
        field: &str,
    ) -> Result<Vector<D>, SceneError> {
        self.vector_at(v.get_ref(), v.span(), field)
    }

    /// The corners of a box shape (`f("shape.min")`, `f("shape.max")`), refused unless `max`
    /// exceeds `min` on every axis.
    pub(crate) fn box_corners<const D: usize>(
        &self,
        (min, max): (&[f64], &[f64]),
        span: Range<usize>,
        f: &dyn Fn(&str) -> String,
    ) -> Result<(Vector<D>, Vector<D>), SceneError> {
        let lo = self.vector_at::<D>(min, span.clone(), &f("shape.min"))?;
        let hi = self.vector_at::<D>(max, span.clone(), &f("shape.max"))?;
        if (0..D).any(|a| hi[a] <= lo[a]) {
            return Err(self.invalid(
                span,
                &f("shape.max"),
                format!("{max:?}"),
                "must exceed shape.min on every axis",
            ));
        }
        Ok((lo, hi))
    }

    pub(crate) fn vector_at<const D: usize>(
        &self,
        vals: &[f64],
        span: Range<usize>,
        field: &str,
    ) -> Result<Vector<D>, SceneError> {
        if vals.len() != D {
            return Err(self.invalid(
                span,
                field,
                format!("{vals:?}"),
                format!("needs {D} components for dim = {D}"),
            ));
        }
        if vals.iter().any(|x| !x.is_finite()) {
            return Err(self.invalid(
                span,
                field,
                format!("{vals:?}"),
                "components must be finite",
            ));
        }
        Ok(Vector::<D>::from_iterator(vals.iter().map(|&x| x as Real)))
    }

    /// An optional value that must lie in `range` (inclusive), or `default` when absent.
    pub(crate) fn ranged<T>(
        &self,
        v: &Option<Spanned<T>>,
        field: &str,
        range: std::ops::RangeInclusive<T>,
        default: T,
    ) -> Result<T, SceneError>
    where
        T: Copy + PartialOrd + Shown,
    {
        let Some(v) = v else { return Ok(default) };
        let x = *v.get_ref();
        if range.contains(&x) {
            Ok(x)
        } else {
            Err(self.invalid(
                v.span(),
                field,
                x.shown(),
                format!(
                    "must be {} ..= {}",
                    range.start().shown(),
                    range.end().shown()
                ),
            ))
        }
    }

    pub(crate) fn positive(&self, v: &Spanned<f64>, field: &str) -> Result<Real, SceneError> {
        self.positive_at(*v.get_ref(), v.span(), field)
    }

    pub(crate) fn positive_at(
        &self,
        x: f64,
        span: Range<usize>,
        field: &str,
    ) -> Result<Real, SceneError> {
        // Checked after narrowing too: 1e-50 or 1e39 are not usable single-precision values.
        let y = x as Real;
        if x.is_finite() && x > 0.0 && y.is_finite() && y > 0.0 {
            Ok(y)
        } else {
            Err(self.invalid(
                span,
                field,
                Num(x),
                "must be a finite value > 0 in single precision (1.2e-38 .. 3.4e38)",
            ))
        }
    }

    pub(crate) fn choice_at<T: Copy>(
        &self,
        v: Option<&str>,
        span: Range<usize>,
        field: &str,
        options: &[(&str, T)],
        default: T,
    ) -> Result<T, SceneError> {
        let Some(v) = v else { return Ok(default) };
        options
            .iter()
            .find(|(name, _)| *name == v)
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
                self.invalid(
                    span,
                    field,
                    format!("{v:?}"),
                    format!("expected one of {names:?}"),
                )
            })
    }

    pub(crate) fn choice<T: Copy>(
        &self,
        v: &Option<Spanned<String>>,
        field: &str,
        options: &[(&str, T)],
        default: T,
    ) -> Result<T, SceneError> {
        let Some(v) = v else { return Ok(default) };
        options
            .iter()
            .find(|(name, _)| *name == v.get_ref())
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
                self.invalid(
                    v.span(),
                    field,
                    format!("{:?}", v.get_ref()),
                    format!("expected one of {names:?}"),
                )
            })
    }

    pub(crate) fn material_err(
        &self,
        span: Range<usize>,
        field: &str,
        e: MaterialError,
    ) -> SceneError {
        match e {
            MaterialError::OutOfRange {
                name,
                value,
                expected,
            } => self.invalid(
                span,
                &format!("{field}.{name}"),
                Num(value as Real),
                format!("expected {expected}"),
            ),
            other => self.invalid(span, field, "", other.to_string()),
        }
    }
}

/// A scene value as a person reads it (`1e30`, not thirty-one digits).
pub(crate) trait Shown {
    /// The value, printed.
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        Num(*self).to_string()
    }
}

impl Shown for i64 {
    fn shown(&self) -> String {
        self.to_string()
    }
}
