//! Non-finite numbers in the bench's JSON files, written so that the bench reads them back.
//!
//! JSON has no NaN or infinity, and serde_json writes both as `null`, which then fails to parse
//! as a number. Fields marked `#[serde(with = "hil_core::float")]` write a finite value as a
//! number and a non-finite one as the string `"NaN"`, `"Infinity"` or `"-Infinity"` (the
//! spelling of the protobuf JSON mapping and Json.NET). Reading accepts a number or one of those
//! strings. The same attribute works on `f64`, `Option<f64>`, `Vec<f64>`, `[f64; N]` and
//! `Vec<[f64; N]>`.
//!
//! ```
//! #[derive(serde::Serialize, serde::Deserialize)]
//! struct Figure {
//!     #[serde(with = "hil_core::float")]
//!     value: f64,
//! }
//! let text = serde_json::to_string(&Figure { value: f64::INFINITY }).unwrap();
//! assert_eq!(text, r#"{"value":"Infinity"}"#);
//! let back: Figure = serde_json::from_str(&text).unwrap();
//! assert_eq!(back.value, f64::INFINITY);
//! ```

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// One number on the wire: a JSON number, or the name of a non-finite value.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Wire {
    Number(f64),
    Named(NonFinite),
}

#[derive(Serialize, Deserialize)]
enum NonFinite {
    #[serde(rename = "NaN")]
    NaN,
    #[serde(rename = "Infinity")]
    Infinity,
    #[serde(rename = "-Infinity")]
    NegInfinity,
}

impl From<f64> for Wire {
    fn from(v: f64) -> Self {
        if v.is_nan() {
            Wire::Named(NonFinite::NaN)
        } else if v == f64::INFINITY {
            Wire::Named(NonFinite::Infinity)
        } else if v == f64::NEG_INFINITY {
            Wire::Named(NonFinite::NegInfinity)
        } else {
            Wire::Number(v)
        }
    }
}

impl From<Wire> for f64 {
    fn from(w: Wire) -> Self {
        match w {
            Wire::Number(v) => v,
            Wire::Named(NonFinite::NaN) => f64::NAN,
            Wire::Named(NonFinite::Infinity) => f64::INFINITY,
            Wire::Named(NonFinite::NegInfinity) => f64::NEG_INFINITY,
        }
    }
}

/// A value made of `f64`s that the bench's JSON keeps exactly, non-finite ones included.
pub trait Lossless: Sized {
    /// Writes the value, a non-finite number as its name.
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
    /// Reads a number or the name of a non-finite one.
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

impl Lossless for f64 {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        Wire::from(*self).serialize(s)
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Wire::deserialize(d).map(f64::from)
    }
}

impl Lossless for Option<f64> {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.map(Wire::from).serialize(s)
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Option::<Wire>::deserialize(d).map(|w| w.map(f64::from))
    }
}

impl Lossless for Vec<f64> {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter().map(|v| Wire::from(*v)))
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Vec::<Wire>::deserialize(d).map(|v| v.into_iter().map(f64::from).collect())
    }
}

impl<const N: usize> Lossless for [f64; N] {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter().map(|v| Wire::from(*v)))
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let values = Vec::<f64>::read(d)?;
        let len = values.len();
        values
            .try_into()
            .map_err(|_| serde::de::Error::invalid_length(len, &format!("{N} numbers").as_str()))
    }
}

impl<const N: usize> Lossless for Option<[f64; N]> {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Some(v) => s.serialize_some(&Lossy(v)),
            None => s.serialize_none(),
        }
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Option::<Vec<Wire>>::deserialize(d)?
            .map(|v| {
                let len = v.len();
                let values: Vec<f64> = v.into_iter().map(f64::from).collect();
                values.try_into().map_err(|_| {
                    serde::de::Error::invalid_length(len, &format!("{N} numbers").as_str())
                })
            })
            .transpose()
    }
}

/// Serializes through [`Lossless`] where serde wants a `Serialize`.
struct Lossy<'a, T>(&'a T);

impl<T: Lossless> Serialize for Lossy<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.write(s)
    }
}

/// `#[serde(with = "hil_core::float")]`: the writing half.
pub fn serialize<T: Lossless, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    value.write(s)
}

/// `#[serde(with = "hil_core::float")]`: the reading half.
pub fn deserialize<'de, T: Lossless, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
    T::read(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Serialize, Deserialize)]
    struct All {
        #[serde(with = "crate::float")]
        one: f64,
        #[serde(with = "crate::float")]
        maybe: Option<f64>,
        #[serde(with = "crate::float")]
        none: Option<f64>,
        #[serde(with = "crate::float")]
        many: Vec<f64>,
        #[serde(with = "crate::float")]
        pair: [f64; 2],
        #[serde(with = "crate::float")]
        window: Option<[f64; 2]>,
    }

    #[test]
    fn non_finite_values_round_trip_and_finite_ones_stay_numbers() {
        let all = All {
            one: f64::NAN,
            maybe: Some(f64::NEG_INFINITY),
            none: None,
            many: vec![1.5, f64::INFINITY, -0.0, f64::NAN],
            pair: [f64::MAX, f64::MIN_POSITIVE],
            window: Some([0.0, f64::INFINITY]),
        };
        let text = serde_json::to_string(&all).unwrap();
        assert_eq!(
            text,
            r#"{"one":"NaN","maybe":"-Infinity","none":null,"many":[1.5,"Infinity",-0.0,"NaN"],"pair":[1.7976931348623157e+308,2.2250738585072014e-308],"window":[0.0,"Infinity"]}"#
        );
        let back: All = serde_json::from_str(&text).unwrap();
        assert!(back.one.is_nan());
        assert_eq!(back.maybe, Some(f64::NEG_INFINITY));
        assert_eq!(back.none, None);
        assert_eq!(back.many[..3], [1.5, f64::INFINITY, -0.0]);
        assert!(back.many[3].is_nan());
        assert_eq!(back.pair, all.pair);
        assert_eq!(back.window, all.window);
    }

    /// serde_json's default float parser can be one ulp off (1662 × 1e-3 read back as 1.662):
    /// the workspace enables `float_roundtrip`, so a report's times compare bit for bit with
    /// the rows' (a `hil check` of a passing run once failed on that ulp).
    #[test]
    fn every_sample_time_of_a_run_reads_back_to_the_bit() {
        for period in [1e-3, 1e-4, 2e-3, 5e-4] {
            for k in 0..20_000u32 {
                let t = f64::from(k) * period;
                let text = serde_json::to_string(&All {
                    one: t,
                    maybe: Some(t),
                    none: None,
                    many: vec![t],
                    pair: [t, -t],
                    window: None,
                })
                .unwrap();
                let back: All = serde_json::from_str(&text).unwrap();
                assert_eq!(back.one.to_bits(), t.to_bits(), "{text}");
                assert_eq!(back.many[0].to_bits(), t.to_bits(), "{text}");
                assert_eq!(back.pair[1].to_bits(), (-t).to_bits(), "{text}");
            }
        }
    }

    #[test]
    fn other_strings_are_refused() {
        let err = serde_json::from_str::<All>(
            r#"{"one":"inf","maybe":null,"none":null,"many":[],"pair":[0,0],"window":null}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("did not match"), "{err}");
    }
}
