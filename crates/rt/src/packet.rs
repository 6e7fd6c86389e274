//! The wire formats: what a vehicle simulation sends (the generic input packet, BeamNG's
//! MotionSim packet), what the motion system is sent (the Moog 6DOF2000E's DOF-mode command, the
//! generic pose packet) and what it answers (the Moog response, the generic feedback). Every
//! layout is in `docs/realtime.md`; every decoder refuses a packet of the wrong size, magic or
//! version with a [`PacketError`] and never panics, whatever the bytes.

/// Why a packet was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    /// The packet's length is not the format's.
    #[error("{got} bytes, the format has {want}")]
    Size {
        /// The length received.
        got: usize,
        /// The format's length.
        want: usize,
    },
    /// The first four bytes are not the format's magic.
    #[error("wrong magic")]
    Magic,
    /// A version this build does not read.
    #[error("version {0}, this build reads version 1")]
    Version(u16),
    /// A Moog motion command word that is not one of the protocol's.
    #[error("unknown motion command word {0}")]
    CommandWord(u32),
    /// An authenticated packet whose tag does not match the key, or a plain one where a key is
    /// configured (or a keyed one where none is).
    #[error("not authenticated by the shared key")]
    Authentication,
}

impl PacketError {
    /// The name written in counters and events.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Size { .. } => "size",
            Self::Magic => "magic",
            Self::Version(_) => "version",
            Self::CommandWord(_) => "command-word",
            Self::Authentication => "authentication",
        }
    }
}

/// The version of the generic packets this build writes and reads.
pub const GENERIC_VERSION: u16 = 1;

fn expect_len(b: &[u8], want: usize) -> Result<(), PacketError> {
    if b.len() == want {
        Ok(())
    } else {
        Err(PacketError::Size { got: b.len(), want })
    }
}

// little- and big-endian field readers on a slice of known length (checked by the caller)
fn u16_le(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn u32_le(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn f32_le(b: &[u8], o: usize) -> f32 {
    f32::from_bits(u32_le(b, o))
}
fn f64_le(b: &[u8], o: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[o..o + 8]);
    f64::from_le_bytes(a)
}
fn u32_be(b: &[u8], o: usize) -> u32 {
    u32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn f32_be(b: &[u8], o: usize) -> f32 {
    f32::from_bits(u32_be(b, o))
}

/// One sample of the vehicle's motion, as an input adapter hands it to the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleSample {
    /// The sender's sequence number (`None`: the format has none).
    pub seq: Option<u32>,
    /// The simulation's time, s (`None`: the format has none).
    pub time_s: Option<f64>,
    /// Specific force at the driver, ISO 8855 (x forward, y left), `[long, lat]`, m/s^2.
    pub f: [f64; 2],
    /// The vehicle's speed, m/s, where sent.
    pub speed: Option<f64>,
    /// Vertical specific force minus `g` (z up; 0 at rest on a level road), m/s^2, where sent.
    pub vert: Option<f64>,
    /// Angular velocity `[roll, pitch, yaw]` rates, ISO 8855 (about x forward, y left, z up:
    /// roll right side down, pitch nose down, yaw to the left), rad/s, where sent.
    pub rates: Option<[f64; 3]>,
}

impl VehicleSample {
    /// A sample of the paper's two channels.
    pub fn planar(seq: Option<u32>, time_s: Option<f64>, f: [f64; 2], speed: Option<f64>) -> Self {
        Self {
            seq,
            time_s,
            f,
            speed,
            vert: None,
            rates: None,
        }
    }

    /// The reference it gives: `[long, lat, vert, yaw rate]` (0 where not sent).
    pub fn reference(&self) -> mca_model::Output {
        mca_model::Output::new(
            self.f[0],
            self.f[1],
            self.vert.unwrap_or(0.0),
            self.rates.map_or(0.0, |r| r[2]),
        )
    }
}

/// The generic input packet (little-endian, 32 bytes in version 1, 48 in version 3):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | `[u8; 4]` | magic `"MCAI"` |
/// | 4 | `u16` | version (1 or 3) |
/// | 6 | `u16` | flags: bit 0, the speed is valid; bit 1, the vertical force; bit 2, the rates |
/// | 8 | `u32` | sequence number (wraps) |
/// | 12 | `f64` | simulation time, s |
/// | 20 | `f32` | specific force, longitudinal (x forward), m/s^2 |
/// | 24 | `f32` | specific force, lateral (y left), m/s^2 |
/// | 28 | `f32` | speed, m/s |
/// | 32 | `f32` | version 3: specific force, vertical (z up) minus g, m/s^2 |
/// | 36 | `f32` | version 3: roll rate (right side down), rad/s |
/// | 40 | `f32` | version 3: pitch rate (nose down), rad/s |
/// | 44 | `f32` | version 3: yaw rate (to the left), rad/s |
///
/// Versions 2 and 4 are versions 1 and 3 followed by the 32 bytes of HMAC-SHA256 under the
/// shared key (`[input] key_file`) over the packet before them (64 and 80 bytes in all); a serve
/// with a key reads only versions 2 and 4, one without only 1 and 3. A sample with a vertical
/// force or rates is written in version 3 (or 4), one without in version 1 (or 2), which every
/// reader of before reads.
pub mod generic_input {
    use super::*;
    use hmac::{Hmac, Mac};

    /// HMAC-SHA256.
    pub type Tag = Hmac<sha2::Sha256>;

    /// The version of an authenticated packet.
    pub const KEYED_VERSION: u16 = 2;
    /// The length of an authenticated packet, bytes.
    pub const KEYED_LEN: usize = LEN + 32;
    /// The version with the vertical force and the angular rates.
    pub const SIX_VERSION: u16 = 3;
    /// Its length, bytes.
    pub const SIX_LEN: usize = 48;
    /// The version of an authenticated packet with the vertical force and the rates.
    pub const KEYED_SIX_VERSION: u16 = 4;
    /// Its length, bytes.
    pub const KEYED_SIX_LEN: usize = SIX_LEN + 32;

    /// Whether a sample needs version 3's fields.
    fn six(s: &VehicleSample) -> bool {
        s.vert.is_some() || s.rates.is_some()
    }

    /// The keyed MAC of a key (any length is accepted by HMAC; the configuration asks at least
    /// 16 bytes).
    pub fn keyed(key: &[u8]) -> Tag {
        // HMAC takes a key of any length: this cannot fail
        <Tag as Mac>::new_from_slice(key).unwrap_or_else(|_| unreachable!())
    }

    /// A packet of either length, as bytes.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct Encoded {
        bytes: [u8; KEYED_SIX_LEN],
        len: usize,
    }

    impl Encoded {
        /// Its bytes.
        pub fn as_bytes(&self) -> &[u8] {
            &self.bytes[..self.len]
        }
    }

    impl std::ops::Deref for Encoded {
        type Target = [u8];
        fn deref(&self) -> &[u8] {
            self.as_bytes()
        }
    }

    impl std::ops::DerefMut for Encoded {
        fn deref_mut(&mut self) -> &mut [u8] {
            &mut self.bytes[..self.len]
        }
    }

    /// The authenticated packet of a sample (version 2, or 4 with the vertical force or the
    /// rates).
    pub fn encode_keyed(s: &VehicleSample, mac: &Tag) -> Encoded {
        let plain = encode(s);
        let n = plain.len;
        let mut e = Encoded {
            bytes: [0u8; KEYED_SIX_LEN],
            len: n + 32,
        };
        e.bytes[..n].copy_from_slice(plain.as_bytes());
        let v = if six(s) {
            KEYED_SIX_VERSION
        } else {
            KEYED_VERSION
        };
        e.bytes[4..6].copy_from_slice(&v.to_le_bytes());
        let mut m = mac.clone();
        m.update(&e.bytes[..n]);
        e.bytes[n..n + 32].copy_from_slice(&m.finalize().into_bytes());
        e
    }

    /// The sample of an authenticated packet, checked against the key (in constant time).
    pub fn decode_keyed(b: &[u8], mac: &Tag) -> Result<VehicleSample, PacketError> {
        if (b.len() == LEN || b.len() == SIX_LEN) && b[0..4] == MAGIC {
            // a plain packet where a key is configured
            return Err(PacketError::Authentication);
        }
        let (n, want) = match b.len() {
            KEYED_SIX_LEN => (SIX_LEN, KEYED_SIX_VERSION),
            _ => {
                expect_len(b, KEYED_LEN)?;
                (LEN, KEYED_VERSION)
            }
        };
        if b[0..4] != MAGIC {
            return Err(PacketError::Magic);
        }
        let v = u16_le(b, 4);
        if v != want {
            return Err(PacketError::Version(v));
        }
        let mut m = mac.clone();
        m.update(&b[..n]);
        m.verify_slice(&b[n..n + 32])
            .map_err(|_| PacketError::Authentication)?;
        Ok(fields(&b[..n]))
    }

    /// The fields of a packet of [`LEN`] or [`SIX_LEN`] bytes (checked by the caller).
    fn fields(b: &[u8]) -> VehicleSample {
        let flags = u16_le(b, 6);
        let six = b.len() == SIX_LEN;
        VehicleSample {
            seq: Some(u32_le(b, 8)),
            time_s: Some(f64_le(b, 12)),
            f: [f64::from(f32_le(b, 20)), f64::from(f32_le(b, 24))],
            speed: (flags & 1 == 1).then(|| f64::from(f32_le(b, 28))),
            vert: (six && flags & 2 == 2).then(|| f64::from(f32_le(b, 32))),
            rates: (six && flags & 4 == 4).then(|| {
                [
                    f64::from(f32_le(b, 36)),
                    f64::from(f32_le(b, 40)),
                    f64::from(f32_le(b, 44)),
                ]
            }),
        }
    }

    /// The magic.
    pub const MAGIC: [u8; 4] = *b"MCAI";
    /// The length, bytes.
    pub const LEN: usize = 32;

    /// The packet of a sample (`seq` and `time_s` taken as 0 where `None`): version 3 where it
    /// has a vertical force or rates, else version 1.
    pub fn encode(s: &VehicleSample) -> Encoded {
        let mut e = Encoded {
            bytes: [0u8; KEYED_SIX_LEN],
            len: if six(s) { SIX_LEN } else { LEN },
        };
        let b = &mut e.bytes;
        b[0..4].copy_from_slice(&MAGIC);
        let v = if six(s) { SIX_VERSION } else { GENERIC_VERSION };
        b[4..6].copy_from_slice(&v.to_le_bytes());
        let flags: u16 = u16::from(s.speed.is_some())
            | (u16::from(s.vert.is_some()) << 1)
            | (u16::from(s.rates.is_some()) << 2);
        b[6..8].copy_from_slice(&flags.to_le_bytes());
        b[8..12].copy_from_slice(&s.seq.unwrap_or(0).to_le_bytes());
        b[12..20].copy_from_slice(&s.time_s.unwrap_or(0.0).to_le_bytes());
        b[20..24].copy_from_slice(&(s.f[0] as f32).to_le_bytes());
        b[24..28].copy_from_slice(&(s.f[1] as f32).to_le_bytes());
        b[28..32].copy_from_slice(&(s.speed.unwrap_or(0.0) as f32).to_le_bytes());
        if six(s) {
            b[32..36].copy_from_slice(&(s.vert.unwrap_or(0.0) as f32).to_le_bytes());
            let r = s.rates.unwrap_or([0.0; 3]);
            for (i, v) in r.iter().enumerate() {
                b[36 + 4 * i..40 + 4 * i].copy_from_slice(&(*v as f32).to_le_bytes());
            }
        }
        e
    }

    /// The sample of a packet (version 1 or 3).
    pub fn decode(b: &[u8]) -> Result<VehicleSample, PacketError> {
        if (b.len() == KEYED_LEN || b.len() == KEYED_SIX_LEN) && b[0..4] == MAGIC {
            // a keyed packet where no key is configured: it cannot be checked
            return Err(PacketError::Authentication);
        }
        let want = match b.len() {
            SIX_LEN => SIX_VERSION,
            _ => {
                expect_len(b, LEN)?;
                GENERIC_VERSION
            }
        };
        if b[0..4] != MAGIC {
            return Err(PacketError::Magic);
        }
        let v = u16_le(b, 4);
        if v != want {
            return Err(PacketError::Version(v));
        }
        Ok(fields(b))
    }
}

/// BeamNG.drive's MotionSim packet, version 1 (little-endian, 88 bytes, 22 `f32` after the
/// magic `"BNG1"`): position, velocity (world), acceleration without gravity, the up vector
/// (world), roll, pitch, yaw, their rates and accelerations.
///
/// The game sends the acceleration as the negated reading of the vehicle's accelerometer, in the
/// vehicle's frame, where BeamNG's vehicles face `-y` with `z` up (so `+x` is to the left):
/// ISO 8855 longitudinal is `-acc_y`, lateral `+acc_x`. The specific force the MCA wants
/// includes gravity: `f = a - g`; on a level road that adds nothing to `x, y`, and on a slope or
/// a bank the tilt's share of gravity, `g (sin pitch, cos pitch sin roll)` with pitch positive
/// nose up and roll positive right side down (the packet's `pitchPos`, `rollPos`), which
/// `[input] tilt_gravity` adds. `[input] scale_long`, `scale_lat` flip or scale either axis
/// where a game version differs.
pub mod beamng {
    use super::*;

    /// The magic.
    pub const MAGIC: [u8; 4] = *b"BNG1";
    /// The length, bytes.
    pub const LEN: usize = 88;

    /// The fields a cueing loop uses.
    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    pub struct Packet {
        /// World velocity, m/s.
        pub velocity: [f32; 3],
        /// Acceleration in the vehicle frame, gravity not included, m/s^2.
        pub acceleration: [f32; 3],
        /// Roll (right side down), rad.
        pub roll: f32,
        /// Pitch (nose up), rad.
        pub pitch: f32,
        /// Yaw, rad.
        pub yaw: f32,
        /// Roll, pitch and yaw rates, rad/s.
        pub rates: [f32; 3],
    }

    /// The packet of its fields (the rest zero, the up vector `+z`): for `mca replay`.
    pub fn encode(p: &Packet) -> [u8; LEN] {
        let mut f = [0f32; 21];
        f[3..6].copy_from_slice(&p.velocity);
        f[6..9].copy_from_slice(&p.acceleration);
        f[11] = 1.0;
        f[12] = p.roll;
        f[13] = p.pitch;
        f[14] = p.yaw;
        f[15..18].copy_from_slice(&p.rates);
        let mut b = [0u8; LEN];
        b[0..4].copy_from_slice(&MAGIC);
        for (i, v) in f.iter().enumerate() {
            b[4 + 4 * i..8 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// The fields of a packet.
    pub fn decode(b: &[u8]) -> Result<Packet, PacketError> {
        expect_len(b, LEN)?;
        if b[0..4] != MAGIC {
            return Err(PacketError::Magic);
        }
        let f = |i: usize| f32_le(b, 4 + 4 * i);
        Ok(Packet {
            velocity: [f(3), f(4), f(5)],
            acceleration: [f(6), f(7), f(8)],
            roll: f(12),
            pitch: f(13),
            yaw: f(14),
            rates: [f(15), f(16), f(17)],
        })
    }

    /// The vertical specific force minus `g` of a packet, m/s^2: the vehicle frame's `z`
    /// acceleration (gravity not included, `z` up), with [`specific_force`]'s tilt share of
    /// gravity `g (cos pitch cos roll - 1)` where `tilt_gravity`.
    pub fn vertical_force(p: &Packet, g: f64, tilt_gravity: bool) -> f64 {
        let mut v = f64::from(p.acceleration[2]);
        if tilt_gravity {
            v += g * (f64::from(p.pitch).cos() * f64::from(p.roll).cos() - 1.0);
        }
        v
    }

    /// The ISO 8855 angular rates `[roll, pitch, yaw]` of a packet, rad/s. The packet's yaw
    /// rate is taken as ISO's (positive to the left, as BeamNG's heading turns in a left-hand
    /// bend); its roll and pitch are sign-flipped "as motion sims expect" (roll right side
    /// down, pitch nose up), so the pitch rate is negated into ISO's nose-down.
    /// `[input] scale_yaw` flips the yaw where a game version differs.
    pub fn rates(p: &Packet) -> [f64; 3] {
        let r = p.rates.map(f64::from);
        [r[0], -r[1], r[2]]
    }

    /// The ISO 8855 specific force `[long, lat]` of a packet (see the module's docs).
    pub fn specific_force(p: &Packet, g: f64, tilt_gravity: bool) -> [f64; 2] {
        let a = p.acceleration.map(f64::from);
        let (mut long, mut lat) = (-a[1], a[0]);
        if tilt_gravity {
            let (sp, cp) = f64::from(p.pitch).sin_cos();
            let sr = f64::from(p.roll).sin();
            long += g * sp;
            lat += g * cp * sr;
        }
        [long, lat]
    }

    /// A packet whose specific force is `f` on a level road (the inverse of
    /// [`specific_force`] without tilt): for `mca replay`.
    pub fn level(f: [f64; 2], speed: f64) -> Packet {
        Packet {
            velocity: [0.0, -speed as f32, 0.0],
            acceleration: [f[1] as f32, -f[0] as f32, 0.0],
            ..Packet::default()
        }
    }

    /// A packet whose reference is `r` (`[long, lat, vert, yaw rate]`) on a level road: for
    /// `mca replay` of a 6-DoF reference.
    pub fn level_six(r: &mca_model::Output, speed: f64) -> Packet {
        let mut p = level([r[0], r[1]], speed);
        p.acceleration[2] = r[2] as f32;
        p.rates[2] = r[3] as f32;
        p
    }
}

/// A motion system's degrees of freedom relative to its neutral pose, in the MCA's ISO 8855 axes
/// (x forward, y left, z up; roll right side down, pitch nose down, yaw to the left), m and rad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dofs {
    /// `[x, y, z, roll, pitch, yaw]`.
    pub q: [f64; 6],
}

/// The Moog 6DOF2000E's Ethernet interface in DOF mode (UDP, big-endian).
///
/// Command (32 bytes): `u32` motion command word, then roll, pitch, heave, surge, yaw, lateral
/// as `f32` (rad, m), then a spare `u32`. Response (40 bytes): `u32` latched faults, `u32`
/// discrete I/O, `u32` machine state, the six feedback values in the command's order, a spare
/// `u32`. The Moog's axes are an aircraft's (x forward, y right, z down; roll right side down,
/// pitch nose up, yaw to the right): [`moog::to_moog`] and [`moog::from_moog`] convert from and to
/// [`Dofs`].
pub mod moog {
    use super::*;

    /// Command length, bytes.
    pub const COMMAND_LEN: usize = 32;
    /// Response length, bytes.
    pub const RESPONSE_LEN: usize = 40;

    /// The motion command words.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(u32)]
    pub enum Word {
        /// Disable.
        Disable = 220,
        /// Park.
        Park = 210,
        /// Low-limit enable.
        LowLimitEnable = 200,
        /// Low-limit disable.
        LowLimitDisable = 190,
        /// Engage.
        Engage = 180,
        /// Start.
        Start = 175,
        /// Length mode.
        LengthMode = 172,
        /// DOF mode.
        DofMode = 170,
        /// Reset (clears latched faults).
        Reset = 160,
        /// Inhibit.
        Inhibit = 150,
        /// MDA mode.
        MdaMode = 140,
        /// New position.
        NewPosition = 130,
    }

    impl Word {
        /// The word of a value.
        pub fn of(v: u32) -> Option<Self> {
            use Word::*;
            Some(match v {
                220 => Disable,
                210 => Park,
                200 => LowLimitEnable,
                190 => LowLimitDisable,
                180 => Engage,
                175 => Start,
                172 => LengthMode,
                170 => DofMode,
                160 => Reset,
                150 => Inhibit,
                140 => MdaMode,
                130 => NewPosition,
                _ => return None,
            })
        }

        /// The name written in logs.
        pub fn as_str(self) -> &'static str {
            use Word::*;
            match self {
                Disable => "disable",
                Park => "park",
                LowLimitEnable => "low-limit-enable",
                LowLimitDisable => "low-limit-disable",
                Engage => "engage",
                Start => "start",
                LengthMode => "length-mode",
                DofMode => "dof-mode",
                Reset => "reset",
                Inhibit => "inhibit",
                MdaMode => "mda-mode",
                NewPosition => "new-position",
            }
        }
    }

    /// The machine states (the low nibble of the state word).
    pub mod state {
        /// Power-up.
        pub const POWER_UP: u32 = 0;
        /// Idle (parked, settled).
        pub const IDLE: u32 = 1;
        /// Standby: the emulator reports its engaging (rising to neutral) so.
        pub const STANDBY: u32 = 2;
        /// Engaged.
        pub const ENGAGED: u32 = 3;
        /// Parking.
        pub const PARKING: u32 = 7;
        /// Fault 1 (the emulator's one fault state: it parks itself).
        pub const FAULT1: u32 = 8;
        /// Fault 2.
        pub const FAULT2: u32 = 9;
        /// Fault 3.
        pub const FAULT3: u32 = 10;
        /// Disabled.
        pub const DISABLED: u32 = 11;
        /// Inhibited.
        pub const INHIBITED: u32 = 12;

        /// The name of a state word.
        pub fn name(s: u32) -> &'static str {
            match s & 0xf {
                POWER_UP => "power-up",
                IDLE => "idle",
                STANDBY => "standby",
                ENGAGED => "engaged",
                PARKING => "parking",
                FAULT1 => "fault-1",
                FAULT2 => "fault-2",
                FAULT3 => "fault-3",
                DISABLED => "disabled",
                INHIBITED => "inhibited",
                _ => "unknown",
            }
        }

        /// Whether a state word is a fault.
        pub fn is_fault(s: u32) -> bool {
            matches!(s & 0xf, FAULT1 | FAULT2 | FAULT3)
        }
    }

    /// The latched-fault bits.
    pub mod fault {
        /// Emergency stop.
        pub const ESTOP: u32 = 0x8000;
        /// Actuator runaway.
        pub const RUNAWAY: u32 = 0x2000;
        /// Command range error (a value outside the envelope, or not finite).
        pub const COMMAND_RANGE: u32 = 0x0200;
        /// Invalid frame.
        pub const INVALID_FRAME: u32 = 0x0100;
        /// Watchdog (no command in time).
        pub const WATCHDOG: u32 = 0x0080;
        /// Communication.
        pub const COMMUNICATION: u32 = 0x0008;
        /// Envelope (a leg beyond its stroke).
        pub const ENVELOPE: u32 = 0x0002;

        /// The names of the bits set in `f`, `|`-separated ("none" for 0).
        pub fn names(f: u32) -> String {
            const ALL: [(u32, &str); 7] = [
                (ESTOP, "e-stop"),
                (RUNAWAY, "actuator-runaway"),
                (COMMAND_RANGE, "command-range"),
                (INVALID_FRAME, "invalid-frame"),
                (WATCHDOG, "watchdog"),
                (COMMUNICATION, "communication"),
                (ENVELOPE, "envelope"),
            ];
            let v: Vec<&str> = ALL
                .iter()
                .filter(|(b, _)| f & b != 0)
                .map(|(_, n)| *n)
                .collect();
            if f == 0 {
                "none".into()
            } else if v.is_empty() {
                format!("{f:#06x}")
            } else {
                v.join("|")
            }
        }
    }

    /// The Moog's six values `[roll, pitch, heave, surge, yaw, lateral]` of ISO degrees of
    /// freedom.
    pub fn to_moog(d: &Dofs) -> [f64; 6] {
        let [x, y, z, roll, pitch, yaw] = d.q;
        [roll, -pitch, -z, x, -yaw, -y]
    }

    /// The ISO degrees of freedom of the Moog's six values.
    pub fn from_moog(m: &[f64; 6]) -> Dofs {
        let [roll, pitch, heave, surge, yaw, lateral] = *m;
        Dofs {
            q: [surge, -lateral, -heave, roll, -pitch, -yaw],
        }
    }

    /// A command.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Command {
        /// The motion command word.
        pub word: Word,
        /// The pose, ISO axes.
        pub dofs: Dofs,
    }

    /// The packet of a command.
    pub fn encode_command(c: &Command) -> [u8; COMMAND_LEN] {
        let mut b = [0u8; COMMAND_LEN];
        b[0..4].copy_from_slice(&(c.word as u32).to_be_bytes());
        for (i, v) in to_moog(&c.dofs).iter().enumerate() {
            b[4 + 4 * i..8 + 4 * i].copy_from_slice(&(*v as f32).to_be_bytes());
        }
        b
    }

    /// The command of a packet.
    pub fn decode_command(b: &[u8]) -> Result<Command, PacketError> {
        expect_len(b, COMMAND_LEN)?;
        let w = u32_be(b, 0);
        let word = Word::of(w).ok_or(PacketError::CommandWord(w))?;
        let m: [f64; 6] = std::array::from_fn(|i| f64::from(f32_be(b, 4 + 4 * i)));
        Ok(Command {
            word,
            dofs: from_moog(&m),
        })
    }

    /// A response.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Response {
        /// Latched faults ([`fault`]).
        pub faults: u32,
        /// Discrete I/O.
        pub io: u32,
        /// Machine state ([`state`]).
        pub state: u32,
        /// The feedback pose, ISO axes.
        pub dofs: Dofs,
    }

    /// The packet of a response.
    pub fn encode_response(r: &Response) -> [u8; RESPONSE_LEN] {
        let mut b = [0u8; RESPONSE_LEN];
        b[0..4].copy_from_slice(&r.faults.to_be_bytes());
        b[4..8].copy_from_slice(&r.io.to_be_bytes());
        b[8..12].copy_from_slice(&r.state.to_be_bytes());
        for (i, v) in to_moog(&r.dofs).iter().enumerate() {
            b[12 + 4 * i..16 + 4 * i].copy_from_slice(&(*v as f32).to_be_bytes());
        }
        b
    }

    /// The response of a packet.
    pub fn decode_response(b: &[u8]) -> Result<Response, PacketError> {
        expect_len(b, RESPONSE_LEN)?;
        let m: [f64; 6] = std::array::from_fn(|i| f64::from(f32_be(b, 12 + 4 * i)));
        Ok(Response {
            faults: u32_be(b, 0),
            io: u32_be(b, 4),
            state: u32_be(b, 8),
            dofs: from_moog(&m),
        })
    }
}

/// The generic motion-system packets (little-endian), for a motion computer of the lab's own:
/// the pose sent, with the six leg lengths, the supervisor's state, a sequence number and the
/// same command words as the Moog's; and the feedback it answers with.
///
/// Pose packet (72 bytes): `"MCAO"`, `u16` version, `u16` command word, `u32` sequence number,
/// `u16` supervisor state (0 idle, 1 engaging, 2 engaged, 3 washing-out, 4 parked, 5 fault),
/// `u16` spare, `f64` time of the loop, s, then `f32` x, y, z, roll, pitch, yaw (ISO, m and
/// rad, relative to neutral) and the six leg lengths, m.
///
/// Feedback (68 bytes): `"MCAF"`, `u16` version, `u16` spare, `u32` the sequence number
/// answered, `u32` machine state and `u32` latched faults (the Moog's values), then `f32` the
/// six feedback degrees of freedom and the six leg lengths.
pub mod generic_output {
    use super::moog::Word;
    use super::*;

    /// The pose packet's magic.
    pub const POSE_MAGIC: [u8; 4] = *b"MCAO";
    /// The feedback's magic.
    pub const FEEDBACK_MAGIC: [u8; 4] = *b"MCAF";
    /// Pose packet length, bytes.
    pub const POSE_LEN: usize = 72;
    /// Feedback length, bytes.
    pub const FEEDBACK_LEN: usize = 68;

    /// A pose packet.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct PosePacket {
        /// The command word.
        pub word: Word,
        /// Sequence number.
        pub seq: u32,
        /// The supervisor's state, as numbered above.
        pub supervisor: u16,
        /// The loop's time, s.
        pub time_s: f64,
        /// The pose.
        pub dofs: Dofs,
        /// The leg lengths of the pose, m.
        pub legs: [f64; 6],
    }

    /// A feedback packet.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Feedback {
        /// The sequence number answered.
        pub seq: u32,
        /// Machine state.
        pub state: u32,
        /// Latched faults.
        pub faults: u32,
        /// The feedback pose.
        pub dofs: Dofs,
        /// The leg lengths, m.
        pub legs: [f64; 6],
    }

    fn put_f32s(b: &mut [u8], at: usize, v: &[f64]) {
        for (i, x) in v.iter().enumerate() {
            b[at + 4 * i..at + 4 * i + 4].copy_from_slice(&(*x as f32).to_le_bytes());
        }
    }

    fn get_f32s<const N: usize>(b: &[u8], at: usize) -> [f64; N] {
        std::array::from_fn(|i| f64::from(f32_le(b, at + 4 * i)))
    }

    fn check_head(b: &[u8], magic: [u8; 4], len: usize) -> Result<(), PacketError> {
        expect_len(b, len)?;
        if b[0..4] != magic {
            return Err(PacketError::Magic);
        }
        let v = u16_le(b, 4);
        if v != GENERIC_VERSION {
            return Err(PacketError::Version(v));
        }
        Ok(())
    }

    /// The bytes of a pose packet.
    pub fn encode_pose(p: &PosePacket) -> [u8; POSE_LEN] {
        let mut b = [0u8; POSE_LEN];
        b[0..4].copy_from_slice(&POSE_MAGIC);
        b[4..6].copy_from_slice(&GENERIC_VERSION.to_le_bytes());
        b[6..8].copy_from_slice(&(p.word as u32 as u16).to_le_bytes());
        b[8..12].copy_from_slice(&p.seq.to_le_bytes());
        b[12..14].copy_from_slice(&p.supervisor.to_le_bytes());
        b[16..24].copy_from_slice(&p.time_s.to_le_bytes());
        put_f32s(&mut b, 24, &p.dofs.q);
        put_f32s(&mut b, 48, &p.legs);
        b
    }

    /// The pose packet of bytes.
    pub fn decode_pose(b: &[u8]) -> Result<PosePacket, PacketError> {
        check_head(b, POSE_MAGIC, POSE_LEN)?;
        let w = u32::from(u16_le(b, 6));
        Ok(PosePacket {
            word: Word::of(w).ok_or(PacketError::CommandWord(w))?,
            seq: u32_le(b, 8),
            supervisor: u16_le(b, 12),
            time_s: f64_le(b, 16),
            dofs: Dofs { q: get_f32s(b, 24) },
            legs: get_f32s(b, 48),
        })
    }

    /// The bytes of a feedback packet.
    pub fn encode_feedback(f: &Feedback) -> [u8; FEEDBACK_LEN] {
        let mut b = [0u8; FEEDBACK_LEN];
        b[0..4].copy_from_slice(&FEEDBACK_MAGIC);
        b[4..6].copy_from_slice(&GENERIC_VERSION.to_le_bytes());
        b[8..12].copy_from_slice(&f.seq.to_le_bytes());
        b[12..16].copy_from_slice(&f.state.to_le_bytes());
        b[16..20].copy_from_slice(&f.faults.to_le_bytes());
        put_f32s(&mut b, 20, &f.dofs.q);
        put_f32s(&mut b, 44, &f.legs);
        b
    }

    /// The feedback of bytes.
    pub fn decode_feedback(b: &[u8]) -> Result<Feedback, PacketError> {
        check_head(b, FEEDBACK_MAGIC, FEEDBACK_LEN)?;
        Ok(Feedback {
            seq: u32_le(b, 8),
            state: u32_le(b, 12),
            faults: u32_le(b, 16),
            dofs: Dofs { q: get_f32s(b, 20) },
            legs: get_f32s(b, 44),
        })
    }
}
