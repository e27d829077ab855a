//! Numbers as people read them in messages: `1e30` and `1e-9`, not
//! `1000000015047466200000000000000` and `0.0000000009999999717180685`.

use std::fmt;

/// A number printed for a person: the shortest digits that round-trip in the value's own
/// precision (so an `f32` prints as the `f32` it is), in exponent form outside 1e-4 ..= 1e6.
/// Wrap values in messages: `format!("{}", Num(x))`.
#[derive(Clone, Copy, Debug)]
pub struct Num<T>(pub T);

fn write_num<T: fmt::Display + fmt::LowerExp>(
    f: &mut fmt::Formatter<'_>,
    x: T,
    abs: f64,
) -> fmt::Result {
    if abs != 0.0 && abs.is_finite() && !(1e-4..1e6).contains(&abs) {
        write!(f, "{x:e}")
    } else {
        write!(f, "{x}")
    }
}

impl fmt::Display for Num<f64> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_num(f, self.0, self.0.abs())
    }
}

impl fmt::Display for Num<f32> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_num(f, self.0, f64::from(self.0).abs())
    }
}

/// An estimate printed for a person: three significant digits, in exponent form outside
/// 1e-4 ..= 1e6 (`2.73e33`, `0.167`, `1.5e9`, `4800`).
#[derive(Clone, Copy, Debug)]
pub struct Approx(pub f64);

impl fmt::Display for Approx {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let abs = x.abs();
        if !abs.is_finite() || abs == 0.0 {
            return write!(f, "{x}");
        }
        let text = if (1e-4..1e6).contains(&abs) {
            let decimals = (2 - abs.log10().floor() as i32).max(0) as usize;
            let t = format!("{x:.decimals$}");
            if t.contains('.') {
                t.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                t
            }
        } else {
            let t = format!("{x:.2e}");
            let (mantissa, exp) = t.split_once('e').unwrap_or((&t, "0"));
            let m = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{m}e{exp}")
        };
        f.write_str(&text)
    }
}

#[cfg(test)]
mod tests {
    use super::{Approx, Num};

    #[test]
    fn estimates_print_with_three_significant_digits() {
        assert_eq!(Approx(2.730666707756281e33).to_string(), "2.73e33");
        assert_eq!(Approx(0.16666666666666666).to_string(), "0.167");
        assert_eq!(Approx(1.0e9).to_string(), "1e9");
        assert_eq!(Approx(4800.0).to_string(), "4800");
        assert_eq!(Approx(12574.4).to_string(), "12574");
        assert_eq!(Approx(1.5e-7).to_string(), "1.5e-7");
        assert_eq!(Approx(0.0).to_string(), "0");
    }

    #[test]
    fn huge_and_tiny_values_print_in_exponent_form_with_their_own_digits() {
        assert_eq!(Num(1.0e30f32).to_string(), "1e30");
        assert_eq!(Num(1.0e30f64).to_string(), "1e30");
        assert_eq!(Num(1.0e-9f32).to_string(), "1e-9");
        assert_eq!(Num(-2.5e-7f64).to_string(), "-2.5e-7");
        assert_eq!(Num(0.5f32).to_string(), "0.5");
        assert_eq!(Num(1000.0f64).to_string(), "1000");
        assert_eq!(Num(0.0f32).to_string(), "0");
        assert_eq!(Num(f64::INFINITY).to_string(), "inf");
        assert_eq!(Num(f32::NAN).to_string(), "NaN");
    }
}
