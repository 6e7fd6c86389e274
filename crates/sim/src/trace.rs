//! The recorded run and its CSV forms.

use std::io::Write;

use mca_cueing::supervisor::Transition;
use mca_model::{INPUT_NAMES, NU, NX, STATE_NAMES};

use crate::faults::FAULT_KINDS;
use crate::Row;

/// A recorded closed-loop run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Step, s.
    pub ts: f64,
    /// One row per step.
    pub rows: Vec<Row>,
    /// The supervisor's state changes, in order.
    pub events: Vec<Transition>,
}

impl Trace {
    /// The trace as CSV: `t,f_ref_long,f_ref_lat,f_long,f_lat`, the 12 states, the 4 inputs,
    /// `iterations,qp_iterations,solve_us,status,fallback,supervisor,fault` (an empty field where
    /// a count does not apply or no fault was injected). `fallback` is the rung of the chain that
    /// was sent (`primary` for the controller's own command).
    pub fn write_csv<W: Write>(&self, w: W) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        let mut header = vec!["t", "f_ref_long", "f_ref_lat", "f_long", "f_lat"];
        header.extend(STATE_NAMES);
        header.extend(INPUT_NAMES);
        header.extend([
            "iterations",
            "qp_iterations",
            "solve_us",
            "status",
            "fallback",
            "supervisor",
            "fault",
        ]);
        out.write_record(&header)?;
        let mut rec: Vec<String> = Vec::with_capacity(header.len());
        let opt = |v: Option<u32>| v.map(|v| v.to_string()).unwrap_or_default();
        for r in &self.rows {
            rec.clear();
            rec.push(format!("{:.4}", r.t));
            for v in [r.f_ref[0], r.f_ref[1], r.f[0], r.f[1]] {
                rec.push(format!("{v:.9e}"));
            }
            for i in 0..NX {
                rec.push(format!("{:.9e}", r.x[i]));
            }
            for i in 0..NU {
                rec.push(format!("{:.9e}", r.u[i]));
            }
            rec.push(opt(r.report.iterations));
            rec.push(opt(r.report.qp_iterations));
            rec.push(format!("{:.2}", r.solve_us));
            rec.push(r.report.status.as_str().to_owned());
            rec.push(r.rung.as_str().to_owned());
            rec.push(r.state.as_str().to_owned());
            rec.push(
                r.fault
                    .map(|f| FAULT_KINDS[f].to_owned())
                    .unwrap_or_default(),
            );
            out.write_record(&rec)?;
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
