//! What the console's page is sent: the run's description once ([`Info`]), then a frame a
//! sample ([`Frame`]), made of a tick's values by a [`Framer`] (the live loop's logging side and
//! `mca view`'s trace reader make them the same way).

use mca_hexapod::Hexapod;
use mca_model::{Dof, Output, State};
use mca_scenarios::{Canal, Otolith, PerceptionConfig};
use serde::Serialize;

/// The page's channels: name, unit as sent, unit as shown, factor from one to the other.
pub const CHANNELS: [(&str, &str, &str, f64); 4] = [
    ("specific force, longitudinal", "m/s^2", "m/s²", 1.0),
    ("specific force, lateral", "m/s^2", "m/s²", 1.0),
    ("specific force, vertical - g", "m/s^2", "m/s²", 1.0),
    ("yaw rate", "rad/s", "deg/s", 57.295_779_513_082_32),
];

/// The hexapod as the page draws it.
#[derive(Clone, Debug, Serialize)]
pub struct HexapodInfo {
    /// Base joints in the base frame, m.
    pub base: [[f64; 3]; 6],
    /// Platform joints at neutral in the base frame, m.
    pub top: [[f64; 3]; 6],
    /// The shortest and longest leg, m.
    pub leg_min: f64,
    /// See `leg_min`.
    pub leg_max: f64,
    /// The driver's head above the base at neutral, m.
    pub head_z: f64,
}

/// The limits the page draws, in the state's units (m, rad).
#[derive(Clone, Debug, Serialize)]
pub struct LimitsInfo {
    /// The circle of the surge-sway displacement, m.
    pub displacement_radius: f64,
    /// Heave, m.
    pub s_vert: [f64; 2],
    /// Pitch angle (`theta_long`), rad.
    pub theta_long: [f64; 2],
    /// Roll angle (`theta_lat`), rad.
    pub theta_lat: [f64; 2],
    /// Yaw angle, rad.
    pub psi: [f64; 2],
}

/// One run the page shows.
#[derive(Clone, Debug, Serialize)]
pub struct RunInfo {
    /// Its name (the folder, or `live`).
    pub name: String,
    /// 4 or 6.
    pub dof: usize,
    /// The step, s.
    pub ts: f64,
    /// The hexapod.
    pub hexapod: HexapodInfo,
    /// The limits.
    pub limits: LimitsInfo,
}

/// What the page is told when it connects.
#[derive(Clone, Debug, Serialize)]
pub struct Info {
    /// `live` (serve) or `recording` (`mca view`).
    pub mode: &'static str,
    /// The runs (one live; one or two recorded).
    pub runs: Vec<RunInfo>,
    /// The channels: name, unit as sent, unit as shown, factor.
    pub channels: Vec<(&'static str, &'static str, &'static str, f64)>,
    /// The operator's requests the console sends (empty in a recording).
    pub controls: Vec<&'static str>,
    /// The header a control carries its token in.
    pub token_header: &'static str,
}

impl RunInfo {
    /// The run of a configuration.
    pub fn new(
        name: &str,
        dof: Dof,
        ts: f64,
        hex: &Hexapod,
        limits: &mca_model::config::Limits,
    ) -> Self {
        let v = |p: nalgebra::Vector3<f64>| [p.x, p.y, p.z];
        let neutral = hex.neutral_pose();
        let r = neutral.rotation();
        let b = |x: mca_model::config::Bound| [x.min, x.max];
        Self {
            name: name.to_owned(),
            dof: usize::from(dof.number()),
            ts,
            hexapod: HexapodInfo {
                base: hex.base.map(v),
                top: hex.platform.map(|a| v(neutral.position + r * a)),
                leg_min: hex.leg_min,
                leg_max: hex.leg_max,
                head_z: hex.neutral_height + hex.head.z,
            },
            limits: LimitsInfo {
                displacement_radius: limits.displacement_radius,
                s_vert: b(limits.s_vert),
                theta_long: b(limits.theta_long),
                theta_lat: b(limits.theta_lat),
                psi: b(limits.psi),
            },
        }
    }
}

/// An event as the page lists it.
#[derive(Clone, Debug, Serialize)]
pub struct EventLine {
    /// Since the run's start, s.
    pub t: f64,
    /// `supervisor`, `link`, `platform`, `operator`, `serve`, ...
    pub what: String,
    /// From.
    pub from: String,
    /// To.
    pub to: String,
    /// Why (with the source's address where there is one).
    pub cause: String,
}

/// The loop's counters, where the run has them (serve).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Counters {
    /// Deadline misses so far.
    pub misses: u64,
    /// Input packets lost so far.
    pub gaps: u64,
    /// Invalid packets so far.
    pub invalid: u64,
    /// Engaged steps per rung of the fallback chain so far (primary, best iterate, table,
    /// previous plan, brake).
    pub rungs: [u64; mca_cueing::supervisor::Rung::ALL.len()],
    /// The ticks' lateness over the last second, 99th percentile, us.
    pub lateness_p99_us: f64,
}

/// One sample of a run.
#[derive(Clone, Debug, Serialize)]
pub struct Frame {
    /// Which run (0 or 1).
    pub run: usize,
    /// Since the run's start, s.
    pub t: f64,
    /// The reference as given, per channel (`CHANNELS`' units as sent).
    pub r: [f64; 4],
    /// The platform's specific force and yaw rate.
    pub f: [f64; 4],
    /// The reference through the perception model (otoliths, canals).
    pub rp: [f64; 4],
    /// The platform's, through the same model.
    pub fp: [f64; 4],
    /// The head's displacement from neutral (m) and the platform's roll, pitch, yaw (rad).
    pub pose: [f64; 6],
    /// The platform's joints in the base frame, m.
    pub top: [[f64; 3]; 6],
    /// Each leg's stroke use, signed (-1 and 1: its end-stops).
    pub legs: [f64; 6],
    /// The supervisor's state.
    pub sup: String,
    /// The rung of the fallback chain sent.
    pub rung: String,
    /// The controller's status.
    pub status: String,
    /// The link's state (serve).
    pub link: Option<String>,
    /// The platform's reported state (serve).
    pub platform: Option<String>,
    /// The supervised step's time, us.
    pub solve_us: f64,
    /// The counters (serve).
    pub counters: Option<Counters>,
    /// The events since the last frame.
    pub events: Vec<EventLine>,
}

/// A tick's values, as a frame is made of them.
#[derive(Clone, Copy, Debug)]
pub struct TickView<'a> {
    /// Since the run's start, s.
    pub t: f64,
    /// The reference as given.
    pub r: &'a Output,
    /// The platform's output.
    pub f: &'a Output,
    /// The state.
    pub x: &'a State,
}

/// Makes frames of ticks, stepping the perception model on every tick (also on those no
/// frame is sent of).
#[derive(Clone, Debug)]
pub struct Framer {
    hex: Hexapod,
    dof: Dof,
    otolith: [[Otolith; 3]; 2],
    canal: [Option<Canal>; 2],
}

impl Framer {
    /// A framer of a run's hexapod, degrees of freedom and perception model (its otolith on
    /// the specific forces and its canals on the yaw rate; without `enabled`, the same models
    /// all the same: the page's "perceived" is always through them).
    pub fn new(hex: &Hexapod, dof: Dof, perception: &PerceptionConfig, ts: f64) -> Self {
        let mut p = perception.clone();
        p.scale = 1.0;
        let canal = || Canal::new(p.canal_tau_a_s, p.canal_tau_l_s, ts);
        Self {
            hex: hex.clone(),
            dof,
            otolith: std::array::from_fn(|_| std::array::from_fn(|_| Otolith::new(&p, ts))),
            canal: [canal(), canal()],
        }
    }

    /// The frame of `v` (the status fields empty: the caller sets them).
    pub fn frame(&mut self, run: usize, v: &TickView) -> Frame {
        let mut rp = [f64::NAN; 4];
        let mut fp = [f64::NAN; 4];
        for (k, (src, out)) in [(v.r, &mut rp), (v.f, &mut fp)].into_iter().enumerate() {
            for i in 0..self.dof.ny() {
                let u = src[i];
                // a non-finite sample leaves the filter's state as it was
                if !u.is_finite() {
                    continue;
                }
                out[i] = if i < 3 {
                    self.otolith[k][i].step(u)
                } else {
                    match self.canal[k].as_mut() {
                        Some(c) => c.step(u),
                        None => u,
                    }
                };
            }
        }
        let four = |o: &Output| std::array::from_fn(|i| if i < o.len() { o[i] } else { f64::NAN });
        let x = v.x;
        let pose = self.hex.mca_pose(x);
        let rot = pose.rotation();
        let top = self.hex.platform.map(|a| {
            let p = pose.position + rot * a;
            [p.x, p.y, p.z]
        });
        let legs = self.hex.legs(&pose);
        let half = 0.5 * (self.hex.leg_max - self.hex.leg_min);
        Frame {
            run,
            t: v.t,
            r: four(v.r),
            f: four(v.f),
            rp,
            fp,
            pose: Hexapod::mca_dofs(x),
            top,
            legs: legs.map(|l| (l - self.hex.neutral_leg) / half),
            sup: String::new(),
            rung: String::new(),
            status: String::new(),
            link: None,
            platform: None,
            solve_us: f64::NAN,
            counters: None,
            events: Vec::new(),
        }
    }
}
