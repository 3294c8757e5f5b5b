//! The errors of the calls into an instance, one enum per operation: [`CallError`] for one FMI
//! call (set, get, setup, reset), [`StepError`] for a step or an initialization (a Model Exchange
//! FMU's integration and event iteration run inside both). Opening is
//! [`OpenError`](crate::OpenError), mapping [`VariableError`](crate::VariableError). Their texts
//! are the messages the bench prints.

/// One FMI call that did not succeed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CallError {
    /// The FMU returned an error status (the `fmi` crate's account of it).
    #[error("{0}")]
    Status(String),
    /// The FMU discarded the call (FMI 2 `fmi2GetEventIndicators` and the like).
    #[error("{0} discarded")]
    Discarded(&'static str),
    /// FMI 2.0 has no Float32 variables.
    #[error("FMI 2.0 has no Float32 variables")]
    NoFloat32,
}

/// A step (Co-Simulation `doStep`, or the Model Exchange integration over a period) or an
/// initialization that did not succeed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// One of its FMI calls failed.
    #[error(transparent)]
    Call(#[from] CallError),
    /// The FMU asked to terminate the simulation.
    #[error("the FMU asked to terminate")]
    Terminated,
    /// The event iteration asked for new discrete states this many rounds running.
    #[error("the event iteration did not end in {0} rounds")]
    Unsettled(u32),
    /// Events came faster than the integrator may handle inside one step.
    #[error("more than {max} events inside one step at t = {t} s")]
    TooManyEvents {
        /// The most events one step handles.
        max: u32,
        /// Where the integrator stood, s.
        t: f64,
    },
}

/// An `fmi` crate error as a [`CallError::Status`].
pub(crate) fn status<E: std::fmt::Debug>(e: E) -> CallError {
    CallError::Status(format!("{e:?}"))
}
