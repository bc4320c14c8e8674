//! Writing `f64` into a byte buffer with exactly the bytes of Rust's `Display` (`format!("{v}")`),
//! about ten times faster.
//!
//! Both Rust's `Display` and Ryū (the `ryu` crate, Adams 2018) print the *shortest* digit string
//! that reads back to the same `f64`, the closest to the exact value among those. They differ only in
//! layout: Ryū writes `1e-7`, `1.0` and `1.5e16`, Rust's `Display` writes `0.0000001`, `1` and
//! `15000000000000000` (never an exponent). So the digits come from `ryu::Buffer` on the stack and
//! are laid out here as `Display` does: no exponent, no trailing `.0`, `-0` for negative zero, `NaN`,
//! `inf`, `-inf`. The byte equality with `format!` is checked on random and edge-case values in
//! `tests/float_format.rs`; the speed in `benches/core.rs` (`csv_format`).

/// Appends `v` as `format!("{v}")` would write it.
#[inline]
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    if !v.is_finite() {
        out.extend_from_slice(if v.is_nan() {
            b"NaN"
        } else if v > 0.0 {
            b"inf"
        } else {
            b"-inf"
        });
        return;
    }
    let mut buf = ryu::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    // Split Ryū's `[-]digits[.digits][e[-]exp]` into significant digits and a decimal point
    // position: value = 0.d1 d2 … dn × 10^point.
    let (neg, s) = match s.first() {
        Some(b'-') => (true, &s[1..]),
        _ => (false, s),
    };
    let (mant, exp) = match s.iter().position(|&c| c == b'e') {
        Some(i) => (&s[..i], parse_exp(&s[i + 1..])),
        None => (s, 0),
    };
    let mut digits = [0u8; 24];
    let mut n = 0usize;
    let mut int_digits = 0i32;
    let mut seen_point = false;
    for &c in mant {
        if c == b'.' {
            seen_point = true;
            continue;
        }
        if n == 0 && c == b'0' {
            // A leading zero: moves the point left once past the decimal point.
            if seen_point {
                int_digits -= 1;
            }
            continue;
        }
        digits[n] = c;
        n += 1;
        if !seen_point {
            int_digits += 1;
        }
    }
    while n > 0 && digits[n - 1] == b'0' {
        n -= 1;
    }
    if neg {
        out.push(b'-');
    }
    if n == 0 {
        out.push(b'0');
        return;
    }
    let digits = &digits[..n];
    let point = int_digits + exp;
    let n = n as i32;
    if point <= 0 {
        out.extend_from_slice(b"0.");
        out.extend(std::iter::repeat_n(b'0', (-point) as usize));
        out.extend_from_slice(digits);
    } else if point < n {
        out.extend_from_slice(&digits[..point as usize]);
        out.push(b'.');
        out.extend_from_slice(&digits[point as usize..]);
    } else {
        out.extend_from_slice(digits);
        out.extend(std::iter::repeat_n(b'0', (point - n) as usize));
    }
}

fn parse_exp(s: &[u8]) -> i32 {
    let (neg, s) = match s.first() {
        Some(b'-') => (true, &s[1..]),
        _ => (false, s),
    };
    let e = s
        .iter()
        .fold(0i32, |a, &c| a * 10 + i32::from(c.wrapping_sub(b'0')));
    if neg { -e } else { e }
}

/// Appends an unsigned integer as `Display` writes it.
#[inline]
pub fn push_usize(out: &mut Vec<u8>, v: usize) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    let mut v = v;
    loop {
        i -= 1;
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend_from_slice(&buf[i..]);
}

/// Appends `true` or `false`.
#[inline]
pub fn push_bool(out: &mut Vec<u8>, v: bool) {
    out.extend_from_slice(if v { b"true" } else { b"false" });
}
