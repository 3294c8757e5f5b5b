//! `hil simulate`, `hil margin` and `hil identify`: the offline commands and their printed summaries.

use super::*;

/// `hil simulate`: one offline closed-loop run.
pub(super) fn simulate(
    scenario: &str,
    delay: f64,
    duration: Option<f64>,
    out: Option<PathBuf>,
    json: bool,
    choice: &ControllerChoice,
) -> ExitCode {
    let delay_max = hil_common::bounds::DELAY_MAX_S;
    if let Err(e) = hil_common::bounds::within("--delay", delay, 0.0, delay_max) {
        return bad_input(e);
    }
    let resolved = match load_bench(scenario, choice) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let mut options = LoopOptions::from_bench(&resolved, delay);
    if let Some(d) = duration {
        options.duration_s = d;
    }
    let timing = hil_common::bounds::TimingInputs {
        period_s: resolved.scenario.run.period_s,
        duration_s: options.duration_s,
        inject_delay_s: delay,
        swap_at_s: None,
    };
    let flags = hil_common::bounds::TimingFlags {
        inject_delay: "--delay",
        ..hil_common::bounds::TimingFlags::CLI
    };
    if let Err(e) = timing.check(&flags) {
        return bad_input(e);
    }
    let samples_max = hil_common::bounds::OFFLINE_SAMPLES_MAX;
    if options.duration_s / resolved.scenario.run.period_s > samples_max {
        return bad_input(format!(
            "--duration: hil simulate keeps its trajectory in memory, at most {} periods \
             ({} s at this period); `hil run --lockstep` streams longer runs to disk",
            hil_common::bounds::num(samples_max),
            hil_common::bounds::num(samples_max * resolved.scenario.run.period_s)
        ));
    }
    let out = out.unwrap_or_else(|| {
        offline::default_out_dir(&format!("simulate-{}", resolved.scenario.name))
    });
    let (summary, warnings) = match offline::simulate(&resolved, &options, &out) {
        Ok(r) => r,
        Err(e @ offline::OutputError::Plant(_)) => return bad_input(e),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(exit::IO);
        }
    };
    for w in warnings {
        eprintln!("warning: {w}");
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).expect("summary serializes")
        );
    } else {
        print_summary(&summary);
    }
    if let Some(failure) = &summary.controller_failure {
        eprintln!("error: {failure}");
        return ExitCode::from(exit::PEER_LOST);
    }
    if summary.diverged || summary.failure.is_some() {
        ExitCode::from(exit::CHECK_FAILED)
    } else {
        ExitCode::SUCCESS
    }
}

/// `hil margin`: the delay budget.
pub(super) fn margin_command(scenario: &str, json: bool, choice: &ControllerChoice) -> ExitCode {
    let resolved = match load_bench(scenario, choice) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    match budget::establish(&resolved) {
        Ok(budget) => {
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&budget).expect("budget serializes")
                );
            } else {
                print_budget(&budget);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                budget::BudgetError::Interrupted => ExitCode::from(exit::INTERRUPTED),
                budget::BudgetError::Controller { .. } => ExitCode::from(exit::PEER_LOST),
                _ => ExitCode::from(exit::CHECK_FAILED),
            }
        }
    }
}

pub(super) fn print_summary(s: &offline::Summary) {
    println!(
        "scenario {}  delay {:.4} s  period {} s  {} samples  plant: {}",
        s.scenario, s.delay_s, s.period_s, s.samples, s.plant
    );
    println!(
        "  outcome: {}",
        if s.diverged {
            "DIVERGED"
        } else if s.failure.is_some() {
            "ended early"
        } else {
            "completed"
        }
    );
    for (i, name) in s.state_names.iter().enumerate() {
        println!(
            "  {name:>10}: start {:+.4}  final {:+.3e}  max|.| last 1 s {:.3e}",
            s.initial_state[i], s.final_state[i], s.last_second_max_abs[i]
        );
    }
    if let Some(t) = s.settled_1e3_s {
        println!("  settled below 1e-3 from t = {t:.3} s");
    }
    if let (Some(e), Some(w)) = (s.tracking_rms_error, s.tracking_window_s) {
        println!("  tracking RMS error over [{}, {}] s: {e:.3e}", w[0], w[1]);
    }
    println!(
        "  trainings {}  placements {}  refused placements {}  held commands {}",
        s.trainings, s.placements, s.placement_failures, s.held_commands
    );
    println!("  final K = {:?}", s.final_gain);
    if let Some(st) = &s.stages {
        crate::timeline::print_timeline(st);
    }
    for f in &s.files {
        println!("  wrote {f}");
    }
}

pub(super) fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("none".into(), |v| format!("{v:.digits$}"))
}

pub(super) fn print_budget(b: &Budget) {
    println!("delay budget of scenario {}", b.scenario);
    println!(
        "  design gain K = {:?} (plant linearized at the equilibrium)",
        b.design_gain
    );
    println!("  {:<38} {:>12}", "", "delay (s)");
    println!(
        "  {:<38} {:>12}  (crossover {} rad/s, PM {} rad)",
        "analytic delay margin PM/ω",
        fmt_opt(b.analytic_delay_margin_s, 6),
        fmt_opt(b.crossover_rad_s, 4),
        fmt_opt(b.phase_margin_rad, 5)
    );
    if b.initial_is_identified {
        println!(
            "  {:<38} {:>12}  (K = {:?} placed on W(0) at x = 0)",
            "analytic margin, identified model",
            fmt_opt(b.identified_delay_margin_s, 6),
            b.identified_gain
        );
    }
    println!(
        "  {:<38} {:>12.6}  (first unstable {:.6}, period {} s adds ≈ h/2 = {} s)",
        "simulated max delay (adaptive loop)",
        b.simulated_max_delay_s,
        b.simulated_first_unstable_s,
        b.period_s,
        b.sampling_delay_s
    );
    if let (Some(s), Some(u)) = (b.thesis_stable_s, b.thesis_unstable_s) {
        println!("  {:<38} {:>12}  stable, {u} unstable", "thesis (trial)", s);
        println!(
            "  simulated maximum inside the thesis bracket: {}",
            if b.within_thesis_bracket == Some(true) {
                "yes"
            } else {
                "NO"
            }
        );
    }
    println!("  criterion: {}", b.criterion);
    println!(
        "  {} small-signal runs of {} s, window {:.3} s, training step {}",
        b.evaluations.len(),
        b.horizon_s,
        b.window_s,
        match b.step_weighting {
            StepWeighting::Uniform => "uniform (eq. 20)",
            StepWeighting::Membership => "membership-weighted",
        }
    );
    if let Some(c) = &b.two_stage {
        println!(
            "  {:<38} {:>12.6}  (first failing {}; scan of {} offline runs of the whole experiment, step {} s)",
            "two-stage run (swing-up, catch, hold)",
            c.max_delay_s,
            fmt_opt(c.first_failing_s, 6),
            c.evaluations.len(),
            c.step_s
        );
        if !c.held_above_first_failure_s.is_empty() {
            println!(
                "  {:<38} {:?}",
                "  (ragged edge: held again at)", c.held_above_first_failure_s
            );
        }
        println!("  criterion: {}", c.criterion);
    }
}

pub(super) fn identify(scenario: &str, json: bool) -> ExitCode {
    let resolved = match ResolvedScenario::load(scenario) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let Some(identification) = offline::identification(&resolved) else {
        return bad_input(format!(
            "scenario {} takes W(0) from a table: nothing to identify (use controller.initial.steps \
             or controller.initial.least-squares)",
            resolved.scenario.name
        ));
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&identification).expect("identification serializes")
        );
    } else {
        offline::print_identification(&resolved.scenario.name, &identification);
    }
    ExitCode::SUCCESS
}

/// Which controller an offline command runs: the FNN (its training step overridden if asked) or
/// a controller FMU.
#[derive(clap::Args, Clone, Default)]
pub(super) struct ControllerChoice {
    /// Override the scenario's training step: uniform (eq. 20) or membership (∂J/∂W_i).
    #[arg(long, value_parser = parser::<StepWeighting>(StepWeighting::NAMES))]
    pub(super) step_weighting: Option<StepWeighting>,
    /// Run this controller FMU (FMI 2.0 / 3.0 Co-Simulation) in the FNN's place, mapped by the
    /// scenario's [controller.fmu] table or by default (docs/fmu.md, "Controllers as FMUs").
    #[arg(long, value_name = "FMU", conflicts_with = "step_weighting")]
    pub(super) controller_fmu: Option<PathBuf>,
}

// `hil simulate`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct SimulateArgs {
    /// Built-in scenario name (pendulum, pendulum-ls, msd) or a TOML file.
    #[arg(default_value = "pendulum")]
    pub(super) scenario: String,
    /// Transport delay on the command, seconds.
    #[arg(long, default_value_t = 0.0)]
    pub(super) delay: f64,
    /// Run length, seconds (default: the scenario's).
    #[arg(long)]
    pub(super) duration: Option<f64>,
    /// Output folder (default: runs/simulate-<scenario>-<timestamp>).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) choice: ControllerChoice,
}

impl SimulateArgs {
    pub(super) fn execute(self) -> ExitCode {
        simulate(
            &self.scenario,
            self.delay,
            self.duration,
            self.out,
            self.json,
            &self.choice,
        )
    }
}

// `hil margin`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct MarginArgs {
    #[arg(default_value = "pendulum")]
    pub(super) scenario: String,
    /// Print the result as JSON.
    #[arg(long)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) choice: ControllerChoice,
}

impl MarginArgs {
    pub(super) fn execute(self) -> ExitCode {
        margin_command(&self.scenario, self.json, &self.choice)
    }
}

// `hil identify`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct IdentifyArgs {
    #[arg(default_value = "rig")]
    pub(super) scenario: String,
    #[arg(long)]
    pub(super) json: bool,
}

impl IdentifyArgs {
    pub(super) fn execute(self) -> ExitCode {
        identify(&self.scenario, self.json)
    }
}
