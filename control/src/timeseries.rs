//! The columns of `timeseries.csv`, defined once, written row by row to any [`std::io::Write`].
//!
//! Columns: `t`, then `q_<joint>`, `qd_<joint>`, `tau_<joint>`, `tau_R_<joint>` for every joint in
//! chain order, then `h`, `sum_abs_tau`, `position_error_m`, `orientation_error_rad`,
//! `null_space_velocity`, `sigma_min_lower_bound` (SI units; numbers in Rust's shortest
//! round-trip form).

use crate::model::Model;
use crate::simulation::Record;
use std::fmt::Write as _;
use std::io::Write;

/// The trailing scalar columns, in order.
pub const SCALAR_COLUMNS: [&str; 6] =
    ["h", "sum_abs_tau", "position_error_m", "orientation_error_rad", "null_space_velocity", "sigma_min_lower_bound"];

/// Every column name, in order.
pub fn csv_columns(model: &Model) -> Vec<String> {
    let mut header = vec!["t".to_string()];
    for prefix in ["q", "qd", "tau", "tau_R"] {
        header.extend(model.joints.iter().map(|j| format!("{prefix}_{}", j.name)));
    }
    header.extend(SCALAR_COLUMNS.map(String::from));
    header
}

/// Writes the header at creation and one line per [`CsvWriter::write`]; one reused line buffer.
pub struct CsvWriter<W: Write> {
    out: W,
    line: String,
    columns: usize,
}

impl<W: Write> CsvWriter<W> {
    /// Writes the header line for `model`.
    pub fn new(mut out: W, model: &Model) -> std::io::Result<Self> {
        let columns = csv_columns(model);
        writeln!(out, "{}", columns.join(","))?;
        Ok(Self { out, line: String::new(), columns: columns.len() })
    }

    /// Writes one row.
    pub fn write(&mut self, r: &Record) -> std::io::Result<()> {
        self.line.clear();
        let scalars = [r.torque_cost, r.sum_abs_tau, r.position_error, r.orientation_error, r.null_space_velocity, r.min_singular_value];
        let values = std::iter::once(r.time)
            .chain(r.q.iter().copied())
            .chain(r.qd.iter().copied())
            .chain(r.tau.iter().copied())
            .chain(r.tau_external.iter().copied())
            .chain(scalars);
        let mut count = 0;
        for (i, v) in values.enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            let _ = write!(self.line, "{v}");
            count += 1;
        }
        if count != self.columns {
            return Err(std::io::Error::other(format!(
                "a record has {count} values for {} columns (another model's record?)",
                self.columns
            )));
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
