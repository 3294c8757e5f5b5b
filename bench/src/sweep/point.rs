//! One point of a sweep: the scenario with the point's keys set, and its measure.

use serde::{Deserialize, Serialize};

use super::{Measure, SweepError};
use crate::budget::{self, BudgetError, Subject};
use crate::report::OutcomeKind;
use crate::simulate::LoopOptions;
use crate::ResolvedScenario;

/// One point's result. A figure the measure does not give is absent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// The point's index (the last key varies fastest in a grid).
    pub index: usize,
    /// The keys' values.
    pub values: Vec<toml::Value>,
    /// `max-delay`: the analytic delay margin of this point's design loop, s.
    #[serde(with = "hil_common::float")]
    pub analytic_delay_margin_s: Option<f64>,
    /// `max-delay`: the largest delay the simulation judged stable, s.
    #[serde(with = "hil_common::float")]
    pub simulated_max_delay_s: Option<f64>,
    /// `max-delay`: the smallest delay judged unstable, s.
    #[serde(with = "hil_common::float")]
    pub simulated_first_unstable_s: Option<f64>,
    /// `max-delay` of a two-stage scenario: the whole experiment's largest delay that held, s.
    #[serde(with = "hil_common::float")]
    pub two_stage_max_delay_s: Option<f64>,
    /// `growth`: the small-signal growth rate, 1/s.
    #[serde(with = "hil_common::float")]
    pub growth_rate_per_s: Option<f64>,
    /// `growth`: whether the loop held (growth < 0).
    pub stable: Option<bool>,
    /// `outcome`: whether the run met the scenario's criterion (regulation, tracking, or the
    /// whole two-stage experiment).
    pub stabilized: Option<bool>,
    /// `outcome`: which criterion.
    pub outcome_kind: Option<OutcomeKind>,
    /// `outcome`: the criterion's measure over its tolerance (< 1 holds).
    #[serde(with = "hil_common::float")]
    pub outcome_ratio: Option<f64>,
    /// `outcome`: the state left its bound or went non-finite.
    pub diverged: Option<bool>,
    /// Why the point has no figure (its loop is unstable without delay, its FMU failed...).
    pub failure: Option<String>,
}

impl PointResult {
    pub(super) fn empty(index: usize, values: Vec<toml::Value>) -> Self {
        Self {
            index,
            values,
            analytic_delay_margin_s: None,
            simulated_max_delay_s: None,
            simulated_first_unstable_s: None,
            two_stage_max_delay_s: None,
            growth_rate_per_s: None,
            stable: None,
            stabilized: None,
            outcome_kind: None,
            outcome_ratio: None,
            diverged: None,
            failure: None,
        }
    }

    /// Whether the loop holds at `at_delay_s`: growth < 0, the outcome met, or the simulated
    /// maximum delay above it. None for a point without a figure.
    pub fn holds(&self, at_delay_s: f64) -> Option<bool> {
        let by_delay = match (self.simulated_max_delay_s, self.simulated_first_unstable_s) {
            (Some(max), _) => Some(max >= at_delay_s),
            (None, Some(unstable)) => Some(unstable > at_delay_s),
            (None, None) => None,
        };
        self.stable.or(self.stabilized).or(by_delay)
    }
}

/// One step of a key's path: a table key, or an array index (`poles[0]`, or `poles.0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Segment<'a> {
    /// A key of a table.
    Name(&'a str),
    /// An entry of an array, from 0.
    Index(usize),
}

/// The path of a dotted key, `controller.poles[1]` → controller, poles, 1; None if malformed.
pub fn segments(key: &str) -> Option<Vec<Segment<'_>>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        match name {
            "" if out.is_empty() || rest.is_empty() => return None,
            "" => {}
            n if n.chars().all(|c| c.is_ascii_digit()) => out.push(Segment::Index(n.parse().ok()?)),
            n if n.chars().all(|c| c.is_alphanumeric() || c == '_') => out.push(Segment::Name(n)),
            _ => return None,
        }
        while let Some(inner) = rest.strip_prefix('[') {
            let close = inner.find(']')?;
            out.push(Segment::Index(inner[..close].parse().ok()?));
            rest = &inner[close + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    match out.first() {
        Some(Segment::Name(_)) => Some(out),
        _ => None,
    }
}

/// The value at `key` in `table`, if there is one.
pub fn get_key<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let path = segments(key)?;
    let (first, rest) = path.split_first()?;
    let Segment::Name(n) = first else { return None };
    rest.iter().try_fold(table.get(*n)?, |at, seg| match seg {
        Segment::Name(n) => at.as_table()?.get(*n),
        Segment::Index(i) => at.as_array()?.get(*i),
    })
}

/// Sets the dotted `key` of `table` to `value`, creating the tables on the way; an index must
/// name an existing array entry. A whole number replacing an integer stays an integer
/// (`run.substeps=10,20`); `round` rounds a drawn one.
pub fn set_key(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
    round: bool,
) -> Result<(), String> {
    let path = segments(key).ok_or_else(|| format!("{key}: not a dotted scenario key"))?;
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, key, &path, value, round);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(
    root: &mut toml::Value,
    key: &str,
    path: &[Segment<'_>],
    value: toml::Value,
    round: bool,
) -> Result<(), String> {
    let mut at = root;
    for seg in path {
        at = match (seg, at) {
            (Segment::Name(n), toml::Value::Table(t)) => t
                .entry(*n)
                .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            (Segment::Index(i), toml::Value::Array(a)) => {
                let len = a.len();
                a.get_mut(*i).ok_or_else(|| {
                    format!("{key}: index {i} is beyond the array's {len} entries")
                })?
            }
            (Segment::Name(n), _) => {
                return Err(format!("{key}: `{n}` is inside a value, not a table"))
            }
            (Segment::Index(i), _) => {
                return Err(format!("{key}: [{i}] indexes a value that is not an array"))
            }
        };
    }
    // `at` is the leaf: a table created on the way means the key was absent.
    let absent = matches!(at, toml::Value::Table(t) if t.is_empty());
    *at = match (&*at, value) {
        (toml::Value::Integer(_), toml::Value::Float(x))
            if !absent && (round || x.fract() == 0.0) =>
        {
            toml::Value::Integer(x.round() as i64)
        }
        (_, value) => value,
    };
    Ok(())
}

/// A value as the CSV and the labels write it: a number in Rust's shortest round-trip form, a
/// text as it is.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(value_text).collect::<Vec<_>>().join(", ")
        ),
        toml::Value::Float(x) => format!("{x}"),
        other => other.to_string(),
    }
}

/// A point's label, `plant.a=120 plant.b=1800`.
pub fn label(keys: &[String], values: &[toml::Value]) -> String {
    keys.iter()
        .zip(values)
        .map(|(k, v)| format!("{k}={}", value_text(v)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// What a point is measured with.
pub struct Probe<'a> {
    /// The scenario's TOML.
    pub base: &'a toml::Table,
    /// The scenario's name or path (for messages and relative paths).
    pub source: &'a str,
    /// The varied keys.
    pub keys: &'a [String],
    /// The measure.
    pub measure: Measure,
    /// The delay `growth` and `outcome` are judged at, unless a `delay` key sets it.
    pub at_delay_s: f64,
    /// Monte-Carlo draws: integer keys take the nearest whole number.
    pub round_integers: bool,
    /// `outcome`: a recorded run's timing as the delay model (`--timing-from`).
    pub timing: Option<&'a super::RecordedTiming>,
}

impl Probe<'_> {
    /// The scenario of one point, parsed and checked as a scenario file is, and the delay it
    /// is judged at.
    pub fn parsed(
        &self,
        values: &[toml::Value],
    ) -> Result<(hil_common::Scenario, f64), SweepError> {
        let point_error = |message: String| SweepError::Point {
            point: label(self.keys, values),
            message,
        };
        let mut table = self.base.clone();
        let mut delay = self.at_delay_s;
        for (key, x) in self.keys.iter().zip(values) {
            match key.as_str() {
                "delay" => {
                    delay = x
                        .as_float()
                        .filter(|d| (0.0..=hil_common::bounds::DELAY_MAX_S).contains(d))
                        .ok_or_else(|| {
                            point_error(format!(
                                "delay: expected a number in [0, {}] s",
                                hil_common::bounds::DELAY_MAX_S
                            ))
                        })?
                }
                key => {
                    set_key(&mut table, key, x.clone(), self.round_integers).map_err(point_error)?
                }
            }
        }
        let text = toml::to_string(&table).map_err(|e| point_error(e.to_string()))?;
        let scenario = hil_common::Scenario::parse(&text, self.source)
            .map_err(|e| point_error(e.to_string()))?;
        Ok((scenario, delay))
    }

    /// The scenario of one point, resolved, and the delay it is judged at.
    pub fn scenario(&self, values: &[toml::Value]) -> Result<(ResolvedScenario, f64), SweepError> {
        let (scenario, delay) = self.parsed(values)?;
        let resolved = ResolvedScenario::new(scenario).map_err(|e| SweepError::Point {
            point: label(self.keys, values),
            message: e.to_string(),
        })?;
        Ok((resolved, delay))
    }

    /// Measures one point. A loop without a figure (unstable without delay, an FMU that fails)
    /// is a result with `failure`; a scenario the point makes invalid is an error.
    pub fn measure(
        &self,
        index: usize,
        values: Vec<toml::Value>,
    ) -> Result<PointResult, SweepError> {
        if hil_common::signals::stop_requested() {
            return Err(SweepError::Interrupted);
        }
        let (resolved, delay) = self.scenario(&values)?;
        let mut result = PointResult::empty(index, values);
        let measured = match self.measure {
            Measure::MaxDelay => max_delay(&resolved, &mut result),
            Measure::Growth => growth(&resolved, delay, &mut result),
            Measure::Outcome => outcome(&resolved, delay, self.timing, &mut result),
        };
        match measured {
            Ok(()) => {}
            Err(BudgetError::Interrupted) => return Err(SweepError::Interrupted),
            Err(e) => result.failure = Some(e.to_string()),
        }
        Ok(result)
    }
}

/// `hil margin` at the point, the small-signal runs on the scenario's own plant.
fn max_delay(resolved: &ResolvedScenario, r: &mut PointResult) -> Result<(), BudgetError> {
    if let Ok(design) = budget::design_loop(resolved) {
        r.analytic_delay_margin_s = design.margin.critical.map(|c| c.delay_margin_s);
    }
    let b = match budget::establish_on(resolved, Subject::ScenarioPlant) {
        Err(e @ BudgetError::UnstableWithoutDelay { .. }) => {
            r.simulated_first_unstable_s = Some(0.0);
            return Err(e);
        }
        Err(e @ BudgetError::NoInstability { delay }) => {
            r.simulated_max_delay_s = Some(delay);
            return Err(e);
        }
        b => b?,
    };
    r.simulated_max_delay_s = Some(b.simulated_max_delay_s);
    r.simulated_first_unstable_s = Some(b.simulated_first_unstable_s);
    r.two_stage_max_delay_s = b.two_stage.map(|c| c.max_delay_s);
    Ok(())
}

/// The small-signal growth rate at `delay_s`.
fn growth(
    resolved: &ResolvedScenario,
    delay_s: f64,
    r: &mut PointResult,
) -> Result<(), BudgetError> {
    let window = budget::design_loop(resolved)
        .map(|d| budget::window_for(&d, resolved.margin.horizon_s))
        .unwrap_or(resolved.margin.horizon_s / 8.0);
    let verdict = budget::judge_on(resolved, Subject::ScenarioPlant, delay_s, window)?;
    r.growth_rate_per_s = Some(verdict.growth_rate_per_s);
    r.stable = Some(verdict.stable);
    Ok(())
}

/// The whole run at `delay_s`, offline, judged as `hil run` judges it.
fn outcome(
    resolved: &ResolvedScenario,
    delay_s: f64,
    timing: Option<&super::RecordedTiming>,
    r: &mut PointResult,
) -> Result<(), BudgetError> {
    let options = LoopOptions {
        timing: timing.map(|t| t.timing.clone()),
        ..LoopOptions::from_bench(resolved, delay_s)
    };
    if let Some(recorded) = timing {
        let steps = (options.duration_s / options.period_s).round() as u64;
        let plant_error = |message| BudgetError::Plant { delay_s, message };
        if options.period_s != recorded.period_s {
            return Err(plant_error(format!(
                "the point's period is {} s, the recorded timing's {} s",
                options.period_s, recorded.period_s
            )));
        }
        let t = &recorded.timing;
        if steps > t.steps {
            return Err(BudgetError::Plant {
                delay_s,
                message: format!(
                    "the point runs {steps} periods, the recorded timing holds {}: shorten \
                     run.duration_s",
                    t.steps
                ),
            });
        }
    }
    let crate::simulate::SimulatedRun {
        trajectory: traj,
        outcome: ran,
        controller,
        ..
    } = crate::simulate::record_scenario(resolved, &options)
        .map_err(|message| BudgetError::Plant { delay_s, message })?;
    let completed = !ran.diverged && ran.aborted.is_none();
    let stages = controller.stages();
    let (judged, _) = crate::report::judged_outcome(resolved, &traj, completed, stages.as_ref());
    let ratio = match judged.kind {
        OutcomeKind::Regulation => judged
            .measure
            .iter()
            .zip(&judged.scale)
            .map(|(m, s)| m / s)
            .fold(f64::NEG_INFINITY, f64::max),
        _ => judged.measure.first().copied().unwrap_or(f64::NAN),
    } / judged.tolerance;
    r.stabilized = Some(judged.stabilized);
    r.outcome_kind = Some(judged.kind);
    r.outcome_ratio = Some(ratio).filter(|x| x.is_finite());
    r.diverged = Some(ran.diverged);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_reach_into_tables_and_arrays() {
        let mut t: toml::Table =
            toml::from_str("[controller]\npoles = [-2.0, -1.5]\n[run]\nsubsteps = 1\n").unwrap();
        set_key(&mut t, "controller.poles[1]", (-3.0).into(), false).unwrap();
        set_key(&mut t, "controller.poles.0", (-4.0).into(), false).unwrap();
        set_key(&mut t, "run.substeps", 10.0.into(), false).unwrap();
        set_key(&mut t, "sensor.noise_std", 0.01.into(), false).unwrap();
        assert_eq!(
            get_key(&t, "controller.poles"),
            Some(&toml::Value::Array(vec![(-4.0).into(), (-3.0).into()]))
        );
        assert_eq!(get_key(&t, "run.substeps"), Some(&toml::Value::Integer(10)));
        assert_eq!(get_key(&t, "sensor.noise_std"), Some(&0.01.into()));
        let beyond = set_key(&mut t, "controller.poles[2]", 1.0.into(), false).unwrap_err();
        assert!(beyond.contains("beyond the array's 2 entries"), "{beyond}");
        let scalar = set_key(&mut t, "run.substeps[0]", 1.0.into(), false).unwrap_err();
        assert!(scalar.contains("not an array"), "{scalar}");
        assert!(set_key(&mut t, "run.substeps.x", 1.0.into(), false)
            .unwrap_err()
            .contains("not a table"));
        assert_eq!(
            value_text(get_key(&t, "controller.poles").unwrap()),
            "[-4, -3]"
        );
    }
}
