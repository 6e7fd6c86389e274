//! The recorded run and its CSV forms.

use std::fmt::Write as _;
use std::io::Write;

use mca_cueing::supervisor::Transition;
use mca_cueing::trace::{step_columns, StepFields, TraceWriter};
use mca_model::Dof;

use crate::faults::FAULT_KINDS;
use crate::Row;

/// A recorded closed-loop run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Step, s.
    pub ts: f64,
    /// The degrees of freedom cued (the columns it is written with).
    pub dof: Dof,
    /// One row per step.
    pub rows: Vec<Row>,
    /// The supervisor's state changes, in order.
    pub events: Vec<Transition>,
}

/// The column of the fault injected at a step.
pub const FAULT_COLUMN: (&str, &str, &str) =
    ("fault", "-", "the fault injected at the step (empty: none)");

/// The emulator plant's columns, after [`columns`]'s.
pub const PLANT_COLUMNS: [(&str, &str, &str); 9] = [
    (
        "leg_1",
        "m",
        "leg 1's length achieved at the step's start (emulator)",
    ),
    (
        "leg_2",
        "m",
        "leg 2's length achieved at the step's start (emulator)",
    ),
    (
        "leg_3",
        "m",
        "leg 3's length achieved at the step's start (emulator)",
    ),
    (
        "leg_4",
        "m",
        "leg 4's length achieved at the step's start (emulator)",
    ),
    (
        "leg_5",
        "m",
        "leg 5's length achieved at the step's start (emulator)",
    ),
    (
        "leg_6",
        "m",
        "leg 6's length achieved at the step's start (emulator)",
    ),
    (
        "f_emu_long",
        "m/s^2",
        "specific force achieved at the head, head frame x (emulator, full 3-D)",
    ),
    (
        "f_emu_lat",
        "m/s^2",
        "specific force achieved at the head, head frame y (emulator, full 3-D)",
    ),
    (
        "end_stop_hits",
        "-",
        "end-stop strikes during the step that led here, all legs (emulator)",
    ),
];

/// The emulator plant's columns of heave and yaw, after [`PLANT_COLUMNS`] in 6-DoF.
pub const PLANT_SIX_COLUMNS: [(&str, &str, &str); 2] = [
    (
        "f_emu_vert",
        "m/s^2",
        "specific force achieved at the head, head frame z, minus g (emulator, full 3-D)",
    ),
    (
        "yaw_rate_emu",
        "rad/s",
        "yaw rate achieved at the head, head frame z (emulator, full 3-D)",
    ),
];

/// The columns of `trace.csv` on a plant: [`columns`], then on the emulator [`PLANT_COLUMNS`]
/// (and in 6-DoF [`PLANT_SIX_COLUMNS`]).
pub fn columns_for(dof: Dof, emulator: bool) -> Vec<(&'static str, &'static str, &'static str)> {
    let mut c = columns(dof);
    if emulator {
        c.extend(PLANT_COLUMNS);
        if dof == Dof::Six {
            c.extend(PLANT_SIX_COLUMNS);
        }
    }
    c
}

/// The columns of `trace.csv`: name, unit (`-` for none) and meaning, in order. The header of
/// the file and its sidecar `trace.columns.csv` are both written from this list (with
/// [`PLANT_COLUMNS`] after them on the emulator plant).
pub fn columns(dof: Dof) -> Vec<(&'static str, &'static str, &'static str)> {
    let mut c = step_columns(dof);
    c.push(FAULT_COLUMN);
    c
}

impl Trace {
    /// Whether the rows carry the emulator plant's columns.
    pub fn has_plant(&self) -> bool {
        self.rows.first().is_some_and(|r| r.plant.is_some())
    }

    /// The columns of [`columns_for`] as CSV: `column,unit,meaning` (the sidecar
    /// `trace.columns.csv`).
    pub fn write_columns_csv<W: Write>(&self, w: W) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(["column", "unit", "meaning"])?;
        for (n, u, m) in columns_for(self.dof, self.has_plant()) {
            out.write_record([n, u, m])?;
        }
        out.flush()?;
        Ok(())
    }

    /// The trace as CSV, the columns of [`columns`]: `t,f_ref_long,f_ref_lat,f_long,f_lat`, the
    /// 12 states, the 4 inputs, `iterations,qp_iterations,solve_us,status,fallback,supervisor,
    /// fault` (an empty field where a count does not apply or no fault was injected); on the
    /// emulator plant then [`PLANT_COLUMNS`].
    pub fn write_csv<W: Write>(&self, w: W) -> csv::Result<()> {
        let plant = self.has_plant();
        let mut extra = vec![FAULT_COLUMN];
        let six = self.dof == Dof::Six;
        if plant {
            extra.extend(PLANT_COLUMNS);
            if six {
                extra.extend(PLANT_SIX_COLUMNS);
            }
        }
        let mut out = TraceWriter::new(w, self.dof, &extra)?;
        for r in &self.rows {
            out.step(&StepFields {
                t: r.t,
                f_ref: r.f_ref,
                f: r.f,
                x: &r.x,
                u: &r.u,
                report: &r.report,
                solve_us: r.solve_us,
                rung: r.rung,
                supervisor: r.state,
            })?;
            out.field(|s| {
                if let Some(f) = r.fault {
                    s.push_str(FAULT_KINDS[f]);
                }
            })?;
            if plant {
                let p = r.plant.unwrap_or(crate::PlantSample {
                    legs: [f64::NAN; 6],
                    f: mca_model::Output::repeat(f64::NAN),
                    hits: 0,
                });
                for v in p.legs {
                    out.number(v)?;
                }
                out.number(p.f[0])?;
                out.number(p.f[1])?;
                out.field(|s| {
                    let _ = write!(s, "{}", p.hits);
                })?;
                if six {
                    out.number(p.f[2])?;
                    out.number(p.f[3])?;
                }
            }
            out.end_row()?;
        }
        out.flush()?;
        Ok(())
    }

    /// The supervisor's transitions as CSV: `t,from,to,cause`.
    pub fn write_events_csv<W: Write>(&self, w: W) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(["t", "from", "to", "cause"])?;
        for e in &self.events {
            out.write_record([
                format!("{:.4}", e.t),
                e.from.as_str().to_owned(),
                e.to.as_str().to_owned(),
                e.cause.as_str().to_owned(),
            ])?;
        }
        out.flush()?;
        Ok(())
    }
}
