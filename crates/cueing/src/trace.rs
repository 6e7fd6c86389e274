//! The trace of supervised steps as CSV, one writer for every host: `mca run` (the simulator)
//! and `mca serve` write the same columns first ([`step_columns`]) and their own after them.

use std::fmt::Write as _;
use std::io::Write;

use mca_model::{Dof, Input, Output, State, INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS};

use crate::supervisor::{Rung, SupervisorState};
use crate::StepReport;

/// A column: its name, unit and meaning.
pub type Column = (&'static str, &'static str, &'static str);

/// The columns of a supervised step, in order: `t`, the references, the outputs, the states,
/// the inputs, `iterations,qp_iterations,solve_us,status,fallback,supervisor`. In 4-DoF the
/// references and outputs are `f_ref_long,f_ref_lat,f_long,f_lat` with the 12 states and 4
/// inputs of the paper; in 6-DoF `f_ref_vert,yaw_rate_ref` follow the references,
/// `f_vert,yaw_rate` the outputs, and all 18 states and 6 inputs are written.
pub fn step_columns(dof: Dof) -> Vec<Column> {
    let mut c = vec![("t", "s", "time of the step's start")];
    c.extend(&REFERENCE_COLUMNS[..dof.ny()]);
    c.extend(&OUTPUT_COLUMNS[..dof.ny()]);
    for (n, u) in STATE_NAMES.iter().zip(STATE_UNITS).take(dof.nx()) {
        c.push((n, u, "state at the step's start"));
    }
    for (n, u) in INPUT_NAMES.iter().zip(INPUT_UNITS).take(dof.nu()) {
        c.push((n, u, "command sent in the step"));
    }
    c.extend(STATUS_COLUMNS);
    c
}

const REFERENCE_COLUMNS: [Column; 4] = [
    (
        "f_ref_long",
        "m/s^2",
        "reference specific force, longitudinal, as given (before the input guard)",
    ),
    (
        "f_ref_lat",
        "m/s^2",
        "reference specific force, lateral, as given (before the input guard)",
    ),
    (
        "f_ref_vert",
        "m/s^2",
        "reference specific force, vertical, minus g, as given (before the input guard)",
    ),
    (
        "yaw_rate_ref",
        "rad/s",
        "reference yaw rate, as given (before the input guard)",
    ),
];

const OUTPUT_COLUMNS: [Column; 4] = [
    (
        "f_long",
        "m/s^2",
        "achieved specific force y(x), longitudinal",
    ),
    ("f_lat", "m/s^2", "achieved specific force y(x), lateral"),
    (
        "f_vert",
        "m/s^2",
        "achieved specific force y(x), vertical, minus g",
    ),
    ("yaw_rate", "rad/s", "achieved yaw rate y(x)"),
];

const STATUS_COLUMNS: [Column; 6] = [
    (
        "iterations",
        "-",
        "SQP iterations of the step (empty where none)",
    ),
    (
        "qp_iterations",
        "-",
        "QP iterations of the step (empty where none)",
    ),
    ("solve_us", "us", "wall-clock time of the supervised step"),
    ("status", "-", "the controller's status"),
    (
        "fallback",
        "-",
        "the rung of the supervisor's chain that was sent (primary: the controller's own)",
    ),
    ("supervisor", "-", "the supervisor's state"),
];

/// One supervised step, as a trace row records it.
#[derive(Clone, Copy, Debug)]
pub struct StepFields<'a> {
    /// Time of the step's start, s.
    pub t: f64,
    /// The reference as given, m/s^2.
    pub f_ref: Output,
    /// The specific force achieved, m/s^2.
    pub f: Output,
    /// The state at the step's start.
    pub x: &'a State,
    /// The command sent.
    pub u: &'a Input,
    /// The controller's report.
    pub report: &'a StepReport,
    /// The supervised step's wall time, us.
    pub solve_us: f64,
    /// The rung sent.
    pub rung: Rung,
    /// The supervisor's state.
    pub supervisor: SupervisorState,
}

/// A CSV trace: the header at creation, then one row per step. Reuses one buffer: a row
/// allocates nothing once the first is written.
pub struct TraceWriter<W: Write> {
    out: csv::Writer<W>,
    field: String,
    dof: Dof,
}

impl<W: Write> TraceWriter<W> {
    /// A trace into `w` whose header is [`step_columns`] of `dof` then `extra`.
    pub fn new(w: W, dof: Dof, extra: &[Column]) -> csv::Result<Self> {
        let mut out = csv::Writer::from_writer(w);
        for (n, _, _) in step_columns(dof).iter().chain(extra) {
            out.write_field(n)?;
        }
        out.write_record(None::<&[u8]>)?;
        Ok(Self {
            out,
            field: String::new(),
            dof,
        })
    }

    fn put(&mut self, f: impl FnOnce(&mut String)) -> csv::Result<()> {
        self.field.clear();
        f(&mut self.field);
        self.out.write_field(self.field.as_bytes())
    }

    /// A number in the trace's precision (ten significant digits).
    pub fn number(&mut self, v: f64) -> csv::Result<()> {
        self.put(|s| {
            let _ = write!(s, "{v:.9e}");
        })
    }

    /// A field as written by `f` (an extra column's).
    pub fn field(&mut self, f: impl FnOnce(&mut String)) -> csv::Result<()> {
        self.put(f)
    }

    /// A step's fields; then the extra columns' (with [`Self::number`] or [`Self::field`]),
    /// then [`Self::end_row`].
    pub fn step(&mut self, s: &StepFields) -> csv::Result<()> {
        let t = s.t;
        self.put(|b| {
            let _ = write!(b, "{t:.4}");
        })?;
        let ny = self.dof.ny();
        for i in 0..ny {
            self.number(s.f_ref[i])?;
        }
        for i in 0..ny {
            self.number(s.f[i])?;
        }
        for i in 0..self.dof.nx() {
            self.number(s.x[i])?;
        }
        for i in 0..self.dof.nu() {
            self.number(s.u[i])?;
        }
        for v in [s.report.iterations, s.report.qp_iterations] {
            self.put(|b| {
                if let Some(v) = v {
                    let _ = write!(b, "{v}");
                }
            })?;
        }
        let us = s.solve_us;
        self.put(|b| {
            let _ = write!(b, "{us:.2}");
        })?;
        self.out.write_field(s.report.status.as_str())?;
        self.out.write_field(s.rung.as_str())?;
        self.out.write_field(s.supervisor.as_str())
    }

    /// Ends the row.
    pub fn end_row(&mut self) -> csv::Result<()> {
        self.out.write_record(None::<&[u8]>)
    }

    /// Flushes the writer.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}
