//! The run directory's CSV table, written at the speed of the formatting itself:
//! the bytes of `np.savetxt(path, table, fmt="%.10g", delimiter=",", header=header,
//! comments="")`, without a Python float and a `%` per number.
//!
//! `%.10g` (C's printf, which Python's `%` follows): the number rounded to 10
//! significant digits, d.ddddddddd × 10^X; written in fixed notation when
//! -4 ≤ X < 10, else as d.ddddddddde±XX; trailing zeros (and a bare point) dropped.
//! Rust's `{:.9e}` gives exactly those digits and that exponent: both it and the C
//! library round the exact binary value correctly (to nearest, ties to even).

use std::fs::File;
use std::io::{BufWriter, Write};

use numpy::ndarray::{s, ArrayView2};
use numpy::PyReadonlyArray2;
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use rayon::prelude::*;

/// 10^k for k = 0..=22: the powers of ten a double holds exactly.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// The 10 significant digits of |x| > 0 as an integer in [10^9, 10^10) and the
/// decimal exponent X of the first, for 1e-13 ≤ |x| < 1e10 (nearly every number
/// of a log), where the scaling by 10^(9-X) is one exact product: its rounding
/// error is kept by a fused multiply-add, so the rounding to an integer is
/// decided on the exact product. None where it is too close to a tie to decide
/// that way, or out of range: the caller then formats exactly.
fn digits_fast(a: f64) -> Option<(u64, i32)> {
    if !(1e-13..1e10).contains(&a) {
        return None;
    }
    let mut exp = a.log10().floor() as i32;
    for _ in 0..2 {
        // log10 may land one off next to a power of ten: then the other side.
        let k = 9 - exp;
        if !(0..=22).contains(&k) {
            return None;
        }
        let scale = POW10[k as usize];
        let hi = a * scale; // in about [1e9, 1e10]: below 2^34, so floor and hi - fl are exact
        let lo = a.mul_add(scale, -hi); // a · scale = hi + lo exactly
        let fl = hi.floor();
        let frac = (hi - fl) + lo; // the exact fraction, to a rounding of 1e-16
        if (frac - 0.5).abs() < 1e-6 {
            return None; // too near a tie to decide here
        }
        let n = fl as u64 + (frac > 0.5) as u64;
        match n {
            0..1_000_000_000 => exp -= 1,
            // a · 10^k rounds up to 10^10: the value is 1.000000000 × 10^(X+1).
            10_000_000_000 => return Some((1_000_000_000, exp + 1)),
            10_000_000_001.. => exp += 1,
            _ => return Some((n, exp)),
        }
    }
    None
}

/// Appends `x` as `%.10g` writes it.
fn push_g10(out: &mut Vec<u8>, x: f64, sci: &mut String) {
    if !x.is_finite() {
        out.extend_from_slice(if x.is_nan() {
            b"nan"
        } else if x > 0.0 {
            b"inf"
        } else {
            b"-inf"
        });
        return;
    }
    if x.is_sign_negative() {
        out.push(b'-');
    }
    if x == 0.0 {
        out.push(b'0');
        return;
    }
    let mut digits = [0u8; 10];
    let exp = if let Some((mut n, exp)) = digits_fast(x.abs()) {
        for d in digits.iter_mut().rev() {
            *d = b'0' + (n % 10) as u8;
            n /= 10;
        }
        exp
    } else {
        sci.clear();
        use std::fmt::Write as _;
        let _ = write!(sci, "{:.9e}", x.abs()); // "d.ddddddddde[-]X", rounded exactly
        let (mantissa, exponent) = sci.split_once('e').expect("{:e} always writes an exponent");
        let m = mantissa.as_bytes();
        digits[0] = m[0];
        digits[1..].copy_from_slice(&m[2..11]);
        exponent.parse().expect("{:e} writes an integer exponent")
    };
    // Significant digits once trailing zeros go.
    let used = digits.iter().rposition(|&d| d != b'0').map_or(1, |i| i + 1);
    if (-4..10).contains(&exp) {
        if exp >= 0 {
            let int_len = exp as usize + 1;
            out.extend_from_slice(&digits[..int_len]);
            if used > int_len {
                out.push(b'.');
                out.extend_from_slice(&digits[int_len..used]);
            }
        } else {
            out.extend_from_slice(b"0.");
            out.extend(std::iter::repeat_n(b'0', (-exp - 1) as usize));
            out.extend_from_slice(&digits[..used]);
        }
    } else {
        out.push(digits[0]);
        if used > 1 {
            out.push(b'.');
            out.extend_from_slice(&digits[1..used]);
        }
        out.push(b'e');
        out.push(if exp < 0 { b'-' } else { b'+' });
        let _ = std::io::Write::write_fmt(out, format_args!("{:02}", exp.unsigned_abs()));
    }
}

/// The table's rows as `%.10g` values joined by commas, one line each.
fn format_rows(table: &ArrayView2<'_, f64>, out: &mut Vec<u8>) {
    let mut sci = String::with_capacity(32);
    for row in table.rows() {
        for (k, &x) in row.iter().enumerate() {
            if k > 0 {
                out.push(b',');
            }
            push_g10(out, x, &mut sci);
        }
        out.push(b'\n');
    }
}

/// write_csv(path, table, header): the line `header` (bytes) then the rows of the
/// 2-D float64 `table` at path, as np.savetxt(fmt="%.10g", delimiter=",",
/// comments="") writes them ("\n" line ends).
#[pyfunction]
fn write_csv(
    py: Python<'_>,
    path: std::path::PathBuf,
    table: PyReadonlyArray2<'_, f64>,
    header: &[u8],
) -> PyResult<()> {
    let view = table.as_array();
    py.detach(|| -> std::io::Result<()> {
        let mut f = BufWriter::with_capacity(1 << 20, File::create(&path)?);
        f.write_all(header)?;
        f.write_all(b"\n")?;
        // Blocks of rows formatted on the cores at hand, written in order.
        const BLOCK: usize = 1024;
        let rows = view.nrows();
        let blocks: Vec<Vec<u8>> = (0..rows.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let mut buf = Vec::with_capacity(BLOCK * view.ncols() * 16);
                format_rows(&view.slice(s![b * BLOCK..((b + 1) * BLOCK).min(rows), ..]), &mut buf);
                buf
            })
            .collect();
        for buf in &blocks {
            f.write_all(buf)?;
        }
        f.flush()
    })
    .map_err(|e| PyOSError::new_err(e.to_string()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(write_csv, m)?)?;
    Ok(())
}
