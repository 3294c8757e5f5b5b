//! `hil sweep`: robustness maps (issue 15). Each point of a grid over scenario keys is the
//! scenario with those keys set, judged by a measure: the simulated maximum delay beside the
//! analytic margin of that point's plant (`max-delay`), or the small-signal growth rate at a
//! delay (`growth`).
//!
//! A point is a pure function of (scenario, point), so points run in parallel (rayon) and in any
//! order; each finished point is appended to `sweep.csv` at once.
//!
//! ```
//! use hil::robustness::Spec;
//! assert_eq!(Spec::parse("0:1:3").unwrap().values(), vec![0.0.into(), 0.5.into(), 1.0.into()]);
//! assert_eq!(Spec::parse("1:100:3:log").unwrap().values()[1], 10.0.into());
//! assert_eq!(Spec::parse("120,149.3").unwrap().values().len(), 2);
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;
use serde::Serialize;

use crate::ResolvedScenario;

/// The values one key takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Spec {
    /// `lo:hi:n`, or `lo:hi:n:log` (geometric; lo, hi > 0).
    Range {
        /// First value.
        lo: f64,
        /// Last value.
        hi: f64,
        /// How many, ≥ 2 (1 gives `lo`).
        n: usize,
        /// Geometric spacing.
        log: bool,
    },
    /// `v1,v2,...`: numbers, or other text (an FMU path).
    List(Vec<toml::Value>),
}

/// Most values one key may take, and most points a sweep may have.
pub const MAX_POINTS: usize = 100_000;

/// Why a sweep cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A `--vary` or `--at-delay` is unusable.
    #[error("{0}")]
    BadInput(String),
    /// A point's scenario is refused (the message names the key and the point).
    #[error("point {point}: {message}")]
    Point {
        /// The point's `KEY=VALUE` list.
        point: String,
        /// Why.
        message: String,
    },
    /// SIGINT or SIGTERM: the points finished before it are in sweep.csv.
    #[error("interrupted: the points finished before the signal are in sweep.csv")]
    Interrupted,
    /// sweep.csv could not be written.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
}

fn bad(message: impl Into<String>) -> SweepError {
    SweepError::BadInput(message.into())
}

impl Spec {
    /// Parses `lo:hi:n[:log]` or `v1,v2,...`.
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        let parts: Vec<&str> = text.split(':').collect();
        if parts.len() == 3 || parts.len() == 4 {
            return Self::range(text, &parts);
        }
        let values: Vec<toml::Value> = text
            .split(',')
            .map(str::trim)
            .map(|v| match v.parse::<f64>() {
                Ok(x) => toml::Value::Float(x),
                Err(_) => toml::Value::String(v.to_owned()),
            })
            .collect();
        if values.iter().any(|v| v.as_str() == Some("")) {
            return Err(bad(format!("`{text}`: an empty value in the list")));
        }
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
        let n: usize = parts[2].trim().parse().map_err(|_| {
            bad(format!(
                "`{text}`: the count `{}` is not a whole number",
                parts[2]
            ))
        })?;
        check_count(n, text)?;
        let log = match parts.get(3).map(|s| s.trim()) {
            None => false,
            Some("log") if lo > 0.0 && hi > 0.0 => true,
            Some("log") => return Err(bad(format!("`{text}`: a log range needs lo, hi > 0"))),
            Some(other) => return Err(bad(format!("`{text}`: `{other}` is not `log`"))),
        };
        Ok(Self::Range { lo, hi, n, log })
    }

    /// The values, in order.
    pub fn values(&self) -> Vec<toml::Value> {
        match self {
            Self::List(v) => v.clone(),
            Self::Range { lo, hi, n, log } => (0..*n)
                .map(|i| {
                    let f = if *n == 1 {
                        0.0
                    } else {
                        i as f64 / (*n - 1) as f64
                    };
                    let v = match log {
                        true => lo * (hi / lo).powf(f),
                        false => lo + (hi - lo) * f,
                    };
                    toml::Value::Float(v)
                })
                .collect(),
        }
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

/// One `--vary KEY=SPEC`.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// A dotted scenario key (`plant.a`), or `delay`.
    pub key: String,
    /// Its values.
    pub values: Vec<toml::Value>,
}

impl std::str::FromStr for Vary {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let (key, spec) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}`: expected KEY=SPEC, e.g. plant.a=100:200:5"))?;
        let key = key.trim();
        let valid = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_alphanumeric() || c == '_');
        if !key.split('.').all(valid) {
            return Err(format!(
                "`{key}`: expected a dotted scenario key such as plant.a"
            ));
        }
        let values = Spec::parse(spec).map_err(|e| e.to_string())?.values();
        Ok(Self {
            key: key.to_owned(),
            values,
        })
    }
}

/// What each point measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Measure {
    /// The simulated maximum delay (bisection), beside the point's analytic margin.
    MaxDelay,
    /// The small-signal growth rate at `--at-delay` (negative: the loop holds).
    Growth,
}

/// A sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The scenario (built-in name or file).
    pub scenario: String,
    /// The keys varied; two make a grid, more a full factorial.
    pub vary: Vec<Vary>,
    /// What each point measures.
    pub measure: Measure,
    /// The delay `growth` is judged at, s (a `delay` key overrides it).
    pub at_delay_s: f64,
    /// Worker threads (0: all cores).
    pub jobs: usize,
    /// The folder sweep.csv goes to.
    pub out: PathBuf,
}

/// One point's result.
#[derive(Debug, Clone, Serialize)]
pub struct PointResult {
    /// The point's index in the full factorial (the last key varies fastest).
    pub index: usize,
    /// The keys' values.
    pub values: Vec<toml::Value>,
    /// `max-delay`: the analytic delay margin of this point's design loop, s.
    #[serde(with = "hil_common::float")]
    pub analytic_delay_margin_s: Option<f64>,
    /// `max-delay`: the largest delay the simulation judged stable, s.
    #[serde(with = "hil_common::float")]
    pub simulated_max_delay_s: Option<f64>,
    /// `growth`: the small-signal growth rate, 1/s.
    #[serde(with = "hil_common::float")]
    pub growth_rate_per_s: Option<f64>,
    /// `growth`: whether the loop held (growth < 0).
    pub stable: Option<bool>,
}

/// `sweep.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// The scenario swept.
    pub scenario: String,
    /// The keys, in `--vary` order.
    pub keys: Vec<String>,
    /// The measure.
    pub measure: Measure,
    /// Every point, in index order.
    pub points: Vec<PointResult>,
}

/// The full factorial of the keys' values: point i's values, the last key varying fastest.
pub fn points(vary: &[Vary]) -> Result<Vec<Vec<toml::Value>>, SweepError> {
    let count = vary
        .iter()
        .try_fold(1usize, |n, v| n.checked_mul(v.values.len()));
    match count {
        Some(n) if n <= MAX_POINTS => {}
        _ => return Err(bad(format!("the sweep has more than {MAX_POINTS} points"))),
    }
    let mut all = vec![Vec::new()];
    for v in vary {
        all = all
            .into_iter()
            .flat_map(|p| {
                v.values.iter().map(move |x| {
                    let mut q = p.clone();
                    q.push(x.clone());
                    q
                })
            })
            .collect();
    }
    Ok(all)
}

/// The scenario's TOML text (a built-in's, or the file's).
fn scenario_text(name_or_path: &str) -> Result<String, SweepError> {
    if let Some((_, text)) = hil_common::scenario::BUILTINS
        .iter()
        .find(|(name, _)| *name == name_or_path)
    {
        return Ok((*text).to_owned());
    }
    std::fs::read_to_string(name_or_path)
        .map_err(|e| bad(format!("cannot read scenario {name_or_path}: {e}")))
}

/// Sets the dotted `key` of `table` to `value`, creating the tables on the way. A whole number
/// replacing an integer stays an integer (`run.substeps=10,20`).
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let leaf = parts.pop().expect("keys are checked non-empty");
    let mut at = table;
    for p in parts {
        at = at
            .entry(p)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("{key}: `{p}` is a value, not a table"))?;
    }
    let value = match (at.get(leaf), &value) {
        (Some(toml::Value::Integer(_)), toml::Value::Float(x)) if x.fract() == 0.0 => {
            toml::Value::Integer(*x as i64)
        }
        _ => value,
    };
    at.insert(leaf.to_owned(), value);
    Ok(())
}

/// A point's label, `plant.a=120 plant.b=1800`.
fn label(vary: &[Vary], values: &[toml::Value]) -> String {
    let one = |(v, x): (&Vary, &toml::Value)| format!("{}={x}", v.key);
    vary.iter()
        .zip(values)
        .map(one)
        .collect::<Vec<_>>()
        .join(" ")
}

/// The scenario of one point and the delay it is judged at.
fn point_scenario(
    base: &toml::Table,
    options: &SweepOptions,
    values: &[toml::Value],
) -> Result<(ResolvedScenario, f64), SweepError> {
    let point_error = |message: String| SweepError::Point {
        point: label(&options.vary, values),
        message,
    };
    let mut table = base.clone();
    let mut delay = options.at_delay_s;
    for (v, x) in options.vary.iter().zip(values) {
        match v.key.as_str() {
            "delay" => {
                delay = x
                    .as_float()
                    .ok_or_else(|| point_error("delay: not a number".into()))?
            }
            key => set_key(&mut table, key, x.clone()).map_err(point_error)?,
        }
    }
    let text = toml::to_string(&table).map_err(|e| point_error(e.to_string()))?;
    let scenario = hil_common::Scenario::parse(&text, &options.scenario)
        .map_err(|e| point_error(e.to_string()))?;
    let resolved = ResolvedScenario::new(scenario).map_err(|e| point_error(e.to_string()))?;
    Ok((resolved, delay))
}

/// Measures one point.
fn measure_point(
    base: &toml::Table,
    options: &SweepOptions,
    index: usize,
    values: Vec<toml::Value>,
) -> Result<PointResult, SweepError> {
    if hil_common::signals::stop_requested() {
        return Err(SweepError::Interrupted);
    }
    let (resolved, delay) = point_scenario(base, options, &values)?;
    let mut result = PointResult {
        index,
        values,
        analytic_delay_margin_s: None,
        simulated_max_delay_s: None,
        growth_rate_per_s: None,
        stable: None,
    };
    match options.measure {
        Measure::MaxDelay => {
            let budget = crate::budget::establish(&resolved).map_err(|e| match e {
                crate::budget::BudgetError::Interrupted => SweepError::Interrupted,
                e => SweepError::Point {
                    point: label(&options.vary, &result.values),
                    message: e.to_string(),
                },
            })?;
            result.analytic_delay_margin_s = budget.analytic_delay_margin_s;
            result.simulated_max_delay_s = Some(budget.simulated_max_delay_s);
        }
        Measure::Growth => {
            let window = crate::budget::design_loop(&resolved)
                .map(|d| crate::budget::window_for(&d, resolved.margin.horizon_s))
                .unwrap_or(resolved.margin.horizon_s / 8.0);
            let verdict = crate::budget::judge(&resolved, delay, window);
            result.growth_rate_per_s = Some(verdict.growth_rate_per_s);
            result.stable = Some(verdict.stable);
        }
    }
    Ok(result)
}

/// The CSV header: the keys, then the measure's columns.
fn csv_header(options: &SweepOptions) -> String {
    let keys: Vec<&str> = options.vary.iter().map(|v| v.key.as_str()).collect();
    let measure = match options.measure {
        Measure::MaxDelay => "analytic_delay_margin_s,simulated_max_delay_s",
        Measure::Growth => "growth_rate_per_s,stable",
    };
    format!("index,{},{measure}", keys.join(","))
}

fn csv_line(r: &PointResult) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:e}"));
    let values: Vec<String> = r.values.iter().map(|v| v.to_string()).collect();
    let measure = match (r.simulated_max_delay_s, r.stable) {
        (Some(_), _) => format!(
            "{},{}",
            opt(r.analytic_delay_margin_s),
            opt(r.simulated_max_delay_s)
        ),
        (_, Some(s)) => format!("{},{s}", opt(r.growth_rate_per_s)),
        _ => ",".into(),
    };
    format!("{},{},{measure}", r.index, values.join(","))
}

/// Runs every point on `jobs` threads, appending each to `out/sweep.csv` as it finishes.
pub fn sweep(options: &SweepOptions) -> Result<SweepReport, SweepError> {
    if options.vary.is_empty() {
        return Err(bad("nothing to sweep: give at least one --vary KEY=SPEC"));
    }
    hil_common::bounds::within(
        "--at-delay",
        options.at_delay_s,
        0.0,
        hil_common::bounds::DELAY_MAX_S,
    )
    .map_err(|e| bad(e.to_string()))?;
    let text = scenario_text(&options.scenario)?;
    let base: toml::Table = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let all = points(&options.vary)?;
    let csv = open_csv(&options.out, &csv_header(options))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs)
        .build()
        .map_err(|e| bad(format!("--jobs: {e}")))?;
    let mut results = pool.install(|| {
        all.into_par_iter()
            .enumerate()
            .map(|(i, values)| {
                let r = measure_point(&base, options, i, values)?;
                append(&csv, &csv_line(&r))?;
                Ok(r)
            })
            .collect::<Result<Vec<_>, SweepError>>()
    })?;
    results.sort_by_key(|r| r.index);
    Ok(SweepReport {
        scenario: options.scenario.clone(),
        keys: options.vary.iter().map(|v| v.key.clone()).collect(),
        measure: options.measure,
        points: results,
    })
}

/// The human table: each point's values and measure.
pub fn print(report: &SweepReport, out: &Path) {
    println!(
        "hil sweep {} over {} ({} points, {:?})",
        report.scenario,
        report.keys.join(", "),
        report.points.len(),
        report.measure
    );
    let us = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.6}"));
    for p in &report.points {
        let values: Vec<String> = p.values.iter().map(|v| v.to_string()).collect();
        match report.measure {
            Measure::MaxDelay => println!(
                "  {:<40} analytic margin {} s, simulated max delay {} s",
                values.join(" "),
                us(p.analytic_delay_margin_s),
                us(p.simulated_max_delay_s)
            ),
            Measure::Growth => println!(
                "  {:<40} growth {} /s ({})",
                values.join(" "),
                us(p.growth_rate_per_s),
                if p.stable == Some(true) {
                    "holds"
                } else {
                    "grows"
                }
            ),
        }
    }
    println!("  sweep.csv and sweep.json in {}", out.display());
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> SweepError {
    move |source| SweepError::Io { what, source }
}

fn open_csv(out: &Path, header: &str) -> Result<Mutex<std::fs::File>, SweepError> {
    std::fs::create_dir_all(out).map_err(io(format!("create {}", out.display())))?;
    let path = out.join("sweep.csv");
    let mut file =
        std::fs::File::create(&path).map_err(io(format!("create {}", path.display())))?;
    writeln!(file, "{header}").map_err(io(format!("write {}", path.display())))?;
    Ok(Mutex::new(file))
}

fn append(csv: &Mutex<std::fs::File>, line: &str) -> Result<(), SweepError> {
    let mut file = csv.lock().unwrap_or_else(|p| p.into_inner());
    writeln!(file, "{line}").map_err(io("append to sweep.csv".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_say_why() {
        assert_eq!(
            Spec::parse("0:1:3").unwrap().values(),
            vec![0.0.into(), 0.5.into(), 1.0.into()]
        );
        let log = Spec::parse("1:100:3:log").unwrap().values();
        assert_eq!(log[0], 1.0.into());
        assert!((log[1].as_float().unwrap() - 10.0).abs() < 1e-12);
        assert!(Spec::parse("0:1:3:log")
            .unwrap_err()
            .to_string()
            .contains("lo, hi > 0"));
        assert!(Spec::parse("0:nan:3")
            .unwrap_err()
            .to_string()
            .contains("finite"));
        assert!(Spec::parse("0:1:0")
            .unwrap_err()
            .to_string()
            .contains("1 to"));
        assert!(Spec::parse("0:1:x")
            .unwrap_err()
            .to_string()
            .contains("whole number"));
        assert!(Spec::parse("a.fmu,,b.fmu")
            .unwrap_err()
            .to_string()
            .contains("empty"));
        let list = Spec::parse("a.fmu,2").unwrap().values();
        assert_eq!(list, vec![toml::Value::String("a.fmu".into()), 2.0.into()]);
        assert!("plant.a".parse::<Vary>().unwrap_err().contains("KEY=SPEC"));
        assert!("pl ant=1".parse::<Vary>().unwrap_err().contains("dotted"));
    }

    #[test]
    fn two_keys_make_a_grid_the_last_varying_fastest() {
        let v = |k: &str, s: &str| format!("{k}={s}").parse::<Vary>().unwrap();
        let grid = points(&[v("a", "1,2"), v("b", "10,20,30")]).unwrap();
        assert_eq!(grid.len(), 6);
        assert_eq!(grid[1], vec![1.0.into(), 20.0.into()]);
        assert_eq!(grid[3], vec![2.0.into(), 10.0.into()]);
        let huge = points(&[v("a", "0:1:1000"), v("b", "0:1:1000")]);
        assert!(huge.unwrap_err().to_string().contains("more than"));
    }
}
