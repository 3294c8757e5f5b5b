//! Network faults injected at the plant's receiving side (the kernel here has no netem), on
//! either transport: each command lost with probability `drop`, held back by a random extra
//! delay up to `jitter_delay_s`, or lost inside an outage window of simulation time. Seeded, so
//! a lock-step run gives the same faults every time.

use hil_common::bounds::num;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// What to inject (`--drop`, `--jitter-delay`, `--outage`, `--fault-seed`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFaults {
    /// Probability each command is lost, in [0, 1].
    #[serde(default, with = "hil_common::float")]
    pub drop: f64,
    /// Largest random extra delay of a command, s, in [0, 1].
    #[serde(default, with = "hil_common::float")]
    pub jitter_delay_s: f64,
    /// Windows [at, at + len) of simulation time, s, in which every command is lost.
    #[serde(default)]
    pub outages: Vec<[f64; 2]>,
    /// The generator's seed.
    #[serde(default)]
    pub seed: u64,
}

impl LinkFaults {
    /// Whether anything is injected.
    pub fn any(&self) -> bool {
        self.drop > 0.0 || self.jitter_delay_s > 0.0 || !self.outages.is_empty()
    }

    /// Checks each figure against its documented range.
    pub fn check(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.drop) {
            return Err(format!(
                "--drop: expected a probability in [0, 1], got {}",
                num(self.drop)
            ));
        }
        if !(0.0..=1.0).contains(&self.jitter_delay_s) {
            return Err(format!(
                "--jitter-delay: expected 0 to 1 s, got {}",
                num(self.jitter_delay_s)
            ));
        }
        for [at, len] in &self.outages {
            if !(at.is_finite() && *at >= 0.0 && len.is_finite() && *len > 0.0 && *len <= 3600.0) {
                return Err(format!(
                    "--outage {at}:{len}: expected AT ≥ 0 and 0 < LEN ≤ 3600 s"
                ));
            }
        }
        Ok(())
    }
}

/// Network faults injected at the plant (either transport).
#[derive(Debug, Clone, clap::Args)]
pub struct FaultArgs {
    /// Lose each arriving command with this probability (0 to 1, seeded by --fault-seed).
    #[arg(long, default_value_t = 0.0)]
    pub drop: f64,
    /// Hold each arriving command back by a random extra delay up to this, seconds (0 to 1).
    #[arg(long, default_value_t = 0.0)]
    pub jitter_delay: f64,
    /// Lose every command for LEN s of simulation time from AT s (AT:LEN); repeatable.
    #[arg(long, value_parser = parse_outage)]
    pub outage: Vec<[f64; 2]>,
    /// The seed of --drop and --jitter-delay.
    #[arg(long, default_value_t = 1)]
    pub fault_seed: u64,
}

impl FaultArgs {
    /// The faults the flags ask for.
    pub fn faults(&self) -> LinkFaults {
        LinkFaults {
            drop: self.drop,
            jitter_delay_s: self.jitter_delay,
            outages: self.outage.clone(),
            seed: self.fault_seed,
        }
    }
}

/// `--outage AT:LEN` parsed.
pub fn parse_outage(text: &str) -> Result<[f64; 2], String> {
    let (at, len) = text
        .split_once(':')
        .ok_or_else(|| format!("`{text}`: expected AT:LEN in seconds, e.g. 2.0:0.05"))?;
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("`{text}`: `{s}` is not a number"))
    };
    Ok([number(at)?, number(len)?])
}

/// What the injector did (`link_faults` in plant.json and report.json).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultCounts {
    /// What was asked for.
    pub injected: LinkFaults,
    /// Commands lost by `drop`.
    pub dropped: u64,
    /// Commands lost in an outage.
    pub lost_in_outage: u64,
    /// Commands held back by a jitter delay.
    pub delayed: u64,
}

/// What happens to one arriving command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fate {
    /// Passed on at once.
    Pass,
    /// Lost.
    Lost,
    /// Passed on after this extra delay, s.
    Delayed(f64),
}

/// The seeded injector.
#[derive(Debug, Clone)]
pub struct Injector {
    rng: Pcg64Mcg,
    /// What it did so far.
    pub counts: FaultCounts,
}

impl Injector {
    /// An injector of `faults`.
    pub fn new(faults: &LinkFaults) -> Self {
        Self {
            rng: Pcg64Mcg::seed_from_u64(faults.seed),
            counts: FaultCounts {
                injected: faults.clone(),
                ..FaultCounts::default()
            },
        }
    }

    /// The fate of the command answering the sample at simulation time `t`.
    pub fn fate(&mut self, t: f64) -> Fate {
        let faults = &self.counts.injected;
        if faults
            .outages
            .iter()
            .any(|[at, len]| t >= *at && t < at + len)
        {
            self.counts.lost_in_outage += 1;
            return Fate::Lost;
        }
        if faults.drop > 0.0 && self.rng.random::<f64>() < faults.drop {
            self.counts.dropped += 1;
            return Fate::Lost;
        }
        if faults.jitter_delay_s > 0.0 {
            self.counts.delayed += 1;
            return Fate::Delayed(self.rng.random::<f64>() * faults.jitter_delay_s);
        }
        Fate::Pass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_are_seeded_and_near_their_probability() {
        let faults = LinkFaults {
            drop: 0.05,
            seed: 7,
            ..LinkFaults::default()
        };
        let lost = |f: &LinkFaults| {
            let mut i = Injector::new(f);
            (0..10_000)
                .map(|k| i.fate(k as f64 * 1e-3))
                .filter(|f| *f == Fate::Lost)
                .count()
        };
        let n = lost(&faults);
        assert_eq!(n, lost(&faults), "the same seed, the same drops");
        assert!((400..600).contains(&n), "{n} of 10000 at 5 %");
    }

    #[test]
    fn an_outage_loses_exactly_its_window() {
        let faults = LinkFaults {
            outages: vec![parse_outage("0.5:0.05").unwrap()],
            ..LinkFaults::default()
        };
        let mut i = Injector::new(&faults);
        let fates: Vec<Fate> = (0..1000).map(|k| i.fate(k as f64 * 1e-3)).collect();
        assert_eq!(fates.iter().filter(|f| **f == Fate::Lost).count(), 50);
        assert_eq!(
            (fates[499], fates[500], fates[549], fates[550]),
            (Fate::Pass, Fate::Lost, Fate::Lost, Fate::Pass)
        );
        assert!(parse_outage("1").is_err() && parse_outage("a:1").is_err());
        let bad = LinkFaults {
            drop: 1.5,
            ..LinkFaults::default()
        };
        assert!(bad.check().unwrap_err().contains("--drop"));
    }
}
