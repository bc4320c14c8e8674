//! Writing `f64` into a byte buffer with exactly the bytes of Rust's `Display` (`format!("{v}")`),
//! about ten times faster.
//!
//! Both Rust's `Display` and Ryū (the `ryu` crate, Adams 2018) print the *shortest* digit string
//! that reads back to the same `f64`, the closest to the exact value among those. They differ only in
//! layout: Ryū writes `1e-7`, `1.0` and `1.5e16`, Rust's `Display` writes `0.0000001`, `1` and
//! `15000000000000000` (never an exponent). So the digits come from a shortest-digits formatter
//! on the stack and are laid out here as `Display` does: no exponent, no trailing `.0`, `-0` for
//! negative zero, `NaN`, `inf`, `-inf`. The byte equality with `format!` is checked on random and
//! edge-case values in `tests/float_format.rs`; the speed in `benches/core.rs` (`csv_format`).
//!
//! The common case takes its digits from Żmij (the `zmij` crate, Zverovich's Schubfach-based
//! algorithm), which lays them out as Ryū does but for a `+` in positive exponents (`1.5e+16`):
//! 26–27 against 34.5–35 ns a number for voltages of 17 digits on this VM, and the same digits as
//! Ryū on 2·10⁷ random values, bit patterns and edge cases (checked once when it was adopted; the
//! tests check the bytes against `Display`). The rare values that can be exact ties keep Ryū's
//! digits, whose tie rule `round_ties_up` corrects.

/// Appends `v` as `format!("{v}")` would write it.
///
/// The common cases are laid out straight from Żmij's text, whose form is known: without an
/// exponent (`1e-5 ≤ |v| < 1e16`) it is `Display`'s already but for a trailing `.0`; with one,
/// `d[.ddd]e[+-]x` has its digits in one piece. Only a value that can be an exact tie
/// (`may_be_tie`) goes the general way, which re-reads the digits (`push_f64_general`).
#[inline]
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    if !v.is_finite() || may_be_tie(v) {
        return push_f64_general(out, v);
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    let len = s.len();
    // The exponent is at most `e-324`: its `e` is among the last five bytes.
    let e_at = (2..=5.min(len - 1))
        .map(|k| len - k)
        .find(|&i| s[i] == b'e');
    let Some(e_at) = e_at else {
        out.extend_from_slice(s.strip_suffix(b".0").unwrap_or(s));
        return;
    };
    let exp = parse_exp(&s[e_at + 1..]);
    let (neg, mant) = match s[0] {
        b'-' => (true, &s[1..e_at]),
        _ => (false, &s[..e_at]),
    };
    if neg {
        out.push(b'-');
    }
    // `mant` is `d` or `d.ddd` with d ≠ 0: value = d.ddd × 10^exp.
    let lead = mant[0];
    let rest = if mant.len() > 2 { &mant[2..] } else { &[][..] };
    if exp < 0 {
        out.extend_from_slice(b"0.");
        out.extend(std::iter::repeat_n(b'0', (-exp - 1) as usize));
        out.push(lead);
        out.extend_from_slice(rest);
    } else {
        // Żmij (as Ryū) uses an exponent from 1e16 up: more places than digits, so no point.
        out.push(lead);
        out.extend_from_slice(rest);
        out.extend(std::iter::repeat_n(b'0', exp as usize - rest.len()));
    }
}

/// Whether `v` can be an exact tie between two shortest digit strings, where Ryū and `Display`
/// round differently ([`round_ties_up`]): only `v = M·2^e2` (M odd) with `−27 ≤ e2 < 0`.
#[inline]
fn may_be_tie(v: f64) -> bool {
    tie_candidate(v).is_some()
}

/// `v = M·2^e2` with M odd, when `−27 ≤ e2 < 0` (the only values that can be exact ties); `None`
/// otherwise and for zero.
#[inline]
fn tie_candidate(v: f64) -> Option<(u64, i32)> {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e2) = if biased == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), biased - 1075)
    };
    if m == 0 {
        return None;
    }
    let tz = m.trailing_zeros();
    let e2 = e2 + tz as i32;
    (-27..0).contains(&e2).then_some((m >> tz, e2))
}

/// [`push_f64`] for every value: Ryū's digits re-read and laid out, ties rounded as `Display`.
fn push_f64_general(out: &mut Vec<u8>, v: f64) {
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
    let mut point = int_digits + exp;
    round_ties_up(v, &mut digits, &mut n, &mut point);
    let digits = &digits[..n];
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

/// Ryū breaks an exact tie between two shortest candidates towards the even digit; Rust's
/// `Display` rounds it away from zero (`2⁻²⁵` is `…695313`, not `…695312`). A tie needs the exact
/// value to have one digit more than the shortest form, the last a 5: only `v = M·2⁻ᵏ` with
/// `M·5ᵏ < 10¹⁸` (`M` odd). Then the exact digits `M·5ᵏ` are known, and the rounded-down
/// candidate is replaced by the rounded-up one.
fn round_ties_up(v: f64, digits: &mut [u8; 24], n: &mut usize, point: &mut i32) {
    let Some((m, e2)) = tie_candidate(v) else {
        return;
    };
    let k = (-e2) as u32;
    let Some(exact) = 5u128
        .checked_pow(k)
        .and_then(|p| p.checked_mul(u128::from(m)))
    else {
        return;
    };
    if exact >= 1_000_000_000_000_000_000 {
        return;
    }
    let len = exact.ilog10() as usize + 1;
    if len != *n + 1 {
        return;
    }
    let shortest = digits[..*n]
        .iter()
        .fold(0u128, |a, &c| a * 10 + u128::from(c - b'0'));
    if shortest != exact / 10 || *point != len as i32 - k as i32 {
        return;
    }
    // Add one in the last place, carrying; `99…9` becomes `1` one place up.
    let mut i = *n;
    while i > 0 {
        i -= 1;
        if digits[i] == b'9' {
            digits[i] = b'0';
        } else {
            digits[i] += 1;
            break;
        }
        if i == 0 {
            digits[0] = b'1';
            *point += 1;
        }
    }
    while *n > 0 && digits[*n - 1] == b'0' {
        *n -= 1;
    }
}

fn parse_exp(s: &[u8]) -> i32 {
    let (neg, s) = match s.first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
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
