//! The columns of `timeseries.csv`, taken from the runtime's variable table, written row by row
//! to any [`std::io::Write`].
//!
//! Columns: `t`, then the inputs `q.<joint>` and `qd.<joint>` of the physical joints in chain
//! order, then every output of the table in its order (`tau.<joint>`, `tau_R.<joint>`, `h`,
//! `sum_abs_tau`, `position_error`, ..., `q_virtual.<joint>`, ..., `status`): the FMU's variable
//! names, in SI units; Booleans as 0 or 1, `status` as its 1-based item; numbers in Rust's
//! shortest round-trip form.

use crate::controllers::Method;
use crate::runtime::{OutputKey, Runtime, RuntimeError, RuntimeOptions, VariableKind, VariableTable};
use crate::scenario::Scenario;
use crate::simulation::Record;
use std::fmt::Write as _;
use std::io::Write;

/// What the columns read: the recorded physical state and the runtime's outputs.
#[derive(Clone, Debug)]
pub struct Columns {
    names: Vec<String>,
    /// Model indices of the physical joints (the `q.*` and `qd.*` columns).
    physical: Vec<usize>,
    outputs: Vec<OutputKey>,
    /// Virtual joints of the table (the size of the outputs' virtual-joint vectors).
    virtual_joints: usize,
}

impl Columns {
    /// The columns of a runtime's table (`physical`: model indices of its physical joints).
    pub fn of_table(table: &VariableTable, physical: &[usize]) -> Self {
        let mut names = vec!["t".to_string()];
        let mut outputs = Vec::new();
        let inputs = |pick: fn(&VariableKind) -> bool| table.inputs().filter(move |v| pick(&v.kind)).map(|v| v.name.clone());
        names.extend(inputs(|k| matches!(k, VariableKind::Q(_))));
        names.extend(inputs(|k| matches!(k, VariableKind::Qd(_))));
        for v in table.outputs() {
            if let VariableKind::Output(key) = v.kind {
                names.push(v.name.clone());
                outputs.push(key);
            }
        }
        let virtual_joints = table.outputs().filter(|v| v.name.starts_with("q_virtual.")).count();
        Columns { names, physical: physical.to_vec(), outputs, virtual_joints }
    }

    /// The columns of `brace simulate` for this scenario and method.
    pub fn new(scenario: &Scenario, method: Method) -> Result<Self, RuntimeError> {
        let runtime = Runtime::new(&scenario.controller_setup(), RuntimeOptions::new(method))?;
        Ok(Self::of_table(runtime.variables(), runtime.physical_indices()))
    }

    /// Every column name, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Appends one row's values, comma-separated, to `line`; returns how many.
    fn write_row(&self, r: &Record, line: &mut String) -> usize {
        let values = std::iter::once(r.time)
            .chain(self.physical.iter().map(|&i| r.q[i]))
            .chain(self.physical.iter().map(|&i| r.qd[i]))
            .chain(self.outputs.iter().map(|key| key.read(&r.outputs)));
        let mut count = 0;
        for (i, v) in values.enumerate() {
            if i > 0 {
                line.push(',');
            }
            let _ = write!(line, "{v}");
            count += 1;
        }
        count
    }
}

/// Writes the header at creation and one line per [`CsvWriter::write`]; one reused line buffer.
pub struct CsvWriter<W: Write> {
    out: W,
    line: String,
    columns: Columns,
}

impl<W: Write> CsvWriter<W> {
    /// Writes the header line.
    pub fn new(mut out: W, columns: Columns) -> std::io::Result<Self> {
        writeln!(out, "{}", columns.names.join(","))?;
        Ok(Self { out, line: String::new(), columns })
    }

    /// Writes one row.
    pub fn write(&mut self, r: &Record) -> std::io::Result<()> {
        self.line.clear();
        let shape_fits = self.columns.physical.iter().all(|&i| i < r.q.len() && i < r.qd.len())
            && r.outputs.tau.len() == self.columns.physical.len()
            && r.outputs.tau_external.len() == self.columns.physical.len()
            && r.outputs.safety.saturated.len() == self.columns.physical.len()
            && r.outputs.safety.rate_limited.len() == self.columns.physical.len()
            && [r.outputs.q_virtual.len(), r.outputs.qd_virtual.len(), r.outputs.virtual_limit_excursion.len()]
                .iter()
                .all(|&n| n == self.columns.virtual_joints);
        let count = if shape_fits { self.columns.write_row(r, &mut self.line) } else { 0 };
        if count != self.columns.names.len() {
            return Err(std::io::Error::other(format!(
                "a record has {count} values for {} columns (another model's record?)",
                self.columns.names.len()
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
