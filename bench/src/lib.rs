//! The `hil` tool's library. `hil` (src/bin/hil.rs) is a six-line main over [`cli::main`].
//!
//! | module | what | `hil` command |
//! |---|---|---|
//! | [`cli`] | the command line: flags, and per command the calls and what they print | all |
//! | [`setup`] | a scenario made concrete: plant, W(0), controller ([`ResolvedScenario`]) | all |
//! | [`simulate`] | the offline closed loop: the in-process seam of the plant path | `simulate`, `margin` |
//! | [`offline`] | an offline run's recording, summary and plots | `simulate` |
//! | [`budget`] | the delay budget: analytic margin, simulated maximum delay (growth-rate bisection) | `margin` |
//! | [`controller_gain`] | a controller FMU's gain K by finite differences, for the analytic margin | `margin` |
//! | [`bisection`] | the search's rounds, and a pool of probe workers judging ahead of them | `margin` |
//! | [`step_experiment`] | the rig's step experiment and its least-squares fit beside Table 3-2 | `identify` |
//! | [`timeline`] | the stage timeline of a two-stage rig run | `simulate`, `run` |
//! | [`live`] | a two-process HIL run: claim the folder, spawn, supervise, collect | `run` |
//! | [`recorded`] | reading a run's own files back, bounded in memory | `run`, `check` |
//! | [`report`] | report.json: derive, check, judge, print | `run`, `check` |
//! | [`rejudge`] | `hil check`: a stored run folder judged again under the command line's limits | `check` |
//! | [`check`] | the report rebuilt from trajectory.csv's rows, every disagreement named | `check` |
//! | [`signature`] | signature.json: an HMAC-SHA256 over every file of a run folder | `run --sign-key`, `check --key` |
//! | [`sweep_delay`] | the live maximum delay by bisection | `sweep-delay` |
//! | [`budget_file`] | a lock-step sweep's budget, tied to its scenario and controller | `sweep-delay`, `run --budget` |
//! | [`open_loop`] | an FMU driven by the scenario's input signal | `run --open-loop` |
//! | [`fmu_build`] | packing the project's own FMUs | `fmu build` |
//! | [`sweep`] | robustness maps: the scenario over a grid of its keys, each point measured | `sweep` |
//! | [`poisson`] | the 95 % interval of a forecast from a few late periods | `run`, `check` |
//! | [`host_check`] | qualifying the machine for a loop period: wake-up latency per CPU, host setup | `host-check` |
//! | [`plot`] | the budget, latency and trajectory figures (SVG, PNG) | all that record |
#![warn(missing_docs)]

pub mod bisection;
pub mod budget;
pub mod budget_file;
pub mod check;
pub mod ci_report;
pub mod cli;
pub mod controller_gain;
pub mod export;
pub mod fmu_build;
pub mod host_check;
pub mod live;
pub mod offline;
pub mod open_loop;
pub mod plot;
pub mod poisson;
pub mod recorded;
pub mod rejudge;
pub mod replay;
pub mod replay_record;
pub mod report;
pub mod setup;
pub mod signature;
pub mod simulate;
pub mod step_experiment;
pub mod sweep;
pub mod sweep_delay;
pub mod timeline;

pub use setup::{ResolvedScenario, SetupError};
pub use simulate::{LoopOptions, LoopOutcome, Trajectory};
