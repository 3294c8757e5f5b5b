//! `hil host-check`: the flags made options, the measurement, its verdict as the exit code.

use super::*;

// `hil host-check`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct HostCheckArgs {
    /// The loop period, seconds (in [1e-5, 1)).
    #[arg(long, default_value_t = 1e-3)]
    pub(super) period: f64,
    /// Seconds to measure on each CPU (two periods to 3600).
    #[arg(long, default_value_t = crate::host_check::DEFAULT_DURATION_S)]
    pub(super) duration: f64,
    /// CPUs to measure on, e.g. 0,1 (default: every online CPU).
    #[arg(long, value_delimiter = ',')]
    pub(super) cpus: Vec<usize>,
    /// sleep-spin (the plant's own wait) or sleep (cyclictest's clock_nanosleep).
    #[arg(long, value_enum, default_value = "sleep-spin")]
    pub(super) method: crate::host_check::Method,
    /// Late periods per hour allowed (default: one in 10 000 periods).
    #[arg(long)]
    pub(super) miss_budget: Option<f64>,
    /// Measure under SCHED_FIFO at this priority, 1 to 99, as the loop's `--rt-priority` (and
    /// cyclictest's `-p`); refused without CAP_SYS_NICE, and said so per CPU.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub(super) rt_priority: Option<u8>,
    #[arg(long)]
    pub(super) json: bool,
}

impl HostCheckArgs {
    pub(super) fn execute(self) -> ExitCode {
        let options = crate::host_check::HostCheckOptions {
            period_s: self.period,
            duration_s: self.duration,
            cpus: self.cpus,
            method: self.method,
            miss_budget_per_hour: self
                .miss_budget
                .unwrap_or_else(|| crate::host_check::default_miss_budget(self.period)),
            rt_priority: self.rt_priority,
        };
        host_check(options, self.json)
    }
}

/// `hil host-check`: measure, print or emit JSON, exit by the verdict.
pub(super) fn host_check(options: crate::host_check::HostCheckOptions, json: bool) -> ExitCode {
    if let Err(e) = crate::host_check::check(&options) {
        return bad_input(e);
    }
    let check = crate::host_check::run(&options);
    match json {
        true => println!(
            "{}",
            serde_json::to_string_pretty(&check).expect("serializes")
        ),
        false => crate::host_check::print(&check),
    }
    if signals::stop_requested() {
        eprintln!("interrupted: the figures cover only the wake-ups measured before the signal");
        return ExitCode::from(exit::INTERRUPTED);
    }
    ExitCode::from(if check.servable {
        exit::OK
    } else {
        exit::CHECK_FAILED
    })
}
