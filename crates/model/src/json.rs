//! Figures in JSON, which has no NaN or infinity: a figure that is not finite is written as the
//! string `"NaN"`, `"inf"` or `"-inf"` (never `null`, which a reader would take for "not
//! measured"), and read back from a number, one of those strings, or `null` (as NaN).

use serde::{Deserialize, Deserializer, Serializer};

/// The root mean square of `e` (`None` where it is empty), scaled by its largest magnitude so
/// that values near `f64::MAX` do not overflow; an infinite value makes it infinite.
pub fn rms(e: &[f64]) -> Option<f64> {
    if e.is_empty() {
        return None;
    }
    let m = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 || !m.is_finite() {
        return Some(m);
    }
    let s: f64 = e.iter().map(|v| (v / m) * (v / m)).sum();
    Some(m * (s / e.len() as f64).sqrt())
}

/// The string a non-finite figure is written as.
pub fn non_finite_name(v: f64) -> &'static str {
    if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// Writes `v` as a number, or as its name where it is not finite.
pub fn figure<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else {
        s.serialize_str(non_finite_name(*v))
    }
}

/// [`figure`] for a figure that may be absent (`null`: not measured).
pub fn optional_figure<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => figure(v, s),
        None => s.serialize_none(),
    }
}

/// [`figure`] for each of a pair.
pub fn figures2<S: Serializer>(v: &[f64; 2], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeTuple;
    let mut t = s.serialize_tuple(2)?;
    for x in v {
        t.serialize_element(&Figure(*x))?;
    }
    t.end()
}

/// A figure that serializes as [`figure`] does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Figure(pub f64);

impl serde::Serialize for Figure {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        figure(&self.0, s)
    }
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Read {
    Number(f64),
    Name(String),
    Null(()),
}

fn read(r: Read) -> Result<Option<f64>, String> {
    match r {
        Read::Number(v) => Ok(Some(v)),
        Read::Null(()) => Ok(None),
        Read::Name(n) => match n.as_str() {
            "NaN" => Ok(Some(f64::NAN)),
            "inf" => Ok(Some(f64::INFINITY)),
            "-inf" => Ok(Some(f64::NEG_INFINITY)),
            _ => Err(format!(
                "{n:?} is not a figure (a number, \"NaN\", \"inf\" or \"-inf\")"
            )),
        },
    }
}

/// Reads a figure written by [`figure`] (`null`, as older files wrote a non-finite figure, reads
/// as NaN).
pub fn read_figure<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    read(Read::deserialize(d)?)
        .map(|v| v.unwrap_or(f64::NAN))
        .map_err(serde::de::Error::custom)
}

/// Reads a figure written by [`optional_figure`].
pub fn read_optional_figure<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    read(Read::deserialize(d)?).map_err(serde::de::Error::custom)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, Debug)]
    struct S {
        #[serde(serialize_with = "figure", deserialize_with = "read_figure")]
        a: f64,
        #[serde(
            serialize_with = "optional_figure",
            deserialize_with = "read_optional_figure"
        )]
        b: Option<f64>,
    }

    #[test]
    fn non_finite_figures_are_named_and_read_back() {
        for (v, text) in [
            (f64::NAN, "\"NaN\""),
            (f64::INFINITY, "\"inf\""),
            (f64::NEG_INFINITY, "\"-inf\""),
            (1.5, "1.5"),
        ] {
            let j = serde_json::to_string(&S { a: v, b: Some(v) }).unwrap();
            assert_eq!(j, format!("{{\"a\":{text},\"b\":{text}}}"));
            let back: S = serde_json::from_str(&j).unwrap();
            assert!(back.a == v || (v.is_nan() && back.a.is_nan()));
        }
        let none: S = serde_json::from_str("{\"a\":null,\"b\":null}").unwrap();
        assert!(none.a.is_nan() && none.b.is_none());
        assert!(serde_json::from_str::<S>("{\"a\":\"huge\",\"b\":null}").is_err());
    }
}
