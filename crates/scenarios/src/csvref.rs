//! Reference files: `t,f_long,f_lat` CSV, read with errors naming file, line and column.

use std::path::Path;

use mca_model::Output;

use crate::{DriveConfig, ScenarioError};

/// Whether the CSV file's header (its first line that is not a `#` comment) names `col`.
pub fn has_column(path: &Path, col: &str) -> Result<bool, ScenarioError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| ScenarioError::File {
            path: path.display().to_string(),
            message: format!("cannot open: {e}"),
        })?;
    let headers = rdr.headers().map_err(|e| ScenarioError::File {
        path: path.display().to_string(),
        message: format!("cannot read the header: {e}"),
    })?;
    Ok(headers.iter().any(|h| h == col))
}

/// The largest magnitude a column's values may have, and the configuration key (and the unit
/// it is read in) that sets it, for the error that refuses a larger one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound<'a> {
    /// The largest magnitude, in the column's unit.
    pub max_abs: f64,
    /// The key that sets it, as the error names it, e.g. `drive.max_accel_mps2`.
    pub key: &'a str,
    /// The key's value as written (in its own unit).
    pub written: f64,
    /// The column's unit.
    pub unit: &'a str,
    /// The factor from the column's unit to the key's.
    pub to_key_unit: f64,
}

impl Bound<'_> {
    /// `v` in the column's unit and, where the key's differs, in the key's.
    fn show(&self, v: f64) -> String {
        use mca_model::config::num;
        if self.to_key_unit == 1.0 {
            format!("{} {}", num(v), self.unit)
        } else {
            format!(
                "{} {} ({} in the key's unit)",
                num(v),
                self.unit,
                num((v * self.to_key_unit).round())
            )
        }
    }
}

/// Reads the named numeric columns of a CSV file in which `time_col` strictly increases.
///
/// Returns the times and, per row, the values of `cols` in their order. Errors name the file, the
/// line and the column.
pub fn read_columns<const K: usize>(
    path: &Path,
    time_col: &str,
    cols: [&str; K],
) -> Result<(Vec<f64>, Vec<[f64; K]>), ScenarioError> {
    read_columns_within(path, time_col, cols, [None; K])
}

/// [`read_columns`], each column with its [`Bound`] where given: a value beyond it is refused
/// with its line, its column and the key that bounds it.
pub fn read_columns_within<const K: usize>(
    path: &Path,
    time_col: &str,
    cols: [&str; K],
    bounds: [Option<Bound<'_>>; K],
) -> Result<(Vec<f64>, Vec<[f64; K]>), ScenarioError> {
    let file_err = |message: String| ScenarioError::File {
        path: path.display().to_string(),
        message,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| file_err(format!("cannot open: {e}")))?;
    let headers = rdr
        .headers()
        .map_err(|e| file_err(format!("cannot read the header: {e}")))?
        .clone();
    let find = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            file_err(format!(
                "line 1: missing column `{name}` (header has: {})",
                headers.iter().collect::<Vec<_>>().join(",")
            ))
        })
    };
    let it = find(time_col)?;
    let mut idx = [0usize; K];
    for (k, c) in cols.iter().enumerate() {
        idx[k] = find(c)?;
    }
    let mut times = Vec::new();
    let mut rows = Vec::new();
    let mut prev: Option<(f64, u64)> = None;
    for rec in rdr.records() {
        let rec = rec.map_err(|e| file_err(format!("malformed CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line());
        let field = |i: usize, name: &str| -> Result<f64, ScenarioError> {
            let s = rec.get(i).ok_or_else(|| {
                file_err(format!(
                    "line {line}, column `{name}` (column {}): missing value",
                    i + 1
                ))
            })?;
            let v: f64 = s.parse().map_err(|_| {
                file_err(format!(
                    "line {line}, column `{name}` (column {}): `{s}` is not a number",
                    i + 1
                ))
            })?;
            if !v.is_finite() {
                return Err(file_err(format!(
                    "line {line}, column `{name}` (column {}): `{s}` is not finite",
                    i + 1
                )));
            }
            Ok(v)
        };
        let t = field(it, time_col)?;
        if let Some((tp, lp)) = prev {
            if t <= tp {
                return Err(file_err(format!(
                    "line {line}, column `{time_col}` (column {}): time {t} does not increase (line {lp} has {tp})",
                    it + 1
                )));
            }
        }
        prev = Some((t, line));
        let mut row = [0.0; K];
        for k in 0..K {
            row[k] = field(idx[k], cols[k])?;
            if let Some(b) = bounds[k] {
                if row[k].abs() > b.max_abs || b.max_abs.is_nan() {
                    return Err(file_err(format!(
                        "line {line}, column `{}` (column {}): {} is beyond {} = {} (a glitch, or a file in another unit)",
                        cols[k],
                        idx[k] + 1,
                        b.show(row[k]),
                        b.key,
                        b.written
                    )));
                }
            }
        }
        times.push(t);
        rows.push(row);
    }
    if times.len() < 2 {
        return Err(file_err(format!(
            "needs at least two data rows, found {}",
            times.len()
        )));
    }
    Ok((times, rows))
}

/// Reads a reference file with columns `t,f_long,f_lat`, each force within
/// `drive.max_accel_mps2`.
pub fn read_reference_csv(
    path: &Path,
    drive: &DriveConfig,
) -> Result<(Vec<f64>, Vec<Output>), ScenarioError> {
    let b = Some(drive.accel_bound());
    let (t, rows) = read_columns_within(path, "t", ["f_long", "f_lat"], [b, b])?;
    Ok((
        t,
        rows.iter().map(|r| mca_model::planar(r[0], r[1])).collect(),
    ))
}

/// Linear interpolation of `(t, f)` (times increasing) at `t_0 + k ts` for every such time up to
/// the last sample.
pub fn resample<T>(t: &[f64], f: &[T], ts: f64) -> Vec<T>
where
    T: Copy + std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
{
    let mut out = Vec::new();
    let (Some(&t0), Some(&tn)) = (t.first(), t.last()) else {
        return out;
    };
    let n = ((tn - t0) / ts + 1e-9).floor() as usize + 1;
    let mut j = 0;
    for k in 0..n {
        let tk = t0 + k as f64 * ts;
        while j + 2 < t.len() && t[j + 1] <= tk {
            j += 1;
        }
        let w = ((tk - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
        out.push(f[j] * (1.0 - w) + f[j + 1] * w);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("mca-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn err(name: &str, text: &str) -> String {
        read_reference_csv(&write(name, text), &DriveConfig::default())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn reads_and_resamples_linearly() {
        let p = write("ok.csv", "t,f_lat,f_long\n0,0,0\n0.1,1,2\n0.3,3,2\n");
        let (t, f) = read_reference_csv(&p, &DriveConfig::default()).unwrap();
        let r = resample(&t, &f, 0.05);
        assert_eq!(r.len(), 7);
        assert_relative_eq!(r[1][0], 1.0, max_relative = 1e-12); // f_long at 0.05
        assert_relative_eq!(r[1][1], 0.5, max_relative = 1e-12);
        assert_relative_eq!(r[4][1], 2.0, max_relative = 1e-12); // f_lat at 0.2
        assert_relative_eq!(r[6][1], 3.0, max_relative = 1e-12);
    }

    #[test]
    fn missing_column_is_named() {
        let e = err("miss.csv", "t,f_long\n0,1\n1,2\n");
        assert!(e.contains("miss.csv") && e.contains("`f_lat`"), "{e}");
    }

    #[test]
    fn non_numeric_value_names_line_and_column() {
        let e = err("nn.csv", "t,f_long,f_lat\n0,1,1\n0.1,abc,1\n");
        assert!(e.contains("nn.csv"), "{e}");
        assert!(
            e.contains("line 3") && e.contains("`f_long`") && e.contains("abc"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_value_names_line_and_column() {
        let e = err("inf.csv", "t,f_long,f_lat\n0,1,1\n0.1,1,inf\n0.2,1,1\n");
        assert!(
            e.contains("line 3") && e.contains("`f_lat`") && e.contains("not finite"),
            "{e}"
        );
        let e = err("nan.csv", "t,f_long,f_lat\n0,1,1\n0.1,NaN,1\n");
        assert!(e.contains("line 3") && e.contains("not finite"), "{e}");
    }

    #[test]
    fn time_that_does_not_increase_is_refused() {
        let e = err("time.csv", "t,f_long,f_lat\n0,1,1\n0.1,1,1\n0.1,1,1\n");
        assert!(
            e.contains("time.csv") && e.contains("line 4") && e.contains("`t`"),
            "{e}"
        );
        assert!(e.contains("does not increase"), "{e}");
    }

    #[test]
    fn short_row_is_refused() {
        let e = err("short.csv", "t,f_long,f_lat\n0,1,1\n0.1,1\n");
        assert!(e.contains("line 3") && e.contains("missing value"), "{e}");
    }
}
