//! The fitted order of convergence: least squares of `ln(error)` against `ln(h)`.

/// The slope `p` of the least-squares line `ln e = ln c + p ln h` through the points
/// `(h, e)` whose error is finite and positive; `None` with fewer than two such points or
/// a single `h`.
pub fn fitted_order(points: &[(f64, f64)]) -> Option<f64> {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(h, e)| *h > 0.0 && e.is_finite() && *e > 0.0)
        .map(|(h, e)| (h.ln(), e.ln()))
        .collect();
    if logs.len() < 2 {
        return None;
    }
    let n = logs.len() as f64;
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_the_exponent_of_a_power_law() {
        let pts: Vec<(f64, f64)> = [1.0, 0.5, 0.25, 0.125]
            .iter()
            .map(|&h: &f64| (h, 3.0 * h.powf(1.7)))
            .collect();
        let p = fitted_order(&pts).unwrap();
        assert!((p - 1.7).abs() < 1e-12, "{p}");
    }

    #[test]
    fn skips_unusable_points_and_refuses_too_few() {
        let pts = [
            (1.0, 0.1),
            (0.5, f64::NAN),
            (0.25, 0.0),
            (0.125, 0.1 / 64.0),
        ];
        assert!((fitted_order(&pts).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(fitted_order(&[(1.0, 0.1)]), None);
        assert_eq!(fitted_order(&[(1.0, 0.1), (1.0, 0.2)]), None);
    }
}
