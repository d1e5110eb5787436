//! Fixed-point formatting of `f64` that gives exactly the text of
//! `format!("{x:.d$}")`, fast: the diagnostics and status texts format
//! dozens of numbers per second of DVL time, and the standard formatter's
//! exact mode (its big-number fallback) was most of a 1 Hz replay's time.
//!
//! [`Fixed`] rounds `|x|·10^d` in `f64`; for `|x|·10^d < 2^40` that product is
//! within `2^-14` of the exact decimal value, so away from a tie (fraction
//! within `1e-3` of ½) its nearest integer is the exactly rounded one. Ties,
//! large values, NaN and infinities go to the standard formatter.

use std::fmt;

/// `x` with `decimals` digits after the point, as `{:.decimals$}` prints it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed(pub f64, pub usize);

/// Largest `|x|·10^d` the fast path takes.
const FAST_LIMIT: f64 = (1u64 << 40) as f64;
/// Largest `decimals` the fast path takes.
const FAST_DECIMALS: usize = 9;

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Fixed(x, d) = *self;
        if let Some(n) = fast_digits(x, d) {
            let p = 10u64.pow(d as u32);
            let sign = if x.is_sign_negative() { "-" } else { "" };
            if d == 0 {
                write!(f, "{sign}{n}")
            } else {
                write!(f, "{sign}{}.{:0d$}", n / p, n % p)
            }
        } else {
            write!(f, "{x:.d$}")
        }
    }
}

/// `round(|x|·10^d)` when that is exactly the decimal rounding, else `None`.
fn fast_digits(x: f64, d: usize) -> Option<u64> {
    if d > FAST_DECIMALS || !x.is_finite() {
        return None;
    }
    let scaled = x.abs() * 10f64.powi(d as i32);
    if scaled >= FAST_LIMIT {
        return None;
    }
    let frac = scaled - scaled.floor();
    ((frac - 0.5).abs() >= 1e-3).then(|| scaled.round() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(x: f64, d: usize) {
        assert_eq!(Fixed(x, d).to_string(), format!("{x:.d$}"), "x = {x:e}, d = {d}");
    }

    #[test]
    fn fixed_prints_what_the_standard_formatter_prints() {
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            0.125,
            0.375,
            1e-12,
            -1e-12,
            0.0005,
            0.00049999,
            0.9999999,
            999.9995,
            1e11,
            1.1e12,
            1e300,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            f64::MIN_POSITIVE,
        ];
        for d in 0..=10 {
            for x in specials {
                same(x, d);
            }
        }
        // a fixed pseudo-random sweep over signs, magnitudes 1e-9..1e13 and digits 0..=7
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..400_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let mantissa = (state >> 11) as f64 / (1u64 << 53) as f64;
            let exponent = ((state % 23) as i32) - 9;
            let sign = if state & 1 == 0 { 1.0 } else { -1.0 };
            same(sign * mantissa * 10f64.powi(exponent), (state >> 5) as usize % 8);
        }
    }

    #[test]
    fn fixed_keeps_ties_exact_by_the_standard_path() {
        // exactly representable ties: the standard formatter's rounding stands
        for (x, d) in [(0.125, 2), (2.5, 0), (0.5, 0), (1.0625, 3), (-3.5, 0)] {
            assert!(fast_digits(x, d).is_none(), "{x} {d}");
            same(x, d);
        }
    }
}
