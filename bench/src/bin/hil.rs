//! `hil`: the bench's command line. Thin: all work is in the `hil` library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use hil::margin::{self, Budget};
use hil::offline;
use hil::simulate::LoopOptions;
use hil::Bench;

const EXIT_CODES: &str =
    "Exit codes: 0 success; 1 the loop diverged (simulate) or the budget could not be \
established (margin); 2 bad input (scenario, flags); 3 recordings could not be written.";

#[derive(Parser)]
#[command(name = "hil", version, about = "Hardware-in-the-loop bench for the adaptive TS-type FNN controller", after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the closed loop offline in one process, with an optional transport delay on u.
    #[command(after_help = EXIT_CODES)]
    Simulate {
        /// Built-in scenario name (pendulum, pendulum-ls, msd) or a TOML file.
        #[arg(default_value = "pendulum")]
        scenario: String,
        /// Transport delay on the command, seconds.
        #[arg(long, default_value_t = 0.0)]
        delay: f64,
        /// Run length, seconds (default: the scenario's).
        #[arg(long)]
        duration: Option<f64>,
        /// Output folder (default: runs/simulate-<scenario>-<timestamp>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Delay budget: analytic delay margin and simulated maximum delay beside the thesis's figures.
    #[command(after_help = EXIT_CODES)]
    Margin {
        #[arg(default_value = "pendulum")]
        scenario: String,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn bad_input(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate {
            scenario,
            delay,
            duration,
            out,
            json,
        } => {
            if !(delay >= 0.0 && delay.is_finite()) {
                return bad_input(format!("--delay must be a finite number ≥ 0, got {delay}"));
            }
            let bench = match Bench::load(&scenario) {
                Ok(b) => b,
                Err(e) => return bad_input(e),
            };
            let mut options = LoopOptions::from_bench(&bench, delay);
            if let Some(d) = duration {
                if !(d > 0.0 && d.is_finite()) {
                    return bad_input(format!("--duration must be positive, got {d}"));
                }
                options.duration_s = d;
            }
            let out = out.unwrap_or_else(|| {
                offline::default_out_dir(&format!("simulate-{}", bench.scenario.name))
            });
            let (summary, warnings) = match offline::simulate(&bench, &options, &out) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(3);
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
            if summary.diverged {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        Command::Margin { scenario, json } => {
            let bench = match Bench::load(&scenario) {
                Ok(b) => b,
                Err(e) => return bad_input(e),
            };
            match margin::budget(&bench) {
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
                    ExitCode::from(1)
                }
            }
        }
    }
}

fn print_summary(s: &offline::Summary) {
    println!(
        "scenario {}  delay {:.4} s  period {} s  {} samples",
        s.scenario, s.delay_s, s.period_s, s.samples
    );
    println!(
        "  outcome: {}",
        if s.diverged { "DIVERGED" } else { "completed" }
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
    for f in &s.files {
        println!("  wrote {f}");
    }
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("none".into(), |v| format!("{v:.digits$}"))
}

fn print_budget(b: &Budget) {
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
        "  {} small-signal runs of {} s, window {:.3} s",
        b.evaluations.len(),
        b.horizon_s,
        b.window_s
    );
}
