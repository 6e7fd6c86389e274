//! Faults injected into a closed-loop run (`mca run --faults SPEC`, `mca soak`).
//!
//! A spec is a comma-separated list of `KIND@T[:VALUE]`, `T` in s from the run's start:
//!
//! | kind | value | what happens at the step nearest `T` |
//! |---|---|---|
//! | `nan@T` | - | the reference sample is NaN (both channels) |
//! | `spike@T:VALUE` | m/s^2 | the reference sample is `VALUE` (both channels) |
//! | `stall@T:DURATION` | s | the reference stops updating for `DURATION` (held, not fresh) |
//! | `solver-slow@T:DURATION` | s | the solver's time budget is forced to zero for `DURATION` |
//! | `state-jump@T:VALUE` | m | the plant's surge displacement jumps by `VALUE` (a disturbance; in 6-DoF its heave displacement and its yaw, in rad, too) |

use std::fmt;

/// One kind of fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultKind {
    /// A non-finite reference sample.
    Nan,
    /// A reference sample of this value, m/s^2.
    Spike(f64),
    /// The reference stops updating for this long, s.
    Stall(f64),
    /// The solver's time budget is zero for this long, s.
    SolverSlow(f64),
    /// The plant's surge displacement jumps by this much, m.
    StateJump(f64),
}

impl FaultKind {
    /// The kind's name in a spec.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Nan => "nan",
            Self::Spike(_) => "spike",
            Self::Stall(_) => "stall",
            Self::SolverSlow(_) => "solver-slow",
            Self::StateJump(_) => "state-jump",
        }
    }

    /// Index in [`FAULT_KINDS`].
    pub fn index(&self) -> usize {
        match self {
            Self::Nan => 0,
            Self::Spike(_) => 1,
            Self::Stall(_) => 2,
            Self::SolverSlow(_) => 3,
            Self::StateJump(_) => 4,
        }
    }
}

/// The kinds' names, in the order of [`FaultKind::index`].
pub const FAULT_KINDS: [&str; 5] = ["nan", "spike", "stall", "solver-slow", "state-jump"];

/// A fault at a time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    /// Time, s.
    pub t: f64,
    /// What.
    pub kind: FaultKind,
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            FaultKind::Nan => write!(f, "nan@{}", self.t),
            FaultKind::Spike(v)
            | FaultKind::Stall(v)
            | FaultKind::SolverSlow(v)
            | FaultKind::StateJump(v) => write!(f, "{}@{}:{}", self.kind.name(), self.t, v),
        }
    }
}

/// A sorted list of faults.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Faults {
    /// Sorted by time.
    pub list: Vec<Fault>,
}

/// The longest stall or slow solver a spec may ask for, s.
const MAX_DURATION_S: f64 = 86_400.0;

impl Faults {
    /// No faults.
    pub fn none() -> Self {
        Self::default()
    }

    /// From faults in any order.
    pub fn new(mut list: Vec<Fault>) -> Self {
        list.sort_by(|a, b| a.t.total_cmp(&b.t));
        Self { list }
    }

    /// From random draws `(t, kind, x)` (the property tests' faults): `kind` picks a NaN, a
    /// spike, a stall, a slow solver or a state jump (0 to 4, 5 and above a state jump), and
    /// `x` in `[0, 1)` its size: a spike of up to 5e5 m/s^2 either way, a stall of 0.05 to
    /// 1.05 s, a slow solver of 0.05 to 2.05 s, a jump of up to 0.05 either way.
    pub fn from_draws(draws: &[(f64, u8, f64)]) -> Self {
        Self::new(
            draws
                .iter()
                .map(|&(t, k, x)| Fault {
                    t,
                    kind: match k {
                        0 => FaultKind::Nan,
                        1 => FaultKind::Spike((x - 0.5) * 1e6),
                        2 => FaultKind::Stall(0.05 + x),
                        3 => FaultKind::SolverSlow(0.05 + 2.0 * x),
                        _ => FaultKind::StateJump((x - 0.5) * 0.1),
                    },
                })
                .collect(),
        )
    }

    /// Parses a spec (see the module docs); the error names the entry and what is wrong.
    pub fn parse(spec: &str) -> Result<Self, String> {
        let mut list = Vec::new();
        for entry in spec.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let bad = |why: &str| format!("--faults entry `{entry}`: {why}");
            let (kind, rest) = entry
                .split_once('@')
                .ok_or_else(|| bad("expected KIND@T[:VALUE]"))?;
            let (t, value) = match rest.split_once(':') {
                Some((t, v)) => (t, Some(v)),
                None => (rest, None),
            };
            let num = |s: &str, what: &str| -> Result<f64, String> {
                let v: f64 = s
                    .trim()
                    .parse()
                    .map_err(|_| bad(&format!("{what} `{s}` is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(bad(&format!("{what} must be finite")))
                }
            };
            let t = num(t, "time")?;
            if t < 0.0 {
                return Err(bad("time must not be negative"));
            }
            let need = |what: &str| -> Result<f64, String> {
                let v = value.ok_or_else(|| bad(&format!("needs :{what}")))?;
                num(v, what)
            };
            let duration = |what: &str| -> Result<f64, String> {
                let d = need(what)?;
                if d > 0.0 && d <= MAX_DURATION_S {
                    Ok(d)
                } else {
                    Err(bad(&format!(
                        "{what} must be positive and at most {MAX_DURATION_S} s"
                    )))
                }
            };
            let kind = match kind.trim() {
                "nan" => {
                    if value.is_some() {
                        return Err(bad("nan takes no value"));
                    }
                    FaultKind::Nan
                }
                "spike" => FaultKind::Spike(need("VALUE")?),
                "stall" => FaultKind::Stall(duration("DURATION")?),
                "solver-slow" => FaultKind::SolverSlow(duration("DURATION")?),
                "state-jump" => FaultKind::StateJump(need("VALUE")?),
                k => {
                    return Err(bad(&format!(
                        "unknown kind `{k}` (nan, spike, stall, solver-slow, state-jump)"
                    )))
                }
            };
            list.push(Fault { t, kind });
        }
        Ok(Self::new(list))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_kind_and_sorts() {
        let f = Faults::parse("state-jump@9:0.05, nan@5,spike@6:1e30,stall@7:0.5,solver-slow@8:1")
            .unwrap();
        let names: Vec<&str> = f.list.iter().map(|f| f.kind.name()).collect();
        assert_eq!(
            names,
            ["nan", "spike", "stall", "solver-slow", "state-jump"]
        );
        assert_eq!(f.list[1].kind, FaultKind::Spike(1e30));
        assert_eq!(f.list[4].t, 9.0);
        assert_eq!(f.list[4].to_string(), "state-jump@9:0.05");
    }

    #[test]
    fn refuses_bad_entries_naming_them() {
        for (spec, want) in [
            ("boom@1", "unknown kind"),
            ("nan", "KIND@T"),
            ("spike@1", "needs :VALUE"),
            ("stall@1:-2", "positive"),
            ("nan@x", "not a number"),
            ("nan@-1", "negative"),
            ("spike@1:inf", "finite"),
            ("nan@1:3", "no value"),
        ] {
            let e = Faults::parse(spec).unwrap_err();
            assert!(e.contains(want) && e.contains(spec), "{spec}: {e}");
        }
    }
}
