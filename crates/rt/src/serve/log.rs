//! The logging side: a lock-free ring from the loop to a thread that writes `trace.csv`,
//! `sends.csv` and `events.csv`, prints the events and the live status line, and keeps the
//! series the summary is made of. A full ring drops records (counted), never blocks the loop.

use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mca_cueing::supervisor::SupervisorState;
use mca_cueing::trace::{Column, StepFields, TraceWriter};
use mca_cueing::StepReport;
use mca_hexapod::Hexapod;
use mca_model::Constraints;

use super::records::{EventRow, Record, TickRow};
use super::ServeError;
use crate::clock::percentile;
use crate::packet::moog::{fault, state, Word};

/// The logging thread's result.
pub(super) struct LogResult {
    pub(super) lateness: Vec<f64>,
    pub(super) send_lateness: Vec<f64>,
    pub(super) solve: Vec<f64>,
    pub(super) latency: Vec<f64>,
    pub(super) engaged: u64,
    /// The finite errors of the engaged ticks, per channel.
    pub(super) err: [Vec<f64>; 2],
    pub(super) max_violation: f64,
    pub(super) max_leg: f64,
    pub(super) max_stroke: f64,
    pub(super) transitions: u64,
    pub(super) error: Option<ServeError>,
}

pub(super) struct Files {
    pub(super) trace: std::io::BufWriter<std::fs::File>,
    pub(super) sends: std::io::BufWriter<std::fs::File>,
    pub(super) events: std::io::BufWriter<std::fs::File>,
}

/// What the console is fed from the logging side.
pub(super) struct UiFeed {
    pub(super) hub: std::sync::Arc<crate::ui::Hub>,
    pub(super) framer: crate::ui::frame::Framer,
    /// A frame at most this often, s (of the ticks' time).
    pub(super) every: f64,
}

impl UiFeed {
    /// The frame of tick `t` (the perception models step on every tick), published where one
    /// is due, with the events since the last one.
    fn tick(&mut self, t: &TickRow, state: &mut UiState) {
        let mut f = self.framer.frame(
            0,
            &crate::ui::frame::TickView {
                t: t.t,
                r: &t.f_given,
                f: &t.f,
                x: &t.x,
            },
        );
        state.lateness.push(t.lateness_us);
        if t.supervisor
            .is_some_and(|s| matches!(s, SupervisorState::Engaging | SupervisorState::Engaged))
        {
            state.rungs[t.rung.index()] += 1;
        }
        if t.t < state.next {
            return;
        }
        state.next = t.t + self.every;
        let mut late = std::mem::take(&mut state.lateness);
        late.sort_by(f64::total_cmp);
        let p99 = percentile(&late, 99.0);
        late.clear();
        state.lateness = late;
        f.sup = t
            .supervisor
            .unwrap_or(SupervisorState::Idle)
            .as_str()
            .into();
        f.rung = t.rung.as_str().into();
        f.status = t.status.as_str().into();
        f.link = Some(t.link.as_str().into());
        f.platform = Some(state::name(t.platform).into());
        f.solve_us = t.solve_us;
        f.counters = Some(crate::ui::frame::Counters {
            misses: t.misses,
            gaps: t.gaps,
            invalid: t.invalid,
            rungs: state.rungs,
            lateness_p99_us: p99,
        });
        f.events = std::mem::take(&mut state.events);
        self.hub.publish(&f);
    }
}

/// The console's running figures between frames.
#[derive(Default)]
struct UiState {
    next: f64,
    lateness: Vec<f64>,
    rungs: [u64; mca_cueing::supervisor::Rung::ALL.len()],
    events: Vec<crate::ui::frame::EventLine>,
}

pub(super) fn create(path: PathBuf) -> Result<std::io::BufWriter<std::fs::File>, ServeError> {
    std::fs::File::create(&path)
        .map(std::io::BufWriter::new)
        .map_err(|err| ServeError::Output { path, err })
}

#[allow(clippy::too_many_arguments)]
pub(super) fn logger(
    mut rx: rtrb::Consumer<Record>,
    mut files: Files,
    done: &AtomicBool,
    cons: Constraints,
    hex: Hexapod,
    leg_limits: bool,
    status_every: Duration,
    verbose: bool,
    mut ui: Option<UiFeed>,
) -> LogResult {
    let mut ui_state = UiState::default();
    let tty = verbose && std::io::stderr().is_terminal();
    let mut r = LogResult::new();
    let mut write_err: Option<std::io::Error> = None;
    let mut note = |e: std::io::Result<()>| {
        if let (Err(e), None) = (e, write_err.as_ref()) {
            write_err = Some(e);
        }
    };
    let mut trace = match TraceWriter::new(&mut files.trace, cons.dof, &SERVE_COLUMNS) {
        Ok(t) => Some(t),
        Err(e) => {
            note(Err(e.into()));
            None
        }
    };
    note(writeln!(
        files.sends,
        "t,lateness_us,word,x,y,z,roll,pitch,yaw,leg1,leg2,leg3,leg4,leg5,leg6,clamped,latency_us"
    ));
    note(writeln!(files.events, "t,what,from,to,cause,value"));
    let mut last_status = Instant::now();
    let mut window: Vec<f64> = Vec::new();
    let mut last: Option<TickRow> = None;
    let mut ticks_in_window = 0u32;
    loop {
        let finished = done.load(Ordering::Acquire);
        let mut got = false;
        while let Ok(rec) = rx.pop() {
            got = true;
            match rec {
                Record::Tick(t) => {
                    r.lateness.push(t.lateness_us);
                    r.solve.push(t.solve_us);
                    window.push(t.solve_us);
                    ticks_in_window += 1;
                    if t.supervisor == Some(SupervisorState::Engaged) {
                        r.engaged += 1;
                        for i in 0..2 {
                            if t.f[i].is_finite() && t.f_ref[i].is_finite() {
                                r.err[i].push(t.f[i] - t.f_ref[i]);
                            }
                        }
                    }
                    let (v, _) = cons.max_state_violation(&t.x);
                    let legs = hex.state_leg_excess(&t.x);
                    let counted = if leg_limits { v.max(legs) } else { v };
                    if v.is_nan() || legs.is_nan() && leg_limits || counted > r.max_violation {
                        r.max_violation = if v.is_nan() || legs.is_nan() {
                            f64::NAN
                        } else {
                            counted
                        };
                    }
                    if legs.is_nan() || legs > r.max_leg {
                        r.max_leg = legs;
                    }
                    if let Some(w) = trace.as_mut() {
                        note(write_tick(w, &t).map_err(Into::into));
                    }
                    if let Some(u) = ui.as_mut() {
                        u.tick(&t, &mut ui_state);
                    }
                    last = Some(t);
                }
                Record::Send(s) => {
                    r.send_lateness.push(s.lateness_us);
                    if s.latency_us.is_finite() {
                        r.latency.push(s.latency_us * 1e-3);
                    }
                    let use_ = s
                        .legs
                        .iter()
                        .map(|l| hex.stroke_use(*l))
                        .fold(0.0, f64::max);
                    if s.word == Word::NewPosition {
                        r.max_stroke = r.max_stroke.max(use_);
                    }
                    let q = s.dofs.q;
                    let l = s.legs;
                    note(writeln!(
                        files.sends,
                        "{:.4},{:.1},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.1}",
                        s.t, s.lateness_us, s.word.as_str(), q[0], q[1], q[2], q[3], q[4], q[5],
                        l[0], l[1], l[2], l[3], l[4], l[5], u8::from(s.clamped), s.latency_us
                    ));
                }
                Record::Event(e) => {
                    if e.what == "supervisor" {
                        r.transitions += 1;
                    }
                    let value = if e.what == "platform" && e.addr.is_none() {
                        fault::names(e.value)
                    } else {
                        e.value.to_string()
                    };
                    let cause = match e.addr {
                        Some(a) => format!("{} ({a})", e.cause),
                        None => e.cause.to_owned(),
                    };
                    note(writeln!(
                        files.events,
                        "{:.4},{},{},{},{},{}",
                        e.t, e.what, e.from, e.to, cause, value
                    ));
                    note(files.events.flush());
                    if ui.is_some() && ui_state.events.len() < 256 {
                        ui_state.events.push(crate::ui::frame::EventLine {
                            t: e.t,
                            what: e.what.into(),
                            from: e.from.into(),
                            to: e.to.into(),
                            cause: cause.clone(),
                        });
                    }
                    if verbose {
                        let clear = if tty { "\r\x1b[2K" } else { "" };
                        let extra = if e.what == "platform" {
                            format!(" [{value}]")
                        } else {
                            String::new()
                        };
                        eprintln!(
                            "{clear}{:9.3} s  {:<10} {} -> {} ({cause}){extra}",
                            e.t, e.what, e.from, e.to
                        );
                    }
                }
            }
        }
        if tty && last_status.elapsed() >= status_every {
            if let Some(t) = &last {
                let secs = last_status.elapsed().as_secs_f64();
                window.sort_by(f64::total_cmp);
                eprint!(
                    "\r\x1b[2K{} | link {} | platform {} | {:.1} Hz | solve p50 {:.2} ms p99 {:.2} ms | misses {} | fallbacks {} | input gaps {} | invalid {}",
                    t.supervisor.unwrap_or(SupervisorState::Idle).as_str(),
                    t.link.as_str(),
                    state::name(t.platform),
                    f64::from(ticks_in_window) / secs,
                    percentile(&window, 50.0) * 1e-3,
                    percentile(&window, 99.0) * 1e-3,
                    t.misses,
                    t.fallbacks,
                    t.gaps,
                    t.invalid,
                );
            }
            window.clear();
            ticks_in_window = 0;
            last_status = Instant::now();
        }
        if finished && !got {
            break;
        }
        if !got {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    if tty {
        eprintln!();
    }
    if let Some(mut w) = trace {
        note(w.flush());
    }
    for f in [&mut files.sends, &mut files.events] {
        note(f.flush());
    }
    if let Some(err) = write_err {
        r.error = Some(ServeError::Output {
            path: PathBuf::from("the output folder"),
            err,
        });
    }
    r
}

/// The real-time side of the ring.
pub(super) struct Log {
    pub(super) tx: rtrb::Producer<Record>,
    pub(super) dropped: u64,
    pub(super) t0: Instant,
}

impl Log {
    pub(super) fn push(&mut self, r: Record) {
        if self.tx.push(r).is_err() {
            self.dropped += 1;
        }
    }

    pub(super) fn event(
        &mut self,
        now: Instant,
        what: &'static str,
        from: &'static str,
        to: &'static str,
        cause: &'static str,
        value: u32,
    ) {
        self.event_at(now, what, from, to, cause, value, None);
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn event_at(
        &mut self,
        now: Instant,
        what: &'static str,
        from: &'static str,
        to: &'static str,
        cause: &'static str,
        value: u32,
        addr: Option<SocketAddr>,
    ) {
        let t = now.saturating_duration_since(self.t0).as_secs_f64();
        self.push(Record::Event(EventRow {
            t,
            what,
            from,
            to,
            cause,
            value,
            addr,
        }));
    }
}

impl LogResult {
    fn new() -> Self {
        Self {
            lateness: Vec::new(),
            send_lateness: Vec::new(),
            solve: Vec::new(),
            latency: Vec::new(),
            engaged: 0,
            err: [Vec::new(), Vec::new()],
            max_violation: 0.0,
            max_leg: 0.0,
            max_stroke: 0.0,
            transitions: 0,
            error: None,
        }
    }

    /// The result of a logging thread that failed (`why`).
    pub(super) fn failed(why: &str) -> Self {
        let mut r = Self::new();
        r.error = Some(ServeError::Output {
            path: PathBuf::from("the output folder"),
            err: std::io::Error::other(why.to_owned()),
        });
        r
    }
}

/// `trace.csv`'s columns after the step's ([`mca_cueing::trace::step_columns`]).
pub const SERVE_COLUMNS: [Column; 13] = [
    ("lateness_us", "us", "how late the tick woke"),
    (
        "sample_t",
        "s",
        "the reference sample's simulation time (empty where none)",
    ),
    (
        "new",
        "-",
        "1 where a new sample arrived since the last tick",
    ),
    (
        "fresh",
        "-",
        "1 where the input was fresh, as the supervisor was told",
    ),
    (
        "f_guarded_long",
        "m/s^2",
        "the reference after the input guard, longitudinal",
    ),
    (
        "f_guarded_lat",
        "m/s^2",
        "the reference after the input guard, lateral",
    ),
    ("link", "-", "the platform link's state"),
    (
        "platform",
        "-",
        "the platform's last reported machine state",
    ),
    ("faults", "-", "its latched faults (bits)"),
    ("gaps", "-", "input packets lost so far"),
    ("misses", "-", "deadline misses so far"),
    ("fallbacks", "-", "steps on a fallback rung so far"),
    ("invalid", "-", "invalid packets so far, both sockets"),
];

fn write_tick<W: Write>(w: &mut TraceWriter<W>, t: &TickRow) -> csv::Result<()> {
    let report = StepReport {
        iterations: t.iterations,
        qp_iterations: t.qp_iterations,
        ..StepReport::simple(t.status, false)
    };
    w.step(&StepFields {
        t: t.t,
        f_ref: t.f_given,
        f: t.f,
        x: &t.x,
        u: &t.u,
        report: &report,
        solve_us: t.solve_us,
        rung: t.rung,
        supervisor: t.supervisor.unwrap_or(SupervisorState::Idle),
    })?;
    let (lateness, sample_t) = (t.lateness_us, t.sample_t);
    w.field(|s| {
        let _ = write!(s, "{lateness:.1}");
    })?;
    w.field(|s| {
        if sample_t.is_finite() {
            let _ = write!(s, "{sample_t:.4}");
        }
    })?;
    for b in [t.new, t.fresh] {
        w.field(|s| s.push(if b { '1' } else { '0' }))?;
    }
    w.number(t.f_ref[0])?;
    w.number(t.f_ref[1])?;
    w.field(|s| s.push_str(t.link.as_str()))?;
    w.field(|s| s.push_str(state::name(t.platform)))?;
    for v in [
        u64::from(t.faults),
        t.gaps,
        t.misses,
        t.fallbacks,
        t.invalid,
    ] {
        w.field(|s| {
            let _ = write!(s, "{v}");
        })?;
    }
    w.end_row()
}
