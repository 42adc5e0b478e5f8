//! Float text for the track CSV: the shortest digits that read back to the same `f64`, laid out
//! as Python's `repr` lays them out, so a file is the same whichever writer made it.
//!
//! Digits: Rust's `{:e}` formatting gives the shortest round-trip digit string (the one
//! closest to the value among the shortest), as Python's `repr` does. Layout of `repr` with
//! the value `0.D x 10^p` (`D` the digits, `p` the decimal point position): positional when
//! `-4 < p <= 16` (`1.5`, `0.0001`, `1000000000000000.0`, always with a `.`), otherwise
//! `d.ddde[+-]XX` with at least two exponent digits (`1e-05`, `1.5e+16`); `nan`, `inf`,
//! `-inf`, and `-0.0` for negative zero.

use std::fmt::Write;

/// Appends Python's `repr(x)` of `x` to `out`.
pub fn push_repr(out: &mut String, x: f64) {
    if x.is_nan() {
        out.push_str("nan");
        return;
    }
    if x.is_infinite() {
        out.push_str(if x > 0.0 { "inf" } else { "-inf" });
        return;
    }
    if x.is_sign_negative() {
        out.push('-');
    }
    // shortest round-trip digits: "d.ddde<exp>" (or "de<exp>")
    let mut sci = String::with_capacity(32);
    write!(sci, "{:e}", x.abs()).expect("formatting into a String cannot fail");
    let (mantissa, exp) = sci.split_once('e').expect("{:e} always has an exponent");
    let exp: i32 = exp.parse().expect("{:e} writes an integer exponent");
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    let n = digits.len() as i32;
    // value = 0.D x 10^p
    let p = exp + 1;
    if -4 < p && p <= 16 {
        if p <= 0 {
            out.push_str("0.");
            out.extend(std::iter::repeat_n('0', (-p) as usize));
            out.push_str(&digits);
        } else if p >= n {
            out.push_str(&digits);
            out.extend(std::iter::repeat_n('0', (p - n) as usize));
            out.push_str(".0");
        } else {
            out.push_str(&digits[..p as usize]);
            out.push('.');
            out.push_str(&digits[p as usize..]);
        }
    } else {
        out.push_str(&digits[..1]);
        if n > 1 {
            out.push('.');
            out.push_str(&digits[1..]);
        }
        let e = p - 1;
        write!(out, "e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
            .expect("formatting into a String cannot fail");
    }
}

/// `repr(x)` as a new string.
pub fn repr(x: f64) -> String {
    let mut s = String::new();
    push_repr(&mut s, x);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_python_repr_on_known_values() {
        // the right-hand sides are what CPython 3.11 prints
        let cases: &[(f64, &str)] = &[
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (1.0 / 3.0, "0.3333333333333333"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (0.000123, "0.000123"),
            (0.0000123, "1.23e-05"),
            (123456.789, "123456.789"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.5e16, "1.5e+16"),
            (9007199254740993.0, "9007199254740992.0"),
            (1e100, "1e+100"),
            (5e-324, "5e-324"),
            (f64::MAX, "1.7976931348623157e+308"),
            (f64::NAN, "nan"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (2.356_194_490_192_345, "2.356194490192345"),
        ];
        for &(x, want) in cases {
            assert_eq!(repr(x), want, "{x:e}");
        }
    }

    #[test]
    fn reads_back_to_the_same_float() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..100_000 {
            // xorshift64: arbitrary bit patterns, every exponent
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = f64::from_bits(state);
            if x.is_finite() {
                assert_eq!(repr(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
            }
        }
    }
}
