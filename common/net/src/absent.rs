//! The link's two ends in a build without the `zenoh` feature (`make run` builds so): opening
//! either says so ([`NetError::Unavailable`]); nothing else can be reached.

use std::time::Duration;

use hil_wire::link::{Command, PlantSample, RunInfo};

use crate::{Malformed, NetError, NetOptions, Presence};

/// No value: an end that cannot be opened.
enum Never {}

/// The plant's end (absent from this build).
pub struct PlantNet {
    /// Payloads of the wrong size on the command key, skipped.
    pub malformed: Malformed,
    never: Never,
}

impl PlantNet {
    /// Refuses: this build has no zenoh.
    pub fn open(_: &NetOptions, _: &str, _: &RunInfo) -> Result<Self, NetError> {
        Err(NetError::Unavailable)
    }

    /// Unreachable.
    pub fn controller(&mut self) -> Presence {
        match self.never {}
    }

    /// Unreachable.
    pub fn subscribed(&self) -> bool {
        match self.never {}
    }

    /// Unreachable.
    pub fn send(&self, _: &PlantSample) -> Result<(), NetError> {
        match self.never {}
    }

    /// Unreachable.
    pub fn receive(&mut self) -> Result<Option<Command>, NetError> {
        match self.never {}
    }

    /// Unreachable.
    pub fn id(&self) -> String {
        match self.never {}
    }
}

/// The controller's end (absent from this build).
pub struct ControllerNet {
    /// Payloads of the wrong size on the sample key, skipped.
    pub malformed: Malformed,
    never: Never,
}

impl ControllerNet {
    /// Refuses: this build has no zenoh.
    pub fn open(_: &NetOptions, _: &str, _: u32) -> Result<Self, NetError> {
        Err(NetError::Unavailable)
    }

    /// Unreachable.
    pub fn run_info(&self, _: Duration) -> Result<Option<RunInfo>, NetError> {
        match self.never {}
    }

    /// Unreachable.
    pub fn plant(&mut self) -> Presence {
        match self.never {}
    }

    /// Unreachable.
    pub fn receive(&mut self) -> Result<Option<PlantSample>, NetError> {
        match self.never {}
    }

    /// Unreachable.
    pub fn receive_timeout(&mut self, _: Duration) -> Result<Option<PlantSample>, NetError> {
        match self.never {}
    }

    /// Unreachable.
    pub fn send(&self, _: &Command) -> Result<(), NetError> {
        match self.never {}
    }
}
