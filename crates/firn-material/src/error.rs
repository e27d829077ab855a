//! Errors of the material crate.

/// Invalid material parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MaterialError {
    /// A parameter is outside its physical range.
    #[error("{name} = {} is out of range: {expected}", firn_math::Num(*value as f32))]
    OutOfRange {
        /// Parameter name as in scene files (e.g. "density").
        name: &'static str,
        /// The value given.
        value: f64,
        /// What was expected (e.g. "> 0").
        expected: &'static str,
    },
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f32) -> Result<f32, MaterialError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(MaterialError::OutOfRange {
            name,
            value: value as f64,
            expected: "a finite value > 0",
        })
    }
}
