//! `hil replay`: a recorded run re-run under its recorded timing, or made worse; `hil export`:
//! a run folder in the formats other tools open.

use super::*;

use crate::replay::{ReplayOptions, WhatIf};

pub(super) const REPLAY_EXIT_CODES: &str = "Exit codes: 0 reproduced bit for bit (a what-if: the \
changed run passed its gates); 1 diverged from the recording, at the sample printed and in \
replayed.json (a what-if: the changed run failed its gates); 2 bad input (a run folder without \
replay data, of another format, truncated, with a changed scenario or FMU, no sensor seed; an \
--out folder not empty; flags out of range); 3 files could not be written; 4 the replayed plant \
or controller died; 130 interrupted.";

/// `hil replay`'s flags.
#[derive(clap::Args)]
pub(super) struct ReplayArgs {
    /// The recorded run's folder (`hil run --out`).
    run_dir: PathBuf,
    /// The replay's folder (default: runs/replay-<scenario>-<UTC time>); new or empty.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Empty a non-empty --out folder first instead of refusing it.
    #[arg(long)]
    overwrite: bool,
    /// Run this controller instead of the recorded one (through `sh -c`, wire ABI v1); needed
    /// for a run whose controller was started by hand.
    #[arg(long, value_name = "CMD")]
    controller_cmd: Option<String>,
    /// What if: every recorded latency times F (0 to 1000); a command pushed past its deadline
    /// is late and dropped, as in real time.
    #[arg(long, value_name = "F", default_value_t = 1.0)]
    scale_latency: f64,
    /// What if: every applied command acts S seconds later (0 to 10; the delay line, as
    /// --inject-delay).
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    add_delay: f64,
    /// What if: each command that arrived is lost with probability P (0 to 1), drawn from --seed.
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    drop_extra: f64,
    /// The seed of --drop-extra.
    #[arg(long, value_name = "N", default_value_t = 0, requires = "drop_extra")]
    seed: u64,
    /// Print replayed.json instead of the summary.
    #[arg(long)]
    json: bool,
}

/// `hil replay`: replays, compares, says where it diverged.
pub(super) fn replay(args: ReplayArgs) -> ExitCode {
    let what_if = WhatIf {
        scale_latency: args.scale_latency,
        add_delay_s: args.add_delay,
        drop_extra: args.drop_extra,
        seed: args.seed,
    };
    let out = args
        .out
        .unwrap_or_else(|| offline::default_out_dir("replay"));
    let options = ReplayOptions {
        run_dir: args.run_dir,
        out,
        overwrite: args.overwrite,
        controller_cmd: args.controller_cmd,
        what_if,
        quiet: false,
    };
    let (result, report) = match crate::replay::replay(&options) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(e.exit_code());
        }
    };
    if args.json {
        let text = serde_json::to_string_pretty(&result).expect("result serializes");
        println!("{text}");
    } else {
        print_replayed(&result, &options.out);
    }
    ExitCode::from(result.exit_code(&report))
}

fn print_replayed(r: &crate::replay::Replayed, out: &std::path::Path) {
    println!(
        "replayed run {} ({}) in lock-step under its recorded timing: {} rows, into {}",
        r.source_run_id,
        r.source,
        r.rows_replayed,
        out.display()
    );
    for change in &r.changes {
        println!("  what if: {change}");
    }
    let verdict = |pass: bool| if pass { "PASS" } else { "FAIL" };
    println!(
        "  recorded: {} ({:?}, {:.2}% of the budget); replayed: {} ({:?}, {:.2}%)",
        verdict(r.recorded_pass),
        r.recorded_exit,
        100.0 * r.recorded_fraction,
        verdict(r.replayed_pass),
        r.replayed_exit,
        100.0 * r.replayed_fraction
    );
    for reason in &r.replayed_reasons {
        println!("  replayed FAIL: {reason}");
    }
    match (&r.first_difference, r.changes.is_empty()) {
        (None, true) if r.reproduced => {
            println!("REPRODUCED: every column of every row, bit for bit")
        }
        (None, _) => println!("the trajectory equals the recording"),
        (Some(d), plain) => {
            println!(
            "{}: first at sample {} (t = {} s), column {}: recorded {}, replayed {} (|Δ| = {:e})",
            if plain { "DIVERGED" } else { "left the recording" },
            d.sample,
            d.t,
            d.column,
            d.recorded,
            d.replayed,
            d.difference
        )
        }
    }
}

/// `hil export`'s flags.
#[derive(clap::Args)]
pub(super) struct ExportArgs {
    /// The run's folder.
    run_dir: PathBuf,
    /// Write the run as an MCAP file (one JSON channel per signal group, with JSON Schemas).
    #[arg(long, value_name = "FILE")]
    mcap: PathBuf,
    /// Replace an existing FILE.
    #[arg(long)]
    overwrite: bool,
}

/// `hil export RUN_DIR --mcap FILE`.
pub(super) fn export(args: ExportArgs) -> ExitCode {
    match crate::export::mcap(&args.run_dir, &args.mcap, args.overwrite) {
        Ok(e) => {
            let topics: Vec<String> = e.messages.iter().map(|(t, n)| format!("{t} {n}")).collect();
            println!(
                "wrote {}: {} samples; messages: {}",
                e.file.display(),
                e.samples,
                topics.join(", ")
            );
            ExitCode::from(exit::OK)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
