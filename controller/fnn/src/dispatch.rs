//! Runtime dispatch: the state count, known only at run time, picks the monomorphized controller
//! ([`build`]), and [`with_states!`](crate::with_states) binds it for any other generic code.

use crate::adapt::AdaptiveController;
use crate::config::{BuildError, ControllerConfig};
use crate::law::LoopController;
use crate::swing_up::Staged;

/// Calls `$body` with `N` bound to the runtime state count `$n` (1 to [`crate::MAX_STATES`]).
#[macro_export]
macro_rules! with_states {
    ($n:expr, $N:ident => $body:expr, else $fallback:expr) => {
        match $n {
            1 => {
                const $N: usize = 1;
                $body
            }
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            _ => $fallback,
        }
    };
}

/// Builds the controller for the state count the configuration implies.
pub fn build(config: &ControllerConfig) -> Result<Box<dyn LoopController>, BuildError> {
    if config.estimator.is_some() || config.swing_up.is_some() {
        let inner = ControllerConfig {
            estimator: None,
            swing_up: None,
            u_limit: None,
            ..config.clone()
        };
        return Ok(Box::new(Staged::new(
            build(&inner)?,
            config.estimator,
            config.swing_up,
            config.u_limit,
        )));
    }
    let states = config.operating_points.len();
    with_states!(states, N => Ok(Box::new(AdaptiveController::<N>::new(config)?)),
        else Err(BuildError::StateCount { states, max: crate::MAX_STATES }))
}
