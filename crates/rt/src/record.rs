//! MCAP recordings of a run (`--record FILE.mcap` of `mca run`, `mca serve`, `mca emulator`),
//! written with the `mcap` crate when the run ends, from what it wrote: `trace.csv` (or the
//! emulator's `executed.csv`) and `events.csv`. JSON messages, each channel with a JSON schema;
//! the platform's pose, transform and drawing in Foxglove's well-known schemas, so that
//! Foxglove's 3-D panel shows the hexapod moving; PlotJuggler opens the same file.
//!
//! Channels (`docs/recordings.md`): `/trace` (every column of the trace, one message a row:
//! the same information as the CSV), `/reference` and `/felt` (the cues as given and through the
//! perception model), `/platform/pose` (`foxglove.PoseInFrame`), `/tf`
//! (`foxglove.FrameTransform`, `base` to `platform`), `/platform/scene` (`foxglove.SceneUpdate`:
//! the legs and both joint rings), `/legs` (lengths and stroke use), `/supervisor` (state, rung,
//! solver), `/events` (`foxglove.Log`).

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mca_hexapod::{Hexapod, Pose};
use mca_model::{Dof, Output, State, STATE_NAMES};
use mca_scenarios::PerceptionConfig;
use serde_json::{json, Value};

use crate::motion::pose_of;
use crate::packet::Dofs;
use crate::ui::frame::{EventLine, Frame, Framer, TickView};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file of the run could not be read.
    #[error("cannot read {path}: {err}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        err: String,
    },
    /// A row of it is not what its header says.
    #[error("{path}, line {line}: {err}")]
    Row {
        /// The file.
        path: PathBuf,
        /// Its line (1: the header).
        line: u64,
        /// Why.
        err: String,
    },
    /// The recording could not be written.
    #[error("cannot write {path}: {err}")]
    Write {
        /// The recording.
        path: PathBuf,
        /// Why.
        err: String,
    },
}

/// What a recording is made with.
#[derive(Clone, Copy, Debug)]
pub struct RecordSetup<'a> {
    /// The hexapod (the pose's legs and drawing).
    pub hexapod: &'a Hexapod,
    /// The perception model of `/felt`.
    pub perception: &'a PerceptionConfig,
    /// The run's step, s.
    pub ts: f64,
}

/// What was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    /// Messages, all channels.
    pub messages: u64,
    /// Rows of the trace.
    pub rows: u64,
    /// The file's size, bytes.
    pub bytes: u64,
}

/// The reference's columns of a trace, in the output's order.
const REFERENCE: [&str; 4] = ["f_ref_long", "f_ref_lat", "f_ref_vert", "yaw_rate_ref"];
/// The platform's output's columns.
const FELT: [&str; 4] = ["f_long", "f_lat", "f_vert", "yaw_rate"];

fn object_schema(title: &str) -> Vec<u8> {
    json!({ "title": title, "type": "object" })
        .to_string()
        .into_bytes()
}

fn stamp(t: f64) -> Value {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn vec3(v: &nalgebra::Vector3<f64>) -> Value {
    json!({ "x": v.x, "y": v.y, "z": v.z })
}

fn quat(p: &Pose) -> Value {
    let q = nalgebra::UnitQuaternion::from_euler_angles(p.roll, p.pitch, p.yaw);
    json!({ "x": q.i, "y": q.j, "z": q.k, "w": q.w })
}

/// A value of a CSV field: a number where it reads as one, null where empty, else the text.
fn field(s: &str) -> Value {
    if s.is_empty() {
        return Value::Null;
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => json!(v),
        // JSON has no NaN or infinity: kept as the CSV's text
        _ => Value::String(s.to_owned()),
    }
}

struct Out {
    w: mcap::Writer<BufWriter<std::fs::File>>,
    path: PathBuf,
    channels: BTreeMap<&'static str, u16>,
    seq: u32,
    messages: u64,
}

impl Out {
    fn err(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            err: e.to_string(),
        }
    }

    fn channel(&mut self, topic: &'static str, schema: &str) -> Result<(), RecordError> {
        let id = self
            .w
            .add_schema(schema, "jsonschema", &object_schema(schema))
            .map_err(|e| self.err(e))?;
        let c = self
            .w
            .add_channel(id, topic, "json", &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        self.channels.insert(topic, c);
        Ok(())
    }

    fn put(&mut self, topic: &'static str, t: f64, v: &Value) -> Result<(), RecordError> {
        self.put_raw(topic, t, &v.to_string())
    }

    fn put_raw(&mut self, topic: &'static str, t: f64, data: &str) -> Result<(), RecordError> {
        let Some(&channel_id) = self.channels.get(topic) else {
            return Ok(());
        };
        let ns = (t.max(0.0) * 1e9).round() as u64;
        self.seq = self.seq.wrapping_add(1);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.seq,
                    log_time: ns,
                    publish_time: ns,
                },
                data.as_bytes(),
            )
            .map_err(|e| self.err(e))?;
        self.messages += 1;
        Ok(())
    }
}

fn read_csv(path: &Path) -> Result<(csv::StringRecord, Vec<csv::StringRecord>), RecordError> {
    let rd = |err: String| RecordError::Read {
        path: path.to_path_buf(),
        err,
    };
    let mut r = csv::Reader::from_path(path).map_err(|e| rd(e.to_string()))?;
    let header = r.headers().map_err(|e| rd(e.to_string()))?.clone();
    let mut rows = Vec::new();
    for (i, row) in r.records().enumerate() {
        rows.push(row.map_err(|e| RecordError::Row {
            path: path.to_path_buf(),
            line: i as u64 + 2,
            err: e.to_string(),
        })?);
    }
    Ok((header, rows))
}

/// The platform's drawing: the legs (coloured by stroke use) and both joint rings.
fn scene(hex: &Hexapod, pose: &Pose, t: f64) -> Value {
    let r = pose.rotation();
    let top: Vec<_> = hex.platform.iter().map(|a| pose.position + r * a).collect();
    let point = |p: &nalgebra::Vector3<f64>| vec3(p);
    let legs = hex.legs(pose);
    let mut lines = Vec::new();
    for i in 0..6 {
        let u = hex.stroke_use(legs[i]).min(1.0);
        lines.push(json!({
            "type": 0, "pose": { "position": {"x":0,"y":0,"z":0}, "orientation": {"x":0,"y":0,"z":0,"w":1} },
            "thickness": 0.04, "scale_invariant": false,
            "points": [point(&hex.base[i]), point(&top[i])],
            "color": { "r": u, "g": 1.0 - u, "b": 0.2, "a": 1.0 }, "colors": [], "indices": []
        }));
    }
    for (ring, color) in [
        (hex.base.to_vec(), json!({"r":0.5,"g":0.55,"b":0.6,"a":1.0})),
        (top, json!({"r":0.35,"g":0.65,"b":1.0,"a":1.0})),
    ] {
        lines.push(json!({
            "type": 1, "pose": { "position": {"x":0,"y":0,"z":0}, "orientation": {"x":0,"y":0,"z":0,"w":1} },
            "thickness": 0.03, "scale_invariant": false,
            "points": ring.iter().map(point).collect::<Vec<_>>(),
            "color": color, "colors": [], "indices": []
        }));
    }
    json!({ "deletions": [], "entities": [{
        "timestamp": stamp(t), "frame_id": "base", "id": "hexapod",
        "lifetime": {"sec":0,"nsec":0}, "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": lines,
        "triangles": [], "texts": [], "models": []
    }]})
}

fn pose_messages(out: &mut Out, hex: &Hexapod, pose: &Pose, t: f64) -> Result<(), RecordError> {
    out.put(
        "/platform/pose",
        t,
        &json!({ "timestamp": stamp(t), "frame_id": "base",
                 "pose": { "position": vec3(&pose.position), "orientation": quat(pose) } }),
    )?;
    out.put(
        "/tf",
        t,
        &json!({ "timestamp": stamp(t), "parent_frame_id": "base", "child_frame_id": "platform",
                 "translation": vec3(&pose.position), "rotation": quat(pose) }),
    )?;
    out.put("/platform/scene", t, &scene(hex, pose, t))?;
    let legs = hex.legs(pose);
    out.put(
        "/legs",
        t,
        &json!({ "t": t, "length_m": legs, "stroke_use": legs.map(|l| hex.stroke_use(l)) }),
    )
}

/// A run's rows as the recordings and `mca view` read them: `trace.csv` (`mca run`, `mca
/// serve`) or, where there is none, the emulator's `executed.csv`; and its events.
struct RunRows {
    emulator: bool,
    header: csv::StringRecord,
    rows: Vec<csv::StringRecord>,
    dof: Dof,
    t: Option<usize>,
    state: Vec<Option<usize>>,
    reference: [Option<usize>; 4],
    felt: [Option<usize>; 4],
    pose: [Option<usize>; 6],
    events: Vec<EventLine>,
}

/// One row's values: the state (the emulator's: of its executed pose), the reference and the
/// platform's output (NaN where the run has none), the emulator's pose.
struct Tick {
    t: f64,
    x: State,
    r: Output,
    f: Output,
    dofs: Option<Dofs>,
}

/// A number of a row's column: NaN where the column is missing or its text no number.
fn number(row: &csv::StringRecord, i: Option<usize>) -> f64 {
    i.and_then(|i| row.get(i))
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(f64::NAN)
}

impl RunRows {
    fn read(dir: &Path) -> Result<Self, RecordError> {
        let trace = dir.join("trace.csv");
        let executed = dir.join("executed.csv");
        let emulator = !trace.exists() && executed.exists();
        let (header, rows) = read_csv(if emulator { &executed } else { &trace })?;
        let col = |name: &str| header.iter().position(|h| h == name);
        let dof = if col("f_ref_vert").is_some() {
            Dof::Six
        } else {
            Dof::Four
        };
        let mut events = Vec::new();
        let ev_path = dir.join("events.csv");
        if ev_path.exists() {
            let (eh, erows) = read_csv(&ev_path)?;
            let ecol = |name: &str| eh.iter().position(|h| h == name);
            let get = |r: &csv::StringRecord, name: &str| {
                ecol(name).and_then(|i| r.get(i)).unwrap_or("").to_owned()
            };
            for r in &erows {
                let mut cause = get(r, "cause");
                // the emulator's events carry its latched faults in a column of their own
                let faults = get(r, "faults");
                if !faults.is_empty() && faults != "none" {
                    cause = format!("{cause} [faults {faults}]");
                }
                events.push(EventLine {
                    t: number(r, Some(0)).max(0.0),
                    what: if emulator {
                        "platform".to_owned()
                    } else {
                        get(r, "what")
                    },
                    from: get(r, "from"),
                    to: get(r, "to"),
                    cause,
                });
            }
        }
        Ok(Self {
            emulator,
            dof,
            t: col("t"),
            state: STATE_NAMES.iter().map(|n| col(n)).collect(),
            reference: REFERENCE.map(&col),
            felt: FELT.map(&col),
            pose: ["x", "y", "z", "roll", "pitch", "yaw"].map(&col),
            header,
            rows,
            events,
        })
    }

    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// A column's text of a row (empty where the run has no such column).
    fn text<'r>(&self, row: &'r csv::StringRecord, name: &str) -> &'r str {
        self.col(name).and_then(|i| row.get(i)).unwrap_or("")
    }

    fn tick(&self, row: &csv::StringRecord) -> Tick {
        let t = number(row, self.t);
        let t = if t.is_finite() { t } else { 0.0 };
        let mut x = State::zeros();
        let mut r = Output::from_element(f64::NAN);
        let mut f = Output::from_element(f64::NAN);
        if self.emulator {
            let q = self
                .pose
                .map(|c| number(row, c))
                .map(|v| if v.is_finite() { v } else { 0.0 });
            // the state of that pose: the head's displacement and the angles (the inverse of
            // `Hexapod::mca_dofs`)
            use mca_model::ix;
            x[ix::S_LONG] = q[0];
            x[ix::S_LAT] = q[1];
            x[ix::S_VERT] = q[2];
            x[ix::THETA_LAT] = -q[3];
            x[ix::THETA_LONG] = -q[4];
            x[ix::PSI] = q[5];
            return Tick {
                t,
                x,
                r,
                f,
                dofs: Some(Dofs { q }),
            };
        }
        for (i, c) in self.state.iter().enumerate() {
            let v = number(row, *c);
            x[i] = if v.is_finite() { v } else { 0.0 };
        }
        for i in 0..self.dof.ny() {
            r[i] = number(row, self.reference[i]);
            f[i] = number(row, self.felt[i]);
        }
        Tick {
            t,
            x,
            r,
            f,
            dofs: None,
        }
    }
}

/// Writes the recording of the run in `dir` (`trace.csv`, or an emulator's `executed.csv`,
/// and `events.csv` where there is one) to `path`.
pub fn record(dir: &Path, path: &Path, setup: &RecordSetup) -> Result<Recorded, RecordError> {
    let run = RunRows::read(dir)?;
    let file = std::fs::File::create(path).map_err(|e| RecordError::Write {
        path: path.to_path_buf(),
        err: e.to_string(),
    })?;
    let w = mcap::Writer::new(BufWriter::new(file)).map_err(|e| RecordError::Write {
        path: path.to_path_buf(),
        err: e.to_string(),
    })?;
    let mut out = Out {
        w,
        path: path.to_path_buf(),
        channels: BTreeMap::new(),
        seq: 0,
        messages: 0,
    };
    let emulator = run.emulator;
    out.channel(
        "/trace",
        if emulator {
            "mca.Executed"
        } else {
            "mca.TraceRow"
        },
    )?;
    if !emulator {
        out.channel("/reference", "mca.Reference")?;
        out.channel("/felt", "mca.Felt")?;
        out.channel("/supervisor", "mca.Supervisor")?;
    }
    out.channel("/platform/pose", "foxglove.PoseInFrame")?;
    out.channel("/tf", "foxglove.FrameTransform")?;
    out.channel("/platform/scene", "foxglove.SceneUpdate")?;
    out.channel("/legs", "mca.Legs")?;
    out.channel("/events", "foxglove.Log")?;
    let dof = run.dof;
    let mut framer = Framer::new(setup.hexapod, dof, setup.perception, setup.ts);
    let text = |row: &csv::StringRecord, name: &str| match run.col(name) {
        Some(_) => field(run.text(row, name)),
        None => Value::Null,
    };
    for row in &run.rows {
        let tick = run.tick(row);
        let t = tick.t;
        // the columns in the CSV's order (a JSON map would sort them)
        let mut m = String::from("{");
        for (i, (name, v)) in run.header.iter().zip(row.iter()).enumerate() {
            if i > 0 {
                m.push(',');
            }
            m.push_str(&Value::String(name.to_owned()).to_string());
            m.push(':');
            m.push_str(&field(v).to_string());
        }
        m.push('}');
        out.put_raw("/trace", t, &m)?;
        if let Some(d) = &tick.dofs {
            pose_messages(&mut out, setup.hexapod, &pose_of(setup.hexapod, d), t)?;
            continue;
        }
        let fr = framer.frame(
            0,
            &TickView {
                t,
                r: &tick.r,
                f: &tick.f,
                x: &tick.x,
            },
        );
        let n = dof.ny();
        let four = |a: &[f64; 4]| a[..n].to_vec();
        out.put(
            "/reference",
            t,
            &json!({ "t": t, "given": four(&fr.r), "perceived": four(&fr.rp) }),
        )?;
        out.put(
            "/felt",
            t,
            &json!({ "t": t, "given": four(&fr.f), "perceived": four(&fr.fp),
                     "error": (0..n).map(|i| fr.f[i] - fr.r[i]).collect::<Vec<_>>() }),
        )?;
        out.put(
            "/supervisor",
            t,
            &json!({ "t": t, "state": text(row, "supervisor"), "rung": text(row, "fallback"),
                     "status": text(row, "status"), "iterations": text(row, "iterations"),
                     "qp_iterations": text(row, "qp_iterations"), "solve_us": text(row, "solve_us"),
                     "link": text(row, "link"), "platform": text(row, "platform") }),
        )?;
        pose_messages(&mut out, setup.hexapod, &setup.hexapod.mca_pose(&tick.x), t)?;
    }
    for e in &run.events {
        let message = format!("{} {} -> {} ({})", e.what, e.from, e.to, e.cause);
        let fault = [&e.from, &e.to, &e.cause]
            .iter()
            .any(|v| v.contains("fault") || v.contains("refused"));
        out.put(
            "/events",
            e.t,
            &json!({ "timestamp": stamp(e.t), "level": if fault { 3 } else { 2 },
                     "message": message, "name": "mca", "file": "events.csv", "line": 0 }),
        )?;
    }
    out.w.finish().map_err(|e| out.err(e))?;
    drop(out.w);
    let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    Ok(Recorded {
        messages: out.messages,
        rows: run.rows.len() as u64,
        bytes,
    })
}

/// The frames `mca view` plays of the run in `dir` (`trace.csv`, or an emulator's
/// `executed.csv`, and `events.csv`), one every `every` seconds of the run's time, each
/// event in the frame at or after it; `run` is the run's index on the page.
pub fn frames_of_dir(
    dir: &Path,
    run: usize,
    every: f64,
    setup: &RecordSetup,
) -> Result<(Dof, Vec<Frame>), RecordError> {
    let rows = RunRows::read(dir)?;
    let text = |row: &csv::StringRecord, name: &str| rows.text(row, name).to_owned();
    let mut framer = Framer::new(setup.hexapod, rows.dof, setup.perception, setup.ts);
    let mut events = rows.events.iter().cloned().peekable();
    let mut frames = Vec::new();
    let mut next = f64::NEG_INFINITY;
    for row in &rows.rows {
        let tick = rows.tick(row);
        let t = tick.t;
        // the perception models step on every row, a frame is kept every `every`
        let mut fr = framer.frame(
            run,
            &TickView {
                t,
                r: &tick.r,
                f: &tick.f,
                x: &tick.x,
            },
        );
        if t < next {
            continue;
        }
        next = t + every;
        if rows.emulator {
            fr.sup = text(row, "state");
            fr.platform = Some(text(row, "state"));
        } else {
            fr.sup = text(row, "supervisor");
            fr.rung = text(row, "fallback");
            fr.status = text(row, "status");
            fr.solve_us = number(row, rows.col("solve_us"));
            if rows.col("link").is_some() {
                fr.link = Some(text(row, "link"));
                fr.platform = Some(text(row, "platform"));
            }
        }
        while let Some(e) = events.next_if(|e| e.t <= t) {
            fr.events.push(e);
        }
        frames.push(fr);
    }
    if let Some(last) = frames.last_mut() {
        last.events.extend(events);
    }
    Ok((rows.dof, frames))
}
