//! The FMU's own log messages. The `fmi` crate forwards an FMU's logger callback to the `log`
//! crate; this logger keeps the last few so a failing call can show what the FMU said (e.g. a
//! wrong GUID), instead of dropping them. [`mirror_to`] also writes every message to the run's
//! log file, one line each, up to [`MIRRORED_MAX`] lines.

use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::sync::{Mutex, OnceLock};

/// Messages kept (the newest), and the longest kept message, in characters.
const KEPT: usize = 8;
const LONGEST: usize = 400;

/// Lines a mirror file takes at most; one more says the rest were dropped.
pub const MIRRORED_MAX: u64 = 10_000;

struct Mirror {
    file: std::fs::File,
    lines: u64,
}

static MIRROR: OnceLock<Mutex<Mirror>> = OnceLock::new();

/// Writes every message the FMU logs from now on to `path` as well (created or truncated), for
/// the run's log. Once per process: a second call is refused.
pub fn mirror_to(path: &Path) -> std::io::Result<()> {
    install();
    let file = std::fs::File::create(path)?;
    MIRROR
        .set(Mutex::new(Mirror { file, lines: 0 }))
        .map_err(|_| std::io::Error::other("the FMU log is mirrored already"))
}

fn mirror(text: &str) {
    let Some(Ok(mut m)) = MIRROR.get().map(Mutex::lock) else {
        return;
    };
    m.lines += 1;
    let _ = match m.lines {
        n if n <= MIRRORED_MAX => writeln!(m.file, "{text}"),
        n if n == MIRRORED_MAX + 1 => writeln!(m.file, "[hil] further FMU messages dropped"),
        _ => Ok(()),
    };
}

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
        mirror(&text);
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

    #[test]
    fn a_mirror_takes_every_message_up_to_its_bound_then_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fmu.log");
        mirror_to(&path).unwrap();
        assert!(mirror_to(&path).is_err(), "once per process");
        for i in 0..MIRRORED_MAX + 5 {
            log::logger().log(
                &log::Record::builder()
                    .args(format_args!("said {i}"))
                    .level(log::Level::Warn)
                    .module_path(Some("fmu"))
                    .build(),
            );
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len() as u64, MIRRORED_MAX + 1);
        assert_eq!(lines[0], "[WARN] said 0");
        assert_eq!(
            lines[lines.len() - 2],
            format!("[WARN] said {}", MIRRORED_MAX - 1)
        );
        assert_eq!(lines[lines.len() - 1], "[hil] further FMU messages dropped");
    }
}
