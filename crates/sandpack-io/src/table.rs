//! Result tables: CSV and JSON, written atomically.
//!
//! Numbers are printed so they read back to the same `f64`: plain decimal for magnitudes in
//! [1e-4, 1e15) (integers stay integers, e.g. a step count), shortest exponent form otherwise.

use std::io;
use std::path::Path;

use serde::Serialize;

use crate::atomic::{AtomicError, atomic_write_with};

/// Why a table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Io(#[from] AtomicError),
    #[error("{file}: row {row} has {found} values but the header has {expected} columns")]
    RowLength {
        file: String,
        row: usize,
        found: usize,
        expected: usize,
    },
    #[error("{file}: {message}")]
    Encode { file: String, message: String },
}

/// Format one number for a table: exact round trip, readable for everyday magnitudes.
pub fn format_number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e15).contains(&a) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn quote(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

/// Write a numeric CSV table: one header line, then one line per row. Every row must have
/// as many values as the header has names.
pub fn write_csv<R>(path: impl AsRef<Path>, header: &[&str], rows: &[R]) -> Result<(), TableError>
where
    R: AsRef<[f64]>,
{
    let path = path.as_ref();
    for (i, r) in rows.iter().enumerate() {
        if r.as_ref().len() != header.len() {
            return Err(TableError::RowLength {
                file: path.display().to_string(),
                row: i,
                found: r.as_ref().len(),
                expected: header.len(),
            });
        }
    }
    atomic_write_with(path, |w| {
        let head: Vec<String> = header.iter().map(|h| quote(h)).collect();
        writeln!(w, "{}", head.join(","))?;
        let mut line = String::new();
        for r in rows {
            line.clear();
            for (k, v) in r.as_ref().iter().enumerate() {
                if k > 0 {
                    line.push(',');
                }
                line.push_str(&format_number(*v));
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Write records of any serialisable struct as CSV (header from the field names), for tables
/// with text or integer columns.
pub fn write_csv_records<T: Serialize>(
    path: impl AsRef<Path>,
    records: &[T],
) -> Result<(), TableError> {
    let path = path.as_ref();
    // Encode in memory first so an encoding error leaves no file behind.
    let mut wtr = csv::Writer::from_writer(Vec::new());
    for r in records {
        wtr.serialize(r).map_err(|e| TableError::Encode {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
    }
    let bytes = wtr.into_inner().map_err(|e| TableError::Encode {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    crate::atomic::atomic_write(path, &bytes)?;
    Ok(())
}

/// Write `value` as pretty JSON (with a final newline), atomically.
pub fn write_json<T: Serialize + ?Sized>(
    path: impl AsRef<Path>,
    value: &T,
) -> Result<(), TableError> {
    let path = path.as_ref();
    atomic_write_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(io::Error::other)?;
        w.write_all(b"\n")
    })?;
    Ok(())
}
