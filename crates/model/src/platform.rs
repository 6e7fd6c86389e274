//! The platform model of docs/problem.md section 1: layout, exact discretisation, specific force.
//!
//! Six chains `q' = r, r' = a, a' = (u - a) / tau`: surge and pitch, sway and roll (the paper's
//! four degrees of freedom, the first 12 states and 4 inputs), then heave and yaw (states 12 to
//! 17, inputs 4 and 5). A 4-DoF configuration ([`Dof::Four`]) holds heave and yaw at neutral:
//! their input bounds are `[0, 0]` and nothing commands them.

use nalgebra::{SMatrix, SVector};

use crate::config::{Bound, BrakingConfig, CostConfig, Limits, ModelConfig};

/// Number of states (all six degrees of freedom).
pub const NX: usize = 18;
/// Number of inputs.
pub const NU: usize = 6;
/// Number of outputs: the head's specific force in three components and its yaw rate.
pub const NY: usize = 4;
/// States of the paper's four degrees of freedom (the first ones of [`ix`]).
pub const NX4: usize = 12;
/// Inputs of the paper's four degrees of freedom (the first ones of [`iu`]).
pub const NU4: usize = 4;

/// A platform state in the public layout of [`ix`].
pub type State = SVector<f64, NX>;
/// Commanded accelerations in the layout of [`iu`].
pub type Input = SVector<f64, NU>;
/// What the driver feels: `[f_long, f_lat, f_vert - g, omega_yaw]` (m/s^2 and rad/s; the
/// vertical component measured from gravity, so that it is 0 at rest).
pub type Output = SVector<f64, NY>;

/// Output indices.
pub mod iy {
    /// Longitudinal specific force, m/s^2.
    pub const F_LONG: usize = 0;
    /// Lateral specific force, m/s^2.
    pub const F_LAT: usize = 1;
    /// Vertical specific force minus `g`, m/s^2.
    pub const F_VERT: usize = 2;
    /// Yaw rate, rad/s.
    pub const OMEGA_YAW: usize = 3;
}

/// Output names in layout order.
pub const OUTPUT_NAMES: [&str; NY] = ["f_long", "f_lat", "f_vert", "omega_yaw"];
/// Output units in layout order (SI).
pub const OUTPUT_UNITS: [&str; NY] = ["m/s^2", "m/s^2", "m/s^2", "rad/s"];

/// The reference of the paper's two channels (`f_vert` and `omega_yaw` zero).
#[inline]
pub fn planar(f_long: f64, f_lat: f64) -> Output {
    Output::new(f_long, f_lat, 0.0, 0.0)
}

/// The command of the paper's four inputs (heave and yaw zero).
#[inline]
pub fn planar_input(long_tran: f64, long_rot: f64, lat_tran: f64, lat_rot: f64) -> Input {
    Input::from_column_slice(&[long_tran, long_rot, lat_tran, lat_rot, 0.0, 0.0])
}

/// The degrees of freedom a configuration cues.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Dof {
    /// The paper's four: surge with pitch, sway with roll; heave and yaw at neutral.
    #[default]
    Four,
    /// All six: heave and yaw as well.
    Six,
}

impl Dof {
    /// From the configuration's number (4 or 6).
    pub fn from_number(n: u8) -> Option<Self> {
        match n {
            4 => Some(Self::Four),
            6 => Some(Self::Six),
            _ => None,
        }
    }

    /// 4 or 6.
    pub fn number(self) -> u8 {
        match self {
            Self::Four => 4,
            Self::Six => 6,
        }
    }

    /// The states a controller of these degrees of freedom plans (a prefix of [`ix`]).
    pub fn nx(self) -> usize {
        match self {
            Self::Four => NX4,
            Self::Six => NX,
        }
    }

    /// The inputs it commands (a prefix of [`iu`]).
    pub fn nu(self) -> usize {
        match self {
            Self::Four => NU4,
            Self::Six => NU,
        }
    }

    /// The outputs it tracks (a prefix of [`iy`]).
    pub fn ny(self) -> usize {
        match self {
            Self::Four => 2,
            Self::Six => NY,
        }
    }
}

/// State indices (the project's public layout for files and interfaces).
pub mod ix {
    /// Pitch tilt rate, rad/s.
    pub const OMEGA_LONG: usize = 0;
    /// Pitch tilt angle, rad.
    pub const THETA_LONG: usize = 1;
    /// Surge velocity, m/s.
    pub const V_LONG: usize = 2;
    /// Surge displacement, m.
    pub const S_LONG: usize = 3;
    /// Roll tilt rate, rad/s.
    pub const OMEGA_LAT: usize = 4;
    /// Roll tilt angle, rad.
    pub const THETA_LAT: usize = 5;
    /// Sway velocity, m/s.
    pub const V_LAT: usize = 6;
    /// Sway displacement, m.
    pub const S_LAT: usize = 7;
    /// Surge acceleration, m/s^2.
    pub const A_LONG_TRAN: usize = 8;
    /// Pitch angular acceleration, rad/s^2.
    pub const A_LONG_ROT: usize = 9;
    /// Sway acceleration, m/s^2.
    pub const A_LAT_TRAN: usize = 10;
    /// Roll angular acceleration, rad/s^2.
    pub const A_LAT_ROT: usize = 11;
    /// Heave displacement, m (up positive).
    pub const S_VERT: usize = 12;
    /// Heave velocity, m/s.
    pub const V_VERT: usize = 13;
    /// Heave acceleration, m/s^2.
    pub const A_VERT_TRAN: usize = 14;
    /// Yaw angle, rad (ISO 8855: positive turning left).
    pub const PSI: usize = 15;
    /// Yaw rate, rad/s.
    pub const OMEGA_YAW: usize = 16;
    /// Yaw angular acceleration, rad/s^2.
    pub const A_YAW_ROT: usize = 17;
}

/// Input indices.
pub mod iu {
    /// Commanded surge acceleration, m/s^2.
    pub const LONG_TRAN: usize = 0;
    /// Commanded pitch angular acceleration, rad/s^2.
    pub const LONG_ROT: usize = 1;
    /// Commanded sway acceleration, m/s^2.
    pub const LAT_TRAN: usize = 2;
    /// Commanded roll angular acceleration, rad/s^2.
    pub const LAT_ROT: usize = 3;
    /// Commanded heave acceleration, m/s^2.
    pub const VERT_TRAN: usize = 4;
    /// Commanded yaw angular acceleration, rad/s^2.
    pub const YAW_ROT: usize = 5;
}

/// State names in layout order (column names of traces).
pub const STATE_NAMES: [&str; NX] = [
    "omega_long",
    "theta_long",
    "v_long",
    "s_long",
    "omega_lat",
    "theta_lat",
    "v_lat",
    "s_lat",
    "a_long_tran",
    "a_long_rot",
    "a_lat_tran",
    "a_lat_rot",
    "s_vert",
    "v_vert",
    "a_vert_tran",
    "psi",
    "omega_yaw",
    "a_yaw_rot",
];

/// State units in layout order (SI).
pub const STATE_UNITS: [&str; NX] = [
    "rad/s", "rad", "m/s", "m", "rad/s", "rad", "m/s", "m", "m/s^2", "rad/s^2", "m/s^2", "rad/s^2",
    "m", "m/s", "m/s^2", "rad", "rad/s", "rad/s^2",
];

/// Input units in layout order (SI).
pub const INPUT_UNITS: [&str; NU] = ["m/s^2", "rad/s^2", "m/s^2", "rad/s^2", "m/s^2", "rad/s^2"];

/// Input names in layout order.
pub const INPUT_NAMES: [&str; NU] = [
    "a_cmd_long_tran",
    "a_cmd_long_rot",
    "a_cmd_lat_tran",
    "a_cmd_lat_rot",
    "a_cmd_vert_tran",
    "a_cmd_yaw_rot",
];

/// The indices of one motion channel (a translation and a tilt).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channel {
    /// Tilt rate.
    pub omega: usize,
    /// Tilt angle.
    pub theta: usize,
    /// Translational velocity.
    pub v: usize,
    /// Displacement.
    pub s: usize,
    /// Translational acceleration (state).
    pub a_tran: usize,
    /// Angular acceleration (state).
    pub a_rot: usize,
    /// Commanded translational acceleration (input).
    pub u_tran: usize,
    /// Commanded angular acceleration (input).
    pub u_rot: usize,
}

/// The longitudinal channel (surge and pitch).
pub const LONG: Channel = Channel {
    omega: ix::OMEGA_LONG,
    theta: ix::THETA_LONG,
    v: ix::V_LONG,
    s: ix::S_LONG,
    a_tran: ix::A_LONG_TRAN,
    a_rot: ix::A_LONG_ROT,
    u_tran: iu::LONG_TRAN,
    u_rot: iu::LONG_ROT,
};

/// The lateral channel (sway and roll).
pub const LAT: Channel = Channel {
    omega: ix::OMEGA_LAT,
    theta: ix::THETA_LAT,
    v: ix::V_LAT,
    s: ix::S_LAT,
    a_tran: ix::A_LAT_TRAN,
    a_rot: ix::A_LAT_ROT,
    u_tran: iu::LAT_TRAN,
    u_rot: iu::LAT_ROT,
};

/// Both tilt-and-translation channels.
pub const CHANNELS: [Channel; 2] = [LONG, LAT];

/// The indices of one chain `q' = r, r' = a, a' = (u - a) / tau`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Chain {
    /// Position (displacement or angle).
    pub q: usize,
    /// Rate.
    pub r: usize,
    /// Acceleration (state).
    pub a: usize,
    /// Commanded acceleration (input).
    pub u: usize,
}

/// The heave chain.
pub const HEAVE: Chain = Chain {
    q: ix::S_VERT,
    r: ix::V_VERT,
    a: ix::A_VERT_TRAN,
    u: iu::VERT_TRAN,
};

/// The yaw chain.
pub const YAW: Chain = Chain {
    q: ix::PSI,
    r: ix::OMEGA_YAW,
    a: ix::A_YAW_ROT,
    u: iu::YAW_ROT,
};

/// All six chains: pitch, surge, roll, sway, heave, yaw.
pub const CHAINS: [Chain; 6] = [
    Chain {
        q: ix::THETA_LONG,
        r: ix::OMEGA_LONG,
        a: ix::A_LONG_ROT,
        u: iu::LONG_ROT,
    },
    Chain {
        q: ix::S_LONG,
        r: ix::V_LONG,
        a: ix::A_LONG_TRAN,
        u: iu::LONG_TRAN,
    },
    Chain {
        q: ix::THETA_LAT,
        r: ix::OMEGA_LAT,
        a: ix::A_LAT_ROT,
        u: iu::LAT_ROT,
    },
    Chain {
        q: ix::S_LAT,
        r: ix::V_LAT,
        a: ix::A_LAT_TRAN,
        u: iu::LAT_TRAN,
    },
    HEAVE,
    YAW,
];

/// Coefficients of one exactly discretised chain `q' = r, r' = a, a' = (u - a)/tau` over `h`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainCoefficients {
    /// `e = exp(-h/tau)`: `a+ = e a + (1-e) u`.
    pub a_a: f64,
    /// `1 - e`.
    pub a_u: f64,
    /// `tau (1-e)`: coefficient of `a` in `r+`.
    pub r_a: f64,
    /// `h - tau (1-e)`: coefficient of `u` in `r+`.
    pub r_u: f64,
    /// `tau h - tau^2 (1-e)`: coefficient of `a` in `q+`.
    pub q_a: f64,
    /// `h^2/2 - tau h + tau^2 (1-e)`: coefficient of `u` in `q+`.
    pub q_u: f64,
    /// `h`: coefficient of `r` in `q+`.
    pub q_r: f64,
}

impl ChainCoefficients {
    /// The closed form of docs/problem.md section 1 (with `1 - e` by `expm1` for accuracy).
    pub fn new(h: f64, tau: f64) -> Self {
        let one_minus_e = -(-h / tau).exp_m1();
        Self {
            a_a: 1.0 - one_minus_e,
            a_u: one_minus_e,
            r_a: tau * one_minus_e,
            r_u: h - tau * one_minus_e,
            q_a: tau * h - tau * tau * one_minus_e,
            q_u: h * h / 2.0 - tau * h + tau * tau * one_minus_e,
            q_r: h,
        }
    }

    /// One step of the chain from `[q, r, a]` under the command `u`.
    pub fn advance(&self, [q, r, a]: [f64; 3], u: f64) -> [f64; 3] {
        [
            q + self.q_r * r + self.q_a * a + self.q_u * u,
            r + self.r_a * a + self.r_u * u,
            self.a_a * a + self.a_u * u,
        ]
    }
}

/// The platform model: exact zero-order-hold discretisation and the specific-force output.
#[derive(Clone, Debug, PartialEq)]
pub struct PlatformModel {
    /// Step, s.
    pub ts: f64,
    /// Acceleration lag, s.
    pub tau: f64,
    /// Gravity, m/s^2.
    pub g: f64,
    /// Discrete state matrix.
    pub ad: SMatrix<f64, NX, NX>,
    /// Discrete input matrix.
    pub bd: SMatrix<f64, NX, NU>,
    /// The degrees of freedom cued (the output's form depends on it).
    pub dof: Dof,
}

impl PlatformModel {
    /// The model of a configuration.
    pub fn new(cfg: &ModelConfig) -> Self {
        let mut m = Self::with_step(
            cfg.platform.ts_s,
            cfg.platform.lag_tau_s,
            cfg.platform.gravity_mps2,
        );
        m.dof = cfg.dof();
        m
    }

    /// The 4-DoF model for a step `ts`, lag `tau` and gravity `g` (all six chains advance;
    /// [`Self::with_dof`] chooses the output's form).
    pub fn with_step(ts: f64, tau: f64, g: f64) -> Self {
        let c = ChainCoefficients::new(ts, tau);
        let mut ad = SMatrix::<f64, NX, NX>::identity();
        let mut bd = SMatrix::<f64, NX, NU>::zeros();
        for Chain { q, r, a, u } in CHAINS {
            ad[(a, a)] = c.a_a;
            bd[(a, u)] = c.a_u;
            ad[(r, a)] = c.r_a;
            bd[(r, u)] = c.r_u;
            ad[(q, r)] = c.q_r;
            ad[(q, a)] = c.q_a;
            bd[(q, u)] = c.q_u;
        }
        Self {
            ts,
            tau,
            g,
            ad,
            bd,
            dof: Dof::Four,
        }
    }

    /// The same model cueing `dof`.
    pub fn with_dof(mut self, dof: Dof) -> Self {
        self.dof = dof;
        self
    }

    /// The continuous-time matrices `(A, B)` of `x' = A x + B u`.
    pub fn continuous(&self) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        for Chain { q, r, a: acc, u } in CHAINS {
            a[(q, r)] = 1.0;
            a[(r, acc)] = 1.0;
            a[(acc, acc)] = -1.0 / self.tau;
            b[(acc, u)] = 1.0 / self.tau;
        }
        (a, b)
    }

    /// One step of the plant: `Ad x + Bd u`.
    pub fn step(&self, x: &State, u: &Input) -> State {
        self.ad * x + self.bd * u
    }

    /// What the driver feels ([`Output`]), m/s^2 and rad/s. In 4-DoF the paper's
    /// `f_long = a_long_tran + g sin(theta_long)`,
    /// `f_lat = a_lat_tran - g cos(theta_long) sin(theta_lat)`; in 6-DoF the translational
    /// acceleration is turned into the yawed head frame,
    /// `f_long = cos(psi) a_long_tran + sin(psi) a_lat_tran + g sin(theta_long)`,
    /// `f_lat = -sin(psi) a_long_tran + cos(psi) a_lat_tran - g cos(theta_long) sin(theta_lat)`.
    /// Both: `f_vert - g = a_vert_tran + g (cos(theta_long) cos(theta_lat) - 1)` and the yaw
    /// rate `omega_yaw`. Left out (docs/problem.md section 7): the tilts' rotation of the
    /// translational acceleration and the head's offset from the rotation centre.
    pub fn output(&self, x: &State) -> Output {
        self.output_at(x, &self.angles(x))
    }

    /// Jacobian `dy/dx` of [`Self::output`].
    pub fn output_jacobian(&self, x: &State) -> SMatrix<f64, NY, NX> {
        self.jacobian_at(x, &self.angles(x))
    }

    /// [`Self::output`] and [`Self::output_jacobian`], their sines and cosines taken once (the
    /// NMPC's stages need both).
    #[inline]
    pub fn output_and_jacobian(&self, x: &State) -> (Output, SMatrix<f64, NY, NX>) {
        let a = self.angles(x);
        (self.output_at(x, &a), self.jacobian_at(x, &a))
    }

    /// The sines and cosines the output reads (the yaw's `(0, 1)` in 4-DoF, where it is left out).
    fn angles(&self, x: &State) -> Angles {
        let (tl, ta) = (x[ix::THETA_LONG], x[ix::THETA_LAT]);
        Angles {
            tl: tl.sin_cos(),
            ta: ta.sin_cos(),
            psi: match self.dof {
                Dof::Four => (0.0, 1.0),
                Dof::Six => x[ix::PSI].sin_cos(),
            },
        }
    }

    fn output_at(&self, x: &State, a: &Angles) -> Output {
        let ((stl, ctl), (sta, cta), (sp, cp)) = (a.tl, a.ta, a.psi);
        let (al, aa) = (x[ix::A_LONG_TRAN], x[ix::A_LAT_TRAN]);
        let (f_long, f_lat) = match self.dof {
            Dof::Four => (al + self.g * stl, aa - self.g * ctl * sta),
            Dof::Six => (
                cp * al + sp * aa + self.g * stl,
                -sp * al + cp * aa - self.g * ctl * sta,
            ),
        };
        Output::new(
            f_long,
            f_lat,
            x[ix::A_VERT_TRAN] + self.g * (ctl * cta - 1.0),
            x[ix::OMEGA_YAW],
        )
    }

    fn jacobian_at(&self, x: &State, a: &Angles) -> SMatrix<f64, NY, NX> {
        let ((stl, ctl), (sta, cta), (sp, cp)) = (a.tl, a.ta, a.psi);
        let mut c = SMatrix::<f64, NY, NX>::zeros();
        match self.dof {
            Dof::Four => {
                c[(0, ix::A_LONG_TRAN)] = 1.0;
                c[(1, ix::A_LAT_TRAN)] = 1.0;
            }
            Dof::Six => {
                let (al, aa) = (x[ix::A_LONG_TRAN], x[ix::A_LAT_TRAN]);
                c[(0, ix::A_LONG_TRAN)] = cp;
                c[(0, ix::A_LAT_TRAN)] = sp;
                c[(0, ix::PSI)] = -sp * al + cp * aa;
                c[(1, ix::A_LONG_TRAN)] = -sp;
                c[(1, ix::A_LAT_TRAN)] = cp;
                c[(1, ix::PSI)] = -cp * al - sp * aa;
            }
        }
        c[(0, ix::THETA_LONG)] = self.g * ctl;
        c[(1, ix::THETA_LONG)] = self.g * stl * sta;
        c[(1, ix::THETA_LAT)] = -self.g * ctl * cta;
        c[(2, ix::A_VERT_TRAN)] = 1.0;
        c[(2, ix::THETA_LONG)] = -self.g * stl * cta;
        c[(2, ix::THETA_LAT)] = -self.g * ctl * sta;
        c[(3, ix::OMEGA_YAW)] = 1.0;
        c
    }
}

/// The sines and cosines of the tilts and the yaw, `(sin, cos)`.
struct Angles {
    tl: (f64, f64),
    ta: (f64, f64),
    psi: (f64, f64),
}

/// The adaptive washout weight `W(z) = w1 + w2 (z/w5) + w3 (z/w5)^2 + w4 (z/w5)^4` and its
/// least-squares residual `rho(z) = sqrt(W(|z|)) z` (continuously differentiable).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WashoutWeight {
    /// `w1..w4`.
    pub w: [f64; 4],
    /// `w5` expressed in the SI unit of the state (m, or rad/s for a tilt rate).
    pub scale: f64,
}

impl WashoutWeight {
    /// The weight of the coefficients `w1..w5`, `w5` in the unit that `to_si` converts to SI.
    fn of(w: [f64; 5], to_si: f64) -> Self {
        Self {
            w: [w[0], w[1], w[2], w[3]],
            scale: w[4] * to_si,
        }
    }

    /// The displacement weight of a cost configuration (`z` in m).
    pub fn displacement(c: &CostConfig) -> Self {
        Self::of(c.washout_s, 1.0)
    }

    /// The tilt-rate weight (`w5` given in deg/s, applied to `|omega|` in rad/s).
    pub fn tilt_rate(c: &CostConfig) -> Self {
        Self::of(c.washout_omega, std::f64::consts::PI / 180.0)
    }

    /// The heave displacement weight (`z` in m).
    pub fn heave(c: &CostConfig) -> Self {
        Self::of(c.washout_s_vert, 1.0)
    }

    /// The yaw angle weight (`w5` given in deg, applied to `|psi|` in rad).
    pub fn yaw(c: &CostConfig) -> Self {
        Self::of(c.washout_psi, std::f64::consts::PI / 180.0)
    }

    /// `W(|z|)`.
    pub fn weight(&self, z: f64) -> f64 {
        let t = z.abs() / self.scale;
        let t2 = t * t;
        self.w[0] + self.w[1] * t + self.w[2] * t2 + self.w[3] * t2 * t2
    }

    /// `dW/d|z|` at `|z|`.
    pub fn weight_derivative(&self, z: f64) -> f64 {
        let t = z.abs() / self.scale;
        (self.w[1] + 2.0 * self.w[2] * t + 4.0 * self.w[3] * t * t * t) / self.scale
    }

    /// `d^2 W / d|z|^2` at `|z|`.
    pub fn weight_second_derivative(&self, z: f64) -> f64 {
        let t = z.abs() / self.scale;
        (2.0 * self.w[2] + 12.0 * self.w[3] * t * t) / (self.scale * self.scale)
    }

    /// The washout term `phi(z) = W(|z|) z^2` with its first and second derivatives.
    ///
    /// With `t = |z|`: `phi' = (W'(t) t + 2 W(t)) z`, `phi'' = W''(t) t^2 + 4 W'(t) t + 2 W(t)`,
    /// which is never negative for nonnegative coefficients: the term is convex.
    #[inline]
    pub fn term(&self, z: f64) -> (f64, f64, f64) {
        let t = z.abs();
        let (w, d1, d2) = (
            self.weight(z),
            self.weight_derivative(z),
            self.weight_second_derivative(z),
        );
        (
            w * z * z,
            (d1 * t + 2.0 * w) * z,
            d2 * t * t + 4.0 * d1 * t + 2.0 * w,
        )
    }

    /// The residual `rho(z) = sqrt(W(|z|)) z` and its derivative `d rho / dz`.
    ///
    /// `d rho/dz = sqrt(W) + z sign(z) W'(|z|) / (2 sqrt W) = sqrt(W) + |z| W' / (2 sqrt W)`.
    pub fn residual(&self, z: f64) -> (f64, f64) {
        let w = self.weight(z).max(f64::MIN_POSITIVE);
        let sw = w.sqrt();
        (
            sw * z,
            sw + z.abs() * self.weight_derivative(z) / (2.0 * sw),
        )
    }
}

/// Fang's braking quantities of a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Braking {
    /// Braking surge displacement, m.
    pub s_long: f64,
    /// Braking sway displacement, m.
    pub s_lat: f64,
    /// Braking pitch tilt, rad.
    pub theta_long: f64,
    /// Braking roll tilt, rad.
    pub theta_lat: f64,
    /// Braking heave displacement, m.
    pub s_vert: f64,
    /// Braking yaw angle, rad.
    pub psi: f64,
}

/// Coefficients of the braking quantities as linear functions of the state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrakingCoefficients {
    /// `c_v T_brk_p`: coefficient of `v` in `s_br`.
    pub s_v: f64,
    /// `0.5 c_u T_brk_p^2`: coefficient of `a_tran` in `s_br`.
    pub s_a: f64,
    /// `c_w T_brk_theta`: coefficient of `omega` in `theta_br`.
    pub theta_omega: f64,
    /// `0.5 c_u T_brk_theta^2`: coefficient of `a_rot` in `theta_br`.
    pub theta_a: f64,
    /// `c_v T_brk_vert`: coefficient of `v_vert` in `s_vert_br`.
    pub vert_v: f64,
    /// `0.5 c_u T_brk_vert^2`: coefficient of `a_vert_tran` in `s_vert_br`.
    pub vert_a: f64,
    /// `c_w T_brk_yaw`: coefficient of `omega_yaw` in `psi_br`.
    pub yaw_omega: f64,
    /// `0.5 c_u T_brk_yaw^2`: coefficient of `a_yaw_rot` in `psi_br`.
    pub yaw_a: f64,
}

impl BrakingCoefficients {
    /// From the configuration.
    pub fn new(b: &BrakingConfig) -> Self {
        Self {
            s_v: b.c_v * b.t_brk_p_s,
            s_a: 0.5 * b.c_u * b.t_brk_p_s * b.t_brk_p_s,
            theta_omega: b.c_w * b.t_brk_theta_s,
            theta_a: 0.5 * b.c_u * b.t_brk_theta_s * b.t_brk_theta_s,
            vert_v: b.c_v * b.t_brk_vert_s,
            vert_a: 0.5 * b.c_u * b.t_brk_vert_s * b.t_brk_vert_s,
            yaw_omega: b.c_w * b.t_brk_yaw_s,
            yaw_a: 0.5 * b.c_u * b.t_brk_yaw_s * b.t_brk_yaw_s,
        }
    }

    /// `s_vert_br = s_vert + c_v T_brk_vert v_vert + 0.5 c_u T_brk_vert^2 a_vert_tran`.
    pub fn s_vert(&self, x: &State) -> f64 {
        x[ix::S_VERT] + self.vert_v * x[ix::V_VERT] + self.vert_a * x[ix::A_VERT_TRAN]
    }

    /// `psi_br = psi + c_w T_brk_yaw omega_yaw + 0.5 c_u T_brk_yaw^2 a_yaw_rot`.
    pub fn psi(&self, x: &State) -> f64 {
        x[ix::PSI] + self.yaw_omega * x[ix::OMEGA_YAW] + self.yaw_a * x[ix::A_YAW_ROT]
    }

    /// `s_br` of a channel.
    pub fn s(&self, x: &State, ch: Channel) -> f64 {
        x[ch.s] + self.s_v * x[ch.v] + self.s_a * x[ch.a_tran]
    }

    /// `theta_br` of a channel.
    pub fn theta(&self, x: &State, ch: Channel) -> f64 {
        x[ch.theta] + self.theta_omega * x[ch.omega] + self.theta_a * x[ch.a_rot]
    }

    /// All six braking quantities.
    pub fn eval(&self, x: &State) -> Braking {
        Braking {
            s_long: self.s(x, LONG),
            s_lat: self.s(x, LAT),
            theta_long: self.theta(x, LONG),
            theta_lat: self.theta(x, LAT),
            s_vert: self.s_vert(x),
            psi: self.psi(x),
        }
    }
}

/// A linear function of the state, `sum coef x[index]`, of at most three terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearForm {
    terms: [(usize, f64); 3],
    len: usize,
}

impl LinearForm {
    /// From `(state index, coefficient)` pairs (at most three, indices below [`NX`]; checked in
    /// debug builds: every form is written in [`Constraints::shape`]).
    #[inline]
    pub fn of(terms: &[(usize, f64)]) -> Self {
        debug_assert!(terms.len() <= 3 && terms.iter().all(|&(i, _)| i < NX));
        let mut t = [(0, 0.0); 3];
        let len = terms.len().min(3);
        t[..len].copy_from_slice(&terms[..len]);
        Self { terms: t, len }
    }

    /// Its terms.
    #[inline]
    pub fn terms(&self) -> &[(usize, f64)] {
        &self.terms[..self.len]
    }

    /// Its value at `x`.
    #[inline]
    pub fn eval(&self, x: &State) -> f64 {
        let mut v = 0.0;
        for &(i, c) in self.terms() {
            v += c * x[i];
        }
        v
    }
}

/// What a state constraint bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConstraintShape {
    /// `bound.min <= form(x) <= bound.max`.
    Interval {
        /// The bounded quantity.
        form: LinearForm,
        /// Its bounds.
        bound: Bound,
    },
    /// `|(long(x), lat(x))| <= radius`.
    Disc {
        /// The longitudinal coordinate.
        long: LinearForm,
        /// The lateral coordinate.
        lat: LinearForm,
        /// The radius, m.
        radius: f64,
    },
}

/// The state constraints of the spec's table, in a fixed order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateConstraint {
    /// Pitch tilt rate bound.
    OmegaLong,
    /// Roll tilt rate bound.
    OmegaLat,
    /// Pitch tilt bound.
    ThetaLong,
    /// Roll tilt bound.
    ThetaLat,
    /// Surge velocity bound.
    VLong,
    /// Sway velocity bound.
    VLat,
    /// Surge acceleration bound.
    ALongTran,
    /// Sway acceleration bound.
    ALatTran,
    /// Braking displacement circle.
    BrakingDisplacement,
    /// Braking pitch tilt bound.
    BrakingThetaLong,
    /// Braking roll tilt bound.
    BrakingThetaLat,
    /// Workspace circle.
    Displacement,
    /// Heave displacement bound.
    SVert,
    /// Heave velocity bound.
    VVert,
    /// Yaw angle bound.
    Psi,
    /// Yaw rate bound.
    OmegaYaw,
    /// Braking heave displacement bound.
    BrakingSVert,
    /// Braking yaw angle bound.
    BrakingPsi,
}

impl StateConstraint {
    /// The state constraints of heave and yaw.
    pub const HEAVE_YAW: [StateConstraint; 6] = [
        Self::SVert,
        Self::VVert,
        Self::Psi,
        Self::OmegaYaw,
        Self::BrakingSVert,
        Self::BrakingPsi,
    ];

    /// Every state constraint of all six degrees of freedom (the 4-DoF ones first, in the
    /// order of [`Self::ALL`]).
    pub const ALL_SIX: [StateConstraint; 18] = [
        Self::OmegaLong,
        Self::OmegaLat,
        Self::ThetaLong,
        Self::ThetaLat,
        Self::VLong,
        Self::VLat,
        Self::ALongTran,
        Self::ALatTran,
        Self::BrakingDisplacement,
        Self::BrakingThetaLong,
        Self::BrakingThetaLat,
        Self::Displacement,
        Self::SVert,
        Self::VVert,
        Self::Psi,
        Self::OmegaYaw,
        Self::BrakingSVert,
        Self::BrakingPsi,
    ];

    /// Every state constraint of the paper's four degrees of freedom.
    pub const ALL: [StateConstraint; 12] = [
        Self::OmegaLong,
        Self::OmegaLat,
        Self::ThetaLong,
        Self::ThetaLat,
        Self::VLong,
        Self::VLat,
        Self::ALongTran,
        Self::ALatTran,
        Self::BrakingDisplacement,
        Self::BrakingThetaLong,
        Self::BrakingThetaLat,
        Self::Displacement,
    ];

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Self::OmegaLong => "omega_long",
            Self::OmegaLat => "omega_lat",
            Self::ThetaLong => "theta_long",
            Self::ThetaLat => "theta_lat",
            Self::VLong => "v_long",
            Self::VLat => "v_lat",
            Self::ALongTran => "a_long_tran",
            Self::ALatTran => "a_lat_tran",
            Self::BrakingDisplacement => "braking_displacement",
            Self::BrakingThetaLong => "braking_theta_long",
            Self::BrakingThetaLat => "braking_theta_lat",
            Self::Displacement => "displacement",
            Self::SVert => "s_vert",
            Self::VVert => "v_vert",
            Self::Psi => "psi",
            Self::OmegaYaw => "omega_yaw",
            Self::BrakingSVert => "braking_s_vert",
            Self::BrakingPsi => "braking_psi",
        }
    }

    /// The SI unit its value and violation are in.
    pub fn unit(self) -> &'static str {
        match self {
            Self::OmegaLong | Self::OmegaLat | Self::OmegaYaw => "rad/s",
            Self::ThetaLong
            | Self::ThetaLat
            | Self::BrakingThetaLong
            | Self::BrakingThetaLat
            | Self::Psi
            | Self::BrakingPsi => "rad",
            Self::VLong | Self::VLat | Self::VVert => "m/s",
            Self::ALongTran | Self::ALatTran => "m/s^2",
            Self::BrakingDisplacement | Self::Displacement | Self::SVert | Self::BrakingSVert => {
                "m"
            }
        }
    }
}

/// Every hard limit of the platform with what is needed to evaluate it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constraints {
    /// The limits in SI units.
    pub limits: Limits,
    /// Braking coefficients.
    pub braking: BrakingCoefficients,
    /// The degrees of freedom cued: which state constraints apply ([`Self::all`]).
    pub dof: Dof,
}

impl Constraints {
    /// From the configuration.
    pub fn new(cfg: &ModelConfig) -> Self {
        Self {
            limits: cfg.limits(),
            braking: BrakingCoefficients::new(&cfg.braking),
            dof: cfg.dof(),
        }
    }

    /// The state constraints that apply: the paper's twelve in 4-DoF (heave and yaw are held
    /// at neutral by their inputs' bounds `[0, 0]`), all eighteen in 6-DoF.
    #[inline]
    pub fn all(&self) -> &'static [StateConstraint] {
        match self.dof {
            Dof::Four => &StateConstraint::ALL,
            Dof::Six => &StateConstraint::ALL_SIX,
        }
    }

    /// The value of one constraint's quantity (a circle gives its radius) and its violation, both
    /// in the constraint's unit.
    #[inline]
    pub fn eval(&self, c: StateConstraint, x: &State) -> (f64, f64) {
        match self.shape(c) {
            ConstraintShape::Interval { form, bound } => {
                let v = form.eval(x);
                (v, bound.violation(v))
            }
            ConstraintShape::Disc { long, lat, radius } => {
                let r = long.eval(x).hypot(lat.eval(x));
                (r, (r - radius).max(0.0))
            }
        }
    }

    /// The definition of one state constraint: what it bounds and by how much. The one place a
    /// limit is written; [`Self::eval`], the supervisor's checks and the NMPC's constraint rows
    /// all read it.
    #[inline]
    pub fn shape(&self, c: StateConstraint) -> ConstraintShape {
        let l = &self.limits;
        let b = &self.braking;
        let state = |i: usize, bound: Bound| ConstraintShape::Interval {
            form: LinearForm::of(&[(i, 1.0)]),
            bound,
        };
        let s_br = |ch: Channel| LinearForm::of(&[(ch.s, 1.0), (ch.v, b.s_v), (ch.a_tran, b.s_a)]);
        let theta_br = |ch: Channel, bound: Bound| ConstraintShape::Interval {
            form: LinearForm::of(&[
                (ch.theta, 1.0),
                (ch.omega, b.theta_omega),
                (ch.a_rot, b.theta_a),
            ]),
            bound,
        };
        match c {
            StateConstraint::OmegaLong => state(ix::OMEGA_LONG, l.omega_long),
            StateConstraint::OmegaLat => state(ix::OMEGA_LAT, l.omega_lat),
            StateConstraint::ThetaLong => state(ix::THETA_LONG, l.theta_long),
            StateConstraint::ThetaLat => state(ix::THETA_LAT, l.theta_lat),
            StateConstraint::VLong => state(ix::V_LONG, l.v_long),
            StateConstraint::VLat => state(ix::V_LAT, l.v_lat),
            StateConstraint::ALongTran => state(ix::A_LONG_TRAN, l.a_long_tran),
            StateConstraint::ALatTran => state(ix::A_LAT_TRAN, l.a_lat_tran),
            StateConstraint::BrakingDisplacement => ConstraintShape::Disc {
                long: s_br(LONG),
                lat: s_br(LAT),
                radius: l.braking_displacement_radius,
            },
            StateConstraint::BrakingThetaLong => theta_br(LONG, l.braking_theta_long),
            StateConstraint::BrakingThetaLat => theta_br(LAT, l.braking_theta_lat),
            StateConstraint::Displacement => ConstraintShape::Disc {
                long: LinearForm::of(&[(ix::S_LONG, 1.0)]),
                lat: LinearForm::of(&[(ix::S_LAT, 1.0)]),
                radius: l.displacement_radius,
            },
            StateConstraint::SVert => state(ix::S_VERT, l.s_vert),
            StateConstraint::VVert => state(ix::V_VERT, l.v_vert),
            StateConstraint::Psi => state(ix::PSI, l.psi),
            StateConstraint::OmegaYaw => state(ix::OMEGA_YAW, l.omega_yaw),
            StateConstraint::BrakingSVert => ConstraintShape::Interval {
                form: LinearForm::of(&[
                    (ix::S_VERT, 1.0),
                    (ix::V_VERT, b.vert_v),
                    (ix::A_VERT_TRAN, b.vert_a),
                ]),
                bound: l.braking_s_vert,
            },
            StateConstraint::BrakingPsi => ConstraintShape::Interval {
                form: LinearForm::of(&[
                    (ix::PSI, 1.0),
                    (ix::OMEGA_YAW, b.yaw_omega),
                    (ix::A_YAW_ROT, b.yaw_a),
                ]),
                bound: l.braking_psi,
            },
        }
    }

    /// How far `x` lies inside one constraint (its distance to the nearer end of a box, the
    /// radius left in a circle), in the constraint's unit; negative outside (minus the
    /// violation).
    pub fn margin(&self, c: StateConstraint, x: &State) -> f64 {
        let l = &self.limits;
        let (v, viol) = self.eval(c, x);
        if viol > 0.0 || v.is_nan() {
            return -viol;
        }
        let b = match c {
            StateConstraint::OmegaLong => l.omega_long,
            StateConstraint::OmegaLat => l.omega_lat,
            StateConstraint::ThetaLong => l.theta_long,
            StateConstraint::ThetaLat => l.theta_lat,
            StateConstraint::VLong => l.v_long,
            StateConstraint::VLat => l.v_lat,
            StateConstraint::ALongTran => l.a_long_tran,
            StateConstraint::ALatTran => l.a_lat_tran,
            StateConstraint::BrakingThetaLong => l.braking_theta_long,
            StateConstraint::BrakingThetaLat => l.braking_theta_lat,
            StateConstraint::SVert => l.s_vert,
            StateConstraint::VVert => l.v_vert,
            StateConstraint::Psi => l.psi,
            StateConstraint::OmegaYaw => l.omega_yaw,
            StateConstraint::BrakingSVert => l.braking_s_vert,
            StateConstraint::BrakingPsi => l.braking_psi,
            StateConstraint::BrakingDisplacement => return l.braking_displacement_radius - v,
            StateConstraint::Displacement => return l.displacement_radius - v,
        };
        (v - b.min).min(b.max - v)
    }

    /// The largest state-constraint violation and which constraint it is (each in its own unit).
    pub fn max_state_violation(&self, x: &State) -> (f64, StateConstraint) {
        let mut worst = (0.0, StateConstraint::OmegaLong);
        for &c in self.all() {
            let (_, v) = self.eval(c, x);
            if v > worst.0 || v.is_nan() {
                worst = (v, c);
            }
        }
        worst
    }

    /// The largest input-bound violation (m/s^2 or rad/s^2).
    pub fn max_input_violation(&self, u: &Input) -> f64 {
        let mut worst: f64 = 0.0;
        for (i, b) in self.limits.u.iter().enumerate() {
            let v = b.violation(u[i]);
            worst = if v.is_nan() { f64::NAN } else { worst.max(v) };
        }
        worst
    }

    /// `u` clamped into the input bounds; returns whether anything was clamped. A non-finite entry
    /// becomes 0 (inside every bound that contains 0, else the nearer end).
    pub fn clamp_input(&self, u: &mut Input) -> bool {
        let mut clamped = false;
        for (i, b) in self.limits.u.iter().enumerate() {
            let v = if u[i].is_finite() { u[i] } else { 0.0 };
            let c = b.clamp(v);
            if c != u[i] {
                clamped = true;
            }
            u[i] = c;
        }
        clamped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// The closed form equals the matrix exponential of the augmented system `[[A, B], [0, 0]] h`
    /// (Van Loan), to a few ulps of the entries' size: nalgebra's Pade approximation is accurate to
    /// about 1e-15 relative for this well-scaled matrix.
    #[test]
    fn closed_form_matches_matrix_exponential() {
        for (ts, tau) in [(0.01, 0.01), (0.25, 0.01), (0.01, 0.05), (0.1, 0.3)] {
            let m = PlatformModel::with_step(ts, tau, 9.81);
            let (a, b) = m.continuous();
            let mut aug = SMatrix::<f64, 24, 24>::zeros();
            aug.fixed_view_mut::<NX, NX>(0, 0).copy_from(&(a * ts));
            aug.fixed_view_mut::<NX, NU>(0, NX).copy_from(&(b * ts));
            let e = aug.exp();
            let ad = e.fixed_view::<NX, NX>(0, 0).into_owned();
            let bd = e.fixed_view::<NX, NU>(0, NX).into_owned();
            assert_relative_eq!(ad, m.ad, epsilon = 1e-13, max_relative = 1e-11);
            assert_relative_eq!(bd, m.bd, epsilon = 1e-13, max_relative = 1e-11);
        }
    }

    #[test]
    fn output_jacobian_matches_finite_differences() {
        for dof in [Dof::Four, Dof::Six] {
            output_jacobian_matches_finite_differences_in(dof);
        }
    }

    fn output_jacobian_matches_finite_differences_in(dof: Dof) {
        let m = PlatformModel::new(&ModelConfig::default()).with_dof(dof);
        let mut x = State::zeros();
        for (i, v) in x.iter_mut().enumerate() {
            *v = 0.1 * (i as f64 + 1.0).sin() + 0.05;
        }
        if dof == Dof::Four {
            // a 4-DoF state holds heave and yaw at neutral
            x.fixed_rows_mut::<6>(NX4).fill(0.0);
        }
        let j = m.output_jacobian(&x);
        // central differences: error O(h^2 |y'''|) ~ 1e-12 with h = 1e-6; 1e-8 leaves room for
        // rounding (eps / h ~ 1e-10 times g).
        let h = 1e-6;
        for k in 0..NX {
            let mut xp = x;
            let mut xm = x;
            xp[k] += h;
            xm[k] -= h;
            let d = (m.output(&xp) - m.output(&xm)) / (2.0 * h);
            for r in 0..NY {
                if dof == Dof::Four && k == ix::PSI && r < 2 {
                    // the 4-DoF output leaves the yaw out: it is held at 0
                    assert_eq!(j[(r, k)], 0.0);
                    continue;
                }
                assert_relative_eq!(j[(r, k)], d[r], epsilon = 1e-8);
            }
        }
    }

    /// The 6-DoF head force is `R^T (a + g e_z)` with `R = Rz(psi) Ry Rx` and the tilts'
    /// rotation of the translational acceleration left out: at zero tilt exactly the
    /// acceleration turned into the yawed frame, and at zero yaw the paper's force.
    #[test]
    fn the_six_dof_force_is_the_yawed_acceleration_plus_the_tilted_gravity() {
        let m = PlatformModel::new(&ModelConfig::default()).with_dof(Dof::Six);
        let mut x = State::zeros();
        x[ix::A_LONG_TRAN] = 1.5;
        x[ix::A_LAT_TRAN] = -0.5;
        x[ix::A_VERT_TRAN] = 2.0;
        x[ix::PSI] = 0.3;
        x[ix::OMEGA_YAW] = 0.2;
        let y = m.output(&x);
        let (s, c) = 0.3f64.sin_cos();
        assert_relative_eq!(y[0], c * 1.5 - s * 0.5, epsilon = 1e-15);
        assert_relative_eq!(y[1], -s * 1.5 - c * 0.5, epsilon = 1e-15);
        assert_relative_eq!(y[2], 2.0, epsilon = 1e-15);
        assert_eq!(y[3], 0.2);
        x[ix::PSI] = 0.0;
        x[ix::THETA_LONG] = 0.1;
        x[ix::THETA_LAT] = -0.2;
        let four = PlatformModel::new(&ModelConfig::default()).output(&x);
        let six = m.output(&x);
        assert_relative_eq!(four, six, epsilon = 1e-15);
        // gravity through pitch then roll: g (cos theta_long cos theta_lat - 1) vertically
        assert_relative_eq!(
            six[2],
            2.0 + 9.81 * (0.1f64.cos() * 0.2f64.cos() - 1.0),
            epsilon = 1e-15
        );
    }

    /// Heave and yaw alone reproduce the chain's closed form: a held commanded acceleration
    /// `u` from rest gives `a = u (1 - e^{-t/tau})` and `v`, `s` its integrals.
    #[test]
    fn heave_and_yaw_under_a_held_command_follow_the_closed_form() {
        let m = PlatformModel::new(&ModelConfig::default()).with_dof(Dof::Six);
        let (tau, ts) = (m.tau, m.ts);
        let mut u = Input::zeros();
        u[iu::VERT_TRAN] = 2.0;
        u[iu::YAW_ROT] = -0.5;
        let mut x = State::zeros();
        for _ in 0..37 {
            x = m.step(&x, &u);
        }
        let t = 37.0 * ts;
        let e = (-t / tau).exp();
        for (ch, uc) in [(HEAVE, 2.0), (YAW, -0.5)] {
            assert_relative_eq!(x[ch.a], uc * (1.0 - e), max_relative = 1e-12);
            assert_relative_eq!(x[ch.r], uc * (t - tau * (1.0 - e)), max_relative = 1e-12);
            assert_relative_eq!(
                x[ch.q],
                uc * (t * t / 2.0 - tau * t + tau * tau * (1.0 - e)),
                max_relative = 1e-11
            );
        }
        // the other chains stay at rest, and the vertical force is the heave acceleration
        assert!(x.fixed_rows::<NX4>(0).iter().all(|v| *v == 0.0));
        assert_relative_eq!(m.output(&x)[iy::F_VERT], x[ix::A_VERT_TRAN]);
        assert_eq!(m.output(&x)[iy::OMEGA_YAW], x[ix::OMEGA_YAW]);
    }

    /// The 4-DoF configuration holds heave and yaw: their input bounds are `[0, 0]` and only
    /// the paper's twelve state constraints apply; 6-DoF adds heave's and yaw's six.
    #[test]
    fn four_dof_holds_heave_and_yaw_and_six_dof_bounds_them() {
        let four = Constraints::new(&ModelConfig::default());
        assert_eq!(four.all(), &StateConstraint::ALL);
        let mut u = Input::zeros();
        u[iu::YAW_ROT] = 0.1;
        assert_eq!(four.max_input_violation(&u), 0.1);
        assert!(four.clamp_input(&mut u) && u[iu::YAW_ROT] == 0.0);
        let mut cfg = ModelConfig::default();
        cfg.platform.dof = 6;
        cfg.braking.t_brk_vert_s = 0.5;
        let six = Constraints::new(&cfg);
        assert_eq!(six.all().len(), 18);
        let mut x = State::zeros();
        x[ix::V_VERT] = 0.38;
        x[ix::S_VERT] = 0.1;
        // braking heave: 0.1 + 0.38 * 0.5 = 0.29, inside; 0.02 more is 0.01 over its bound
        let (v, viol) = six.eval(StateConstraint::BrakingSVert, &x);
        assert_relative_eq!(v, 0.29, epsilon = 1e-15);
        assert_eq!(viol, 0.0);
        x[ix::A_VERT_TRAN] = 0.02 / six.braking.vert_a;
        assert_relative_eq!(six.max_state_violation(&x).0, 0.01, epsilon = 1e-12);
        assert_eq!(six.max_state_violation(&x).1, StateConstraint::BrakingSVert);
        x = State::zeros();
        x[ix::OMEGA_YAW] = 31f64.to_radians();
        let (viol, c) = six.max_state_violation(&x);
        assert_eq!(c, StateConstraint::OmegaYaw);
        assert_relative_eq!(viol, 1f64.to_radians(), epsilon = 1e-12);
        assert!(six.margin(StateConstraint::Psi, &State::zeros()) > 0.4);
    }

    #[test]
    fn washout_residual_derivative_matches_finite_differences() {
        let c = ModelConfig::default().cost;
        for w in [
            WashoutWeight::displacement(&c),
            WashoutWeight::tilt_rate(&c),
        ] {
            for z in [-0.4, -0.05, -1e-3, 1e-3, 0.02, 0.3, 0.7] {
                let z = z * w.scale;
                let (_, d) = w.residual(z);
                let h = 1e-7 * w.scale;
                let fd = (w.residual(z + h).0 - w.residual(z - h).0) / (2.0 * h);
                assert_relative_eq!(d, fd, max_relative = 1e-6);
                // the weight derivative too
                let fdw = (w.weight(z.abs() + h) - w.weight(z.abs() - h)) / (2.0 * h);
                assert_relative_eq!(w.weight_derivative(z), fdw, max_relative = 1e-6);
            }
        }
    }

    #[test]
    fn washout_term_derivatives_match_finite_differences() {
        let c = ModelConfig::default().cost;
        for w in [
            WashoutWeight::displacement(&c),
            WashoutWeight::tilt_rate(&c),
        ] {
            for z in [-0.4, -0.05, -1e-3, 1e-3, 0.02, 0.3, 0.7] {
                let z = z * w.scale;
                let (f, d1, d2) = w.term(z);
                let (rho, _) = w.residual(z);
                assert_relative_eq!(f, rho * rho, max_relative = 1e-12);
                let h = 1e-6 * w.scale;
                let fd1 = (w.term(z + h).0 - w.term(z - h).0) / (2.0 * h);
                let fd2 = (w.term(z + h).1 - w.term(z - h).1) / (2.0 * h);
                // central differences: relative error O(h^2) plus rounding eps/h ~ 1e-10
                assert_relative_eq!(d1, fd1, max_relative = 1e-6);
                assert_relative_eq!(d2, fd2, max_relative = 1e-6);
                assert!(d2 > 0.0);
            }
        }
    }

    #[test]
    fn washout_weight_at_scale_is_sum_of_coefficients() {
        let w = WashoutWeight::displacement(&ModelConfig::default().cost);
        // at z = w5 every term is its coefficient: 0.01 + 20 + 20 + 20
        assert_relative_eq!(w.weight(0.5), 60.01, max_relative = 1e-14);
        assert_relative_eq!(w.weight(-0.5), 60.01, max_relative = 1e-14);
        assert_relative_eq!(w.weight(0.0), 0.01);
    }

    #[test]
    fn braking_quantities_and_violations() {
        let c = Constraints::new(&ModelConfig::default());
        let mut x = State::zeros();
        x[ix::S_LONG] = 0.1;
        x[ix::V_LONG] = 0.1;
        x[ix::A_LONG_TRAN] = 0.2;
        // s_br = 0.1 + 0.1*2.5 + 0.5*0.45*0.2*6.25 = 0.63125
        let (r, v) = c.eval(StateConstraint::BrakingDisplacement, &x);
        assert_relative_eq!(r, 0.63125, max_relative = 1e-14);
        assert_relative_eq!(v, 0.13125, max_relative = 1e-12);
        x[ix::OMEGA_LAT] = 3.0_f64.to_radians();
        let (_, v) = c.eval(StateConstraint::OmegaLat, &x);
        assert_relative_eq!(v, 0.4_f64.to_radians(), max_relative = 1e-12);
        x[ix::S_LAT] = 0.6;
        let (_, v) = c.eval(StateConstraint::Displacement, &x);
        assert_relative_eq!(v, (0.01f64 + 0.36).sqrt() - 0.5, max_relative = 1e-12);
    }

    #[test]
    fn clamp_input_respects_bounds_and_replaces_nan() {
        let c = Constraints::new(&ModelConfig::default());
        let mut u = planar_input(7.0, f64::NAN, -1.0, -100.0);
        assert!(c.clamp_input(&mut u));
        assert_eq!(u[0], 5.0);
        assert_eq!(u[1], 0.0);
        assert_eq!(u[2], -1.0);
        assert_eq!(u[3], -300.0_f64.to_radians());
        assert_eq!(c.max_input_violation(&u), 0.0);
    }
}
