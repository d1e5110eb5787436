//! Fixed-point formatting of `f64` that gives exactly the text of
//! `format!("{x:.d$}")`, fast: the diagnostics and status texts format
//! dozens of numbers per second of DVL time, and the standard formatter's
//! exact mode (its big-number fallback) was most of a 1 Hz replay's time.
//!
//! [`Fixed`] rounds `|x|·10^d` in `f64`; for `|x|·10^d < 2^40` that product is
//! within `2^-14` of the exact decimal value, so away from a tie (fraction
//! within `1e-3` of ½) its nearest integer is the exactly rounded one. Ties,
//! large values, NaN and infinities go to the standard formatter; the fast
//! path writes its digits itself, in one `write_str` (about a tenth of a 1 Hz
//! replay's time was the formatter's integer machinery).

use std::fmt;

/// `x` with `decimals` digits after the point, as `{:.decimals$}` prints it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed(pub f64, pub usize);

/// Largest `|x|·10^d` the fast path takes.
const FAST_LIMIT: f64 = (1u64 << 40) as f64;
/// Largest `decimals` the fast path takes.
const FAST_DECIMALS: usize = 9;
/// `10^d` for `d ≤ FAST_DECIMALS`, exact (as `10f64.powi(d)` gives them).
const POW10: [f64; FAST_DECIMALS + 1] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Fixed(x, d) = *self;
        match fast_digits(x, d) {
            Some(n) => f.write_str(digits(&mut [0u8; DIGITS_BUF], x.is_sign_negative(), n, d)),
            None => write!(f, "{x:.d$}"),
        }
    }
}

/// Appends `x` with `decimals` digits ([`Fixed`]) to `s`, or `-` for `None`:
/// the texts' way of writing a value that may not be known yet.
pub(crate) fn push_fixed_or_dash(s: &mut String, x: Option<f64>, decimals: usize) {
    use std::fmt::Write as _;
    match x {
        // writing to a String cannot fail
        Some(x) => drop(write!(s, "{}", Fixed(x, decimals))),
        None => s.push('-'),
    }
}

/// Bytes [`digits`] may need: a sign, 13 integer digits (`< 2^40`), a point, 9 decimals.
const DIGITS_BUF: usize = 32;

/// `n` (the value times `10^d`) as text with `d` decimals, written backwards
/// into the end of `buf`, without the standard formatter's machinery.
fn digits(buf: &mut [u8; DIGITS_BUF], negative: bool, mut n: u64, d: usize) -> &str {
    let mut i = buf.len();
    let mut put = |b: u8| {
        i -= 1;
        buf[i] = b;
    };
    for _ in 0..d {
        put(b'0' + (n % 10) as u8);
        n /= 10;
    }
    if d > 0 {
        put(b'.');
    }
    loop {
        put(b'0' + (n % 10) as u8);
        n /= 10;
        if n == 0 {
            break;
        }
    }
    if negative {
        put(b'-');
    }
    // ASCII digits, a point and a sign only
    std::str::from_utf8(&buf[i..]).unwrap_or("?")
}

/// `round(|x|·10^d)` when that is exactly the decimal rounding, else `None`.
fn fast_digits(x: f64, d: usize) -> Option<u64> {
    if d > FAST_DECIMALS || !x.is_finite() {
        return None;
    }
    let scaled = x.abs() * POW10[d];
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
    fn the_powers_of_ten_table_is_what_powi_gives() {
        for (d, p) in POW10.iter().enumerate() {
            assert_eq!(p.to_bits(), 10f64.powi(d as i32).to_bits(), "{d}");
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
