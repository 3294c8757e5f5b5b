//! On-line adaptive TS-type fuzzy neural network (FNN) controller: the algorithms, with no IPC
//! and no CLI (the `controller` crate is the process around them).
//!
//! Module names follow the thesis:
//!
//! | module | what | thesis |
//! |---|---|---|
//! | [`fuzzy`] | membership grid μ_i(x) | eq. 1-3 |
//! | [`model`] | rule models and inference A_f, B_f | eq. 2, 11, 12 |
//! | [`identify`] | least-squares W(0) | eq. 5-7 |
//! | [`train`] | dynamic optimal training | eq. 13-20 |
//! | [`place`] | pole placement K | section 2.3 |
//! | [`adapt`] | the adaptive rule: train, place, command | section 2.3 |
//! | [`margin`] | analytic delay margin | future work of chapter 4 |
//! | [`sense`] | the rig's state estimator from its encoder | SPEC 3 |
//! | [`swing_up`] | stage 1 of the rig experiment | section 3.2 |
//! | [`law`] | the interface the loop drives ([`LoopController`]) | — |
//! | [`stage`] | a staged run's timeline | — |
//! | [`config`] | [`ControllerConfig`]: what a controller is built from | — |
//! | [`dispatch`] | [`build`]: the state count picks the monomorphized controller | — |
//!
//! The per-sample path ([`LoopController::step`]) allocates nothing.
//!
//! ```
//! use fnn::FuzzyGrid;
//! // Two operating points per state of a 2-state plant: 4 rules.
//! let grid = FuzzyGrid::new(vec![vec![-1.0, 1.0], vec![-1.0, 1.0]]).unwrap();
//! assert_eq!(grid.rules(), 4);
//! ```

#![warn(missing_docs)]

pub mod adapt;
pub mod config;
pub mod dispatch;
pub mod fuzzy;
pub mod identify;
pub mod law;
pub mod margin;
pub mod model;
pub mod place;
pub mod sense;
pub mod stage;
pub mod swing_up;
pub mod train;

pub use adapt::{AdaptiveController, ControlLaw, TrainInput};
pub use config::{BuildError, ControllerConfig};
pub use dispatch::build;
pub use fuzzy::FuzzyGrid;
pub use identify::{IdentifyError, Kinematic, Measurement};
pub use law::{ControllerStats, LawError, LoopController, Observation};
pub use margin::{delay_margin, DelayMargin};
pub use model::{Fnn, LocalModel};
pub use place::{DesiredPoles, PlaceError, Placer};
pub use train::{StepWeighting, TrainConfig};

/// Largest state dimension the runtime dispatch in [`build`] supports (the bench's one
/// bound, from `hil-core`).
pub use hil_core::MAX_STATES;

/// Inputs for the bit-for-bit tests of the n = 2 paths against nalgebra's: mostly ordinary
/// magnitudes from 1e-3 to 1e3 of either sign, one in eight an awkward value (signed zeros,
/// ±1, a subnormal, huge), reproducibly from `seed`.
#[cfg(test)]
pub(crate) fn test_values(seed: u64, count: usize) -> Vec<f64> {
    const AWKWARD: [f64; 8] = [0.0, -0.0, 1.0, -1.0, 1e-310, -1e300, 1e300, 2.5];
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    (0..count)
        .map(|_| {
            let bits = next();
            if bits % 8 == 0 {
                return AWKWARD[(bits >> 8) as usize % AWKWARD.len()];
            }
            let unit = (bits >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            unit * 10f64.powi((bits >> 3) as i32 % 7 - 3)
        })
        .collect()
}
