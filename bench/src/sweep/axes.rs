//! The sweep's points: the keys' values (`--vary`), their full factorial or Monte-Carlo draws
//! (`--samples`), and the part one machine computes (`--shard`).

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::{bad, SweepError};

/// Most values one key may take, and most points a sweep may have.
pub const MAX_POINTS: usize = 100_000;

/// The values one key takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Spec {
    /// `lo:hi:n`, or `lo:hi:n:log` (geometric; lo, hi > 0). With `--samples`, `lo:hi` and
    /// `lo:hi:log` draw from the range.
    Range {
        /// First value.
        lo: f64,
        /// Last value.
        hi: f64,
        /// How many (1 gives `lo`); None for a range only drawn from.
        n: Option<usize>,
        /// Geometric spacing (log-uniform draws).
        log: bool,
    },
    /// `v1,v2,...`: numbers, or other text (an FMU path).
    List(Vec<toml::Value>),
}

impl Spec {
    /// Parses `lo:hi:n[:log]`, `lo:hi[:log]` or `v1,v2,...`.
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        if text.trim_start().starts_with('[') {
            return Self::arrays(text);
        }
        let parts: Vec<&str> = text.split(':').collect();
        if (2..=4).contains(&parts.len()) {
            return Self::range(text, &parts);
        }
        let values: Vec<toml::Value> = text
            .split(',')
            .map(str::trim)
            .map(|v| match v.parse::<f64>() {
                Ok(x) if x.is_finite() => toml::Value::Float(x),
                Ok(_) => toml::Value::String(String::new()),
                Err(_) => toml::Value::String(v.to_owned()),
            })
            .collect();
        if values.iter().any(|v| v.as_str() == Some("")) {
            return Err(bad(format!(
                "`{text}`: an empty or non-finite value in the list"
            )));
        }
        check_count(values.len(), text)?;
        Ok(Self::List(values))
    }

    /// `[v1, v2];[v3, v4]`: whole arrays (`controller.poles`), as TOML writes them.
    fn arrays(text: &str) -> Result<Self, SweepError> {
        let values = text
            .split(';')
            .map(|item| {
                let doc: Result<toml::Table, _> = toml::from_str(&format!("v = {item}"));
                match doc.ok().and_then(|mut t| t.remove("v")) {
                    Some(v @ toml::Value::Array(_)) => Ok(v),
                    _ => Err(bad(format!(
                        "`{item}`: expected a TOML array such as [-2.0, -1.5]"
                    ))),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        check_count(values.len(), text)?;
        Ok(Self::List(values))
    }

    fn range(text: &str, parts: &[&str]) -> Result<Self, SweepError> {
        let number = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("`{text}`: `{s}` is not a finite number")))
        };
        let (lo, hi) = (number(parts[0])?, number(parts[1])?);
        let (n, flag) = match parts.get(2).map(|s| s.trim()) {
            None => (None, None),
            Some("log") if parts.len() == 3 => (None, Some("log")),
            Some(count) => {
                let n: usize = count.parse().map_err(|_| {
                    bad(format!(
                        "`{text}`: the count `{count}` is not a whole number"
                    ))
                })?;
                check_count(n, text)?;
                (Some(n), parts.get(3).map(|s| s.trim()))
            }
        };
        let log = match flag {
            None => false,
            Some("log") if lo > 0.0 && hi > 0.0 => true,
            Some("log") => return Err(bad(format!("`{text}`: a log range needs lo, hi > 0"))),
            Some(other) => return Err(bad(format!("`{text}`: `{other}` is not `log`"))),
        };
        Ok(Self::Range { lo, hi, n, log })
    }

    /// The grid's values, in order; a range without a count has none.
    pub fn values(&self) -> Result<Vec<toml::Value>, SweepError> {
        match self {
            Self::List(v) => Ok(v.clone()),
            Self::Range { n: None, .. } => Err(bad(
                "a range without a count (lo:hi) is only for --samples; give lo:hi:n",
            )),
            Self::Range {
                lo,
                hi,
                n: Some(n),
                log,
            } => Ok((0..*n)
                .map(|i| {
                    let f = match n {
                        1 => 0.0,
                        _ => i as f64 / (*n - 1) as f64,
                    };
                    toml::Value::Float(decimal(spread(*lo, *hi, *log, f)))
                })
                .collect()),
        }
    }

    /// One Monte-Carlo draw: uniform (log-uniform) over a range, or one entry of a list.
    fn draw(&self, rng: &mut Pcg64Mcg) -> toml::Value {
        let u: f64 = rng.random();
        match self {
            Self::List(v) => v[((u * v.len() as f64) as usize).min(v.len() - 1)].clone(),
            Self::Range { lo, hi, log, .. } => toml::Value::Float(spread(*lo, *hi, *log, u)),
        }
    }
}

/// `v` to 15 significant digits: 0.005:0.03:6 gives 0.02, not 0.019999999999999997.
fn decimal(v: f64) -> f64 {
    format!("{v:.14e}").parse().unwrap_or(v)
}

/// The value a fraction `f` of the way from `lo` to `hi`, linearly or geometrically.
fn spread(lo: f64, hi: f64, log: bool, f: f64) -> f64 {
    match log {
        true => lo * (hi / lo).powf(f),
        false => lo + (hi - lo) * f,
    }
}

fn check_count(n: usize, text: &str) -> Result<(), SweepError> {
    match (1..=MAX_POINTS).contains(&n) {
        true => Ok(()),
        false => Err(bad(format!(
            "`{text}`: expected 1 to {MAX_POINTS} values, got {n}"
        ))),
    }
}

/// One `--vary KEY=SPEC`. Serialized as its text, `plant.a=100:200:5`.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// A dotted scenario key (`plant.a`), or `delay`.
    pub key: String,
    /// Its values.
    pub spec: Spec,
    /// The `KEY=SPEC` text it was parsed from.
    pub text: String,
}

impl std::str::FromStr for Vary {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let (key, spec) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}`: expected KEY=SPEC, e.g. plant.a=100:200:5"))?;
        let key = key.trim();
        if super::point::segments(key).is_none() {
            return Err(format!(
                "`{key}`: expected a dotted scenario key such as plant.a or controller.poles[0]"
            ));
        }
        Ok(Self {
            key: key.to_owned(),
            spec: Spec::parse(spec).map_err(|e| e.to_string())?,
            text: text.trim().to_owned(),
        })
    }
}

impl Serialize for Vary {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.text)
    }
}

impl<'de> Deserialize<'de> for Vary {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// `--samples N --seed S`: N draws instead of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sampling {
    /// How many points.
    pub count: usize,
    /// The seed; point i's draw depends on (seed, i) only.
    pub seed: u64,
}

/// `--shard K/N`: the points whose index is K − 1 modulo N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This part, 1 to `of`.
    pub k: usize,
    /// How many parts.
    pub of: usize,
}

impl Shard {
    /// Whether point `index` is this shard's.
    pub fn owns(&self, index: usize) -> bool {
        index % self.of == self.k - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let parse = |s: &str| s.trim().parse::<usize>().ok();
        match text.split_once('/').map(|(k, n)| (parse(k), parse(n))) {
            Some((Some(k), Some(of)))
                if (1..=MAX_POINTS).contains(&of) && (1..=of).contains(&k) =>
            {
                Ok(Self { k, of })
            }
            _ => Err(format!(
                "`{text}`: expected K/N with 1 ≤ K ≤ N ≤ {MAX_POINTS}, e.g. 2/8"
            )),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.of)
    }
}

/// The points of a sweep: a full factorial, or Monte-Carlo draws.
#[derive(Debug, Clone)]
pub enum Points {
    /// Each key's grid values; the last key varies fastest.
    Grid(Vec<Vec<toml::Value>>),
    /// Draws from each key's spec.
    Samples {
        /// The keys' specs.
        specs: Vec<Spec>,
        /// Count and seed.
        sampling: Sampling,
    },
}

impl Points {
    /// The points of `vary`, checked to number 1 to [`MAX_POINTS`].
    pub fn new(vary: &[Vary], sampling: Option<Sampling>) -> Result<Self, SweepError> {
        if let Some(s) = sampling {
            check_count(s.count, "--samples")?;
            let specs = vary.iter().map(|v| v.spec.clone()).collect();
            return Ok(Self::Samples { specs, sampling: s });
        }
        let grid = vary
            .iter()
            .map(|v| v.spec.values())
            .collect::<Result<Vec<_>, _>>()?;
        let count = grid.iter().try_fold(1usize, |n, v| n.checked_mul(v.len()));
        match count {
            Some(n) if n <= MAX_POINTS => Ok(Self::Grid(grid)),
            _ => Err(bad(format!("the sweep has more than {MAX_POINTS} points"))),
        }
    }

    /// How many points.
    pub fn len(&self) -> usize {
        match self {
            Self::Grid(grid) => grid.iter().map(Vec::len).product(),
            Self::Samples { sampling, .. } => sampling.count,
        }
    }

    /// Whether there are none (never, once built).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `index`'s values: its grid coordinates, or its draw from (seed, index).
    pub fn at(&self, index: usize) -> Vec<toml::Value> {
        match self {
            Self::Grid(grid) => {
                let mut rest = index;
                let mut values: Vec<toml::Value> = grid
                    .iter()
                    .rev()
                    .map(|axis| {
                        let v = axis[rest % axis.len()].clone();
                        rest /= axis.len();
                        v
                    })
                    .collect();
                values.reverse();
                values
            }
            Self::Samples { specs, sampling } => {
                let mut rng =
                    Pcg64Mcg::seed_from_u64(splitmix64(sampling.seed ^ splitmix64(index as u64)));
                specs.iter().map(|s| s.draw(&mut rng)).collect()
            }
        }
    }
}

/// SplitMix64's finalizer: neighbouring (seed, index) pairs give unrelated streams.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vary(text: &str) -> Vary {
        text.parse().unwrap()
    }

    #[test]
    fn specs_parse_and_bad_ones_say_why() {
        let values = |t: &str| Spec::parse(t).unwrap().values().unwrap();
        assert_eq!(values("0:1:3"), vec![0.0.into(), 0.5.into(), 1.0.into()]);
        assert_eq!(values("0.005:0.03:6")[3], 0.02.into());
        let log = values("1:100:3:log");
        assert_eq!(log[0], 1.0.into());
        assert_eq!(log[1], 10.0.into());
        let err = |t: &str| Spec::parse(t).unwrap_err().to_string();
        assert!(err("0:1:3:log").contains("lo, hi > 0"));
        assert!(err("0:1:log").contains("lo, hi > 0"));
        assert!(err("0:nan:3").contains("finite"));
        assert!(err("0:1:0").contains("1 to"));
        assert!(err("0:1:x").contains("whole number"));
        assert!(err("a.fmu,,b.fmu").contains("empty"));
        assert!(err("1,inf").contains("non-finite"));
        let no_count = Spec::parse("0:1").unwrap().values().unwrap_err();
        assert!(no_count.to_string().contains("--samples"));
        assert_eq!(
            values("a.fmu,2"),
            vec![toml::Value::String("a.fmu".into()), 2.0.into()]
        );
        assert!("plant.a".parse::<Vary>().unwrap_err().contains("KEY=SPEC"));
        assert!("pl ant=1".parse::<Vary>().unwrap_err().contains("dotted"));
        for bad in ["a..b=1", "[0]=1", "a[x]=1", "a[0=1", "0.a=1", "a[0]b=1"] {
            assert!(bad.parse::<Vary>().unwrap_err().contains("dotted"), "{bad}");
        }
        let poles = values("[-2.0, -1.5];[-3, -1]");
        assert_eq!(poles.len(), 2);
        assert_eq!(poles[1].as_array().unwrap()[0], toml::Value::Integer(-3));
        assert!(err("[-2.0, -1.5];[x]").contains("TOML array"));
    }

    #[test]
    fn two_keys_make_a_grid_the_last_varying_fastest() {
        let grid = Points::new(&[vary("a=1,2"), vary("b=10,20,30")], None).unwrap();
        assert_eq!(grid.len(), 6);
        assert_eq!(grid.at(1), vec![1.0.into(), 20.0.into()]);
        assert_eq!(grid.at(3), vec![2.0.into(), 10.0.into()]);
        let huge = Points::new(&[vary("a=0:1:1000"), vary("b=0:1:1000")], None);
        assert!(huge.unwrap_err().to_string().contains("more than"));
    }

    #[test]
    fn samples_stay_in_their_ranges_and_depend_on_seed_and_index_only() {
        let keys = [
            vary("a=100:200"),
            vary("b=1:1000:log"),
            vary("p=x.fmu,y.fmu"),
        ];
        let draws = |seed| Points::new(&keys, Some(Sampling { count: 2000, seed })).unwrap();
        let (one, again, other) = (draws(7), draws(7), draws(8));
        let mut below_10 = 0;
        for i in 0..2000 {
            let p = one.at(i);
            assert_eq!(p, again.at(i));
            let (a, b) = (p[0].as_float().unwrap(), p[1].as_float().unwrap());
            assert!((100.0..200.0).contains(&a) && (1.0..1000.0).contains(&b));
            assert!(matches!(p[2].as_str(), Some("x.fmu" | "y.fmu")));
            below_10 += usize::from(b < 10.0);
        }
        // Log-uniform over three decades: a third of the draws in the first.
        assert!((500..830).contains(&below_10), "{below_10}");
        assert_ne!(one.at(0), other.at(0));
        assert_ne!(one.at(0), one.at(1));
    }

    #[test]
    fn shards_split_the_indices_exactly() {
        let shards: Vec<Shard> = (1..=3).map(|k| format!("{k}/3").parse().unwrap()).collect();
        for i in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(i)).count(), 1);
        }
        for bad in ["0/3", "4/3", "1/0", "x/2", "2"] {
            assert!(bad.parse::<Shard>().unwrap_err().contains("K/N"), "{bad}");
        }
    }
}
