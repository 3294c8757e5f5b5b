//! The FMU's own log messages. The `fmi` crate forwards an FMU's logger callback to the `log`
//! crate; this logger keeps the last few so a failing call can show what the FMU said (e.g. a
//! wrong GUID), instead of dropping them.

use std::collections::VecDeque;
use std::sync::Mutex;

/// Messages kept (the newest), and the longest kept message, in characters.
const KEPT: usize = 8;
const LONGEST: usize = 400;

struct FmuLog {
    messages: Mutex<VecDeque<String>>,
}

static LOG: FmuLog = FmuLog {
    messages: Mutex::new(VecDeque::new()),
};

impl log::Log for FmuLog {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::Level::Info
    }

    fn log(&self, record: &log::Record) {
        // The fmi crate logs an FMU's messages under module path "logger" (FMI 2) or "fmu"
        // (FMI 3); its own errors under "fmi::...".
        let module = record.module_path().unwrap_or("");
        let from_fmu = module == "logger" || module == "fmu";
        if !(from_fmu || (module.starts_with("fmi") && record.level() <= log::Level::Warn)) {
            return;
        }
        let mut text = format!("[{}] {}", record.level(), record.args());
        if let Some((cut, _)) = text.char_indices().nth(LONGEST) {
            text.truncate(cut);
            text.push('…');
        }
        let Ok(mut messages) = self.messages.lock() else {
            return;
        };
        if messages.len() == KEPT {
            messages.pop_front();
        }
        messages.push_back(text);
    }

    fn flush(&self) {}
}

/// Installs the logger (once per process; a no-op if another `log` logger was set first).
pub fn install() {
    if log::set_logger(&LOG).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
}

/// What the FMU said since the last call, oldest first, joined; None if nothing.
pub fn take() -> Option<String> {
    let mut messages = LOG.messages.lock().ok()?;
    if messages.is_empty() {
        return None;
    }
    let said: Vec<String> = messages.drain(..).collect();
    Some(said.join(" | "))
}

/// `detail`, followed by what the FMU said, if it said anything.
pub fn with_fmu_log(detail: String) -> String {
    match take() {
        Some(said) => format!("{detail}; the FMU logged: {said}"),
        None => detail,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fmus_messages_are_kept_bounded_and_taken_once() {
        install();
        let record = |msg: &str| {
            log::logger().log(
                &log::Record::builder()
                    .args(format_args!("{msg}"))
                    .level(log::Level::Error)
                    .module_path(Some("logger"))
                    .build(),
            )
        };
        take();
        for i in 0..20 {
            record(&format!("message {i}"));
        }
        record(&"x".repeat(1000));
        let said = take().unwrap();
        assert!(said.starts_with("[ERROR] message 13 |"), "{said}");
        assert!(
            said.ends_with("…") && said.len() < 8 * (LONGEST + 20),
            "{said}"
        );
        assert_eq!(take(), None);
        assert_eq!(with_fmu_log("failed".into()), "failed");
    }
}
