//! Decimal number parsing straight from bytes, for the text parsers' inner loop.
//!
//! Why not `str::parse`: it needs a `&str` (a UTF-8 check per token) and its general algorithm
//! costs more than the SWC files' short decimals ("12.375", "-0.5", "1.") need. The fast path is
//! Clinger's: when the decimal mantissa `m` fits in 53 bits and `|e| <= 22`, both `m` and
//! `10^|e|` are exact `f64`s, so one IEEE multiply or divide gives the correctly rounded `f64`.
//!
//! Rounding that `f64` to `f32` is a second rounding. It can differ from rounding the exact
//! decimal only when the `f64` lies exactly halfway between two `f32`s: every `f32` halfway
//! point is itself an `f64`, and rounding is monotone, so if the `f64` is not that halfway
//! point it lies on the same side of it as the exact value. The fast path therefore checks the
//! 29 bits that `f32` drops and hands exact halfway cases, `f32` subnormals, long mantissas,
//! large exponents, `nan`/`inf` spellings and anything odd to `str::parse::<f32>` (correctly
//! rounded). The result is always the correctly rounded `f32`; the unit tests compare against
//! `str::parse` on many inputs.
//!
//! Measured (`examples/swc_speed.rs`, synthetic 5M-point SWC, 261 MB, one core): 355-366 MB/s
//! for the whole SWC parse with this fast path, 249 MB/s with `str::parse::<f32>` for every
//! field. No float-parsing crate was needed.

/// Exact powers of ten representable in `f64`.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parses a whole token as an `f32`, correctly rounded. Accepts what `str::parse::<f32>`
/// accepts (`1`, `-1.`, `.5`, `1e-3`, `+2`, `nan`, `inf`); `None` if the token is not a number.
#[inline]
pub(crate) fn parse_f32(tok: &[u8]) -> Option<f32> {
    match fast_f32(tok) {
        Some(v) => Some(v),
        None => slow_f32(tok),
    }
}

#[cold]
fn slow_f32(tok: &[u8]) -> Option<f32> {
    std::str::from_utf8(tok).ok()?.parse::<f32>().ok()
}

/// Clinger's fast path; `None` means "ask the slow path", not "invalid".
#[inline]
fn fast_f32(tok: &[u8]) -> Option<f32> {
    let (neg, mut i) = match tok.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let mut mant: u64 = 0;
    let mut sig = 0u32; // significant digits taken into `mant`
    let mut digits = 0u32; // all mantissa digits, leading zeros included
    let mut exp: i32 = 0;
    while let Some(&c) = tok.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        if mant != 0 || d != 0 {
            sig += 1;
        }
        mant = mant.wrapping_mul(10).wrapping_add(d as u64);
        digits += 1;
        i += 1;
    }
    if tok.get(i) == Some(&b'.') {
        i += 1;
        while let Some(&c) = tok.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            if mant != 0 || d != 0 {
                sig += 1;
            }
            mant = mant.wrapping_mul(10).wrapping_add(d as u64);
            digits += 1;
            exp = exp.saturating_sub(1);
            i += 1;
        }
    }
    if digits == 0 || sig > 19 {
        return None;
    }
    if let Some(&(b'e' | b'E')) = tok.get(i) {
        i += 1;
        let eneg = match tok.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let start = i;
        let mut e: i32 = 0;
        while let Some(&c) = tok.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            e = e.saturating_mul(10).saturating_add(d as i32);
            i += 1;
        }
        if i == start {
            return None;
        }
        exp = exp.saturating_add(if eneg { -e } else { e });
    }
    if i != tok.len() {
        return None;
    }
    if mant == 0 {
        return Some(if neg { -0.0 } else { 0.0 });
    }
    if mant > (1u64 << 53) || !(-22..=22).contains(&exp) {
        return None;
    }
    let m = mant as f64;
    let d = if exp >= 0 {
        m * POW10[exp as usize]
    } else {
        m / POW10[(-exp) as usize]
    };
    // f32 subnormals round at a different bit; an exact f32 halfway point may be a double
    // rounding. Both are rare: let the slow path decide.
    if d < f32::MIN_POSITIVE as f64 || d.to_bits() & ((1 << 29) - 1) == 1 << 28 {
        return None;
    }
    let v = d as f32;
    Some(if neg { -v } else { v })
}

/// Parses a whole token as an integer. Also accepts an integral float spelling (`3.0`, `-1.0`,
/// `1e3`), as some SWC writers emit ids and parents that way.
#[inline]
pub(crate) fn parse_i64(tok: &[u8]) -> Option<i64> {
    let (neg, digits) = match tok.first() {
        Some(b'-') => (true, &tok[1..]),
        Some(b'+') => (false, &tok[1..]),
        _ => (false, tok),
    };
    if digits.is_empty() || digits.len() > 18 {
        return slow_i64(tok);
    }
    let mut v: i64 = 0;
    for &c in digits {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            return slow_i64(tok);
        }
        v = v * 10 + d as i64; // at most 18 digits: cannot overflow
    }
    Some(if neg { -v } else { v })
}

#[cold]
fn slow_i64(tok: &[u8]) -> Option<i64> {
    let s = std::str::from_utf8(tok).ok()?;
    if let Ok(v) = s.parse::<i64>() {
        return Some(v);
    }
    let f = s.parse::<f64>().ok()?;
    // 2^63 is exact in f64; the range check keeps the cast from saturating silently.
    (f.is_finite() && f.fract() == 0.0 && f.abs() < 9.2e18).then_some(f as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(s: &str) {
        let want = s.parse::<f32>().ok();
        let got = parse_f32(s.as_bytes());
        assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{s}");
    }

    #[test]
    fn floats_match_std() {
        for s in [
            "0",
            "-0",
            "1",
            "-1",
            "1.",
            "-1.",
            ".5",
            "-.5",
            "+2.25",
            "12.375",
            "0.1",
            "0.2",
            "0.3",
            "3.14159265358979",
            "1e3",
            "1E-3",
            "2.5e+2",
            "1e22",
            "1e23",
            "1e-22",
            "1e-45",
            "1e-40",
            "3.4028235e38",
            "3.4028236e38",
            "1e39",
            "16777217",
            "16777216.5",
            "9007199254740993",
            "12345678901234567890",
            "0.00000000000000000000000123",
            "1.00000000000000000000001",
            "nan",
            "NaN",
            "inf",
            "-inf",
            "infinity",
            "",
            "-",
            ".",
            "e5",
            "1e",
            "1e+",
            "1.2.3",
            "1x",
            "--1",
            "0x10",
            "1_000",
            " 1",
            // f32 halfway points written out exactly (ties-to-even decides).
            "1.00000005960464477539062500",
            "16777217.0",
            "33554435",
        ] {
            same(s);
        }
    }

    #[test]
    fn floats_match_std_on_a_sweep() {
        // A fixed-seed sweep over mantissas and exponents in the fast path's range.
        let mut rng = gtubes_testkit::Rng::new(12111);
        for _ in 0..200_000 {
            let digits = 1 + rng.below(12) as u32;
            let m = rng.next_u64() % 10u64.pow(digits);
            let e = rng.below(30) as i32 - 15;
            let s = if e < 0 {
                let digits = m.to_string();
                let k = (-e) as usize;
                if digits.len() > k {
                    format!(
                        "{}.{}",
                        &digits[..digits.len() - k],
                        &digits[digits.len() - k..]
                    )
                } else {
                    format!("0.{}{}", "0".repeat(k - digits.len()), digits)
                }
            } else {
                format!("{m}e{e}")
            };
            same(&s);
        }
    }

    #[test]
    fn integers() {
        assert_eq!(parse_i64(b"0"), Some(0));
        assert_eq!(parse_i64(b"-1"), Some(-1));
        assert_eq!(parse_i64(b"+17"), Some(17));
        assert_eq!(parse_i64(b"3.0"), Some(3));
        assert_eq!(parse_i64(b"-1.0"), Some(-1));
        assert_eq!(parse_i64(b"1e3"), Some(1000));
        assert_eq!(parse_i64(b"9223372036854775807"), Some(i64::MAX));
        assert_eq!(parse_i64(b"9223372036854775808"), None);
        assert_eq!(parse_i64(b"1.5"), None);
        assert_eq!(parse_i64(b"abc"), None);
        assert_eq!(parse_i64(b""), None);
        assert_eq!(parse_i64(b"-"), None);
        assert_eq!(parse_i64(b"nan"), None);
        assert_eq!(parse_i64(b"1e300"), None);
    }
}
