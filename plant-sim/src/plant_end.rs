//! An end the plant causes: an FMU that calls `exit` or crashes inside a plant call is named
//! as the FMU's, not taken for one of plant-sim's own exit codes. Its words go to stderr and
//! [`FILE`], and the recorder is left [`GRACE`] to write the rows that reached it before the
//! process goes: with [`FMU_EXITED`] after an `exit`, by the same signal after a crash.
//!
//! Whether an end is the plant's is the watchdog's to say ([`Watchdog::in_call`]): only an
//! end inside a plant call is. plant-sim's own exits happen outside one (or are the watchdog's).

use std::ffi::{c_int, c_void, CString};
use std::io::Write;
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::sync::OnceLock;
use std::time::Duration;

use crate::watchdog::Watchdog;

/// The file the plant's end leaves in the run folder.
pub const FILE: &str = "plant-fmu-ended.txt";

/// plant-sim's exit code when its FMU called `exit` inside a plant call, whatever code it gave.
pub const FMU_EXITED: i32 = 5;

/// How long the recorder gets to write the rows that reached it (three of its flushes).
pub const GRACE: Duration = Duration::from_millis(300);

/// The crash signals named as the plant's.
const CRASHES: [c_int; 5] = [
    libc::SIGSEGV,
    libc::SIGBUS,
    libc::SIGILL,
    libc::SIGFPE,
    libc::SIGABRT,
];

struct Guard {
    watchdog: Watchdog,
    file: CString,
    /// The actions replaced, in [`CRASHES`] order (Rust's stack-overflow handler among them).
    previous: [libc::sigaction; CRASHES.len()],
}

static GUARD: OnceLock<Guard> = OnceLock::new();

extern "C" {
    /// glibc's `on_exit(3)`: like `atexit`, with the exit status.
    fn on_exit(function: extern "C" fn(c_int, *mut c_void), arg: *mut c_void) -> c_int;
}

/// Watches for the plant's end for the rest of the process. Once only; later calls do nothing.
pub fn install(watchdog: &Watchdog, out: &Path) {
    let Ok(file) = CString::new(out.join(FILE).as_os_str().as_bytes()) else {
        return;
    };
    // SAFETY: a zeroed sigaction is a valid out-parameter; sigaction only reads `sig`.
    let mut previous: [libc::sigaction; CRASHES.len()] = unsafe { std::mem::zeroed() };
    for (sig, old) in CRASHES.iter().zip(previous.iter_mut()) {
        // SAFETY: reading the current action into a valid struct.
        unsafe { libc::sigaction(*sig, std::ptr::null(), old) };
    }
    let guard = Guard {
        watchdog: watchdog.clone(),
        file,
        previous,
    };
    if GUARD.set(guard).is_err() {
        return;
    }
    // SAFETY: `exited` is a valid `extern "C"` handler for the process's life.
    unsafe { on_exit(exited, std::ptr::null_mut()) };
    for sig in CRASHES {
        // SAFETY: a zeroed sigaction with a handler, flags and an empty mask is valid; the
        // handler only does async-signal-safe work but for formatting into a stack buffer.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = crashed as *const () as usize;
            action.sa_flags = libc::SA_SIGINFO | libc::SA_ONSTACK | libc::SA_RESETHAND;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// `exit` was called: inside a plant call, the FMU's end, said and given [`FMU_EXITED`].
extern "C" fn exited(status: c_int, _: *mut c_void) {
    let Some(guard) = GUARD.get() else { return };
    let Some((call, t)) = guard.watchdog.in_call() else {
        return;
    };
    let message = format!(
        "the plant's FMU called exit({status}) inside {call} at t = {t} s: the process ended \
         there (exit code {FMU_EXITED}), not by plant-sim"
    );
    eprintln!("plant-sim: {message}");
    let path = Path::new(std::ffi::OsStr::from_bytes(guard.file.as_bytes()));
    let _ = std::fs::write(path, message + "\n");
    std::thread::sleep(GRACE);
    // SAFETY: ends the process at once, as exit was about to.
    unsafe { libc::_exit(FMU_EXITED) }
}

/// A crash signal: inside a plant call, said (without allocating), left to the recorder for
/// [`GRACE`], and taken by the default action (the process ends by this signal, even after a
/// `raise`); outside one, handed to the previous action as if this handler were not there.
extern "C" fn crashed(sig: c_int, _: *mut libc::siginfo_t, _: *mut c_void) {
    let Some(guard) = GUARD.get() else { return };
    let index = CRASHES.iter().position(|&s| s == sig).unwrap_or(0);
    let mut then = guard.previous[index];
    if let Some((call, t)) = guard.watchdog.in_call() {
        say_crash(guard, sig, call, t);
        std::thread::sleep(GRACE);
        then.sa_sigaction = libc::SIG_DFL;
    }
    // SAFETY: `then` is a valid action; the raised signal stays pending (blocked in this
    // handler) until it returns, and that action takes it.
    unsafe {
        libc::sigaction(sig, &then, std::ptr::null_mut());
        libc::raise(sig);
    }
}

/// The crash, to stderr and [`FILE`], with async-signal-safe calls only (the text is
/// formatted into a stack buffer).
fn say_crash(guard: &Guard, sig: c_int, call: &str, t: f64) {
    let mut buf = [0u8; 512];
    let mut text = std::io::Cursor::new(&mut buf[..]);
    let _ = writeln!(
        text,
        "the plant's FMU crashed (signal {sig}, {}) inside {call} at t = {t} s",
        signal_name(sig)
    );
    let len = text.position() as usize;
    let said = &buf[..len];
    // SAFETY: write, open and close are async-signal-safe; the buffers outlive the calls.
    unsafe {
        let prefix = b"plant-sim: ";
        libc::write(2, prefix.as_ptr().cast(), prefix.len());
        libc::write(2, said.as_ptr().cast(), said.len());
        let flags = libc::O_WRONLY | libc::O_CREAT | libc::O_TRUNC | libc::O_CLOEXEC;
        let fd = libc::open(guard.file.as_ptr(), flags, 0o644);
        if fd >= 0 {
            libc::write(fd, said.as_ptr().cast(), said.len());
            libc::close(fd);
        }
    }
}

/// The signal's usual name, for the message.
pub fn signal_name(sig: c_int) -> &'static str {
    match sig {
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGBUS => "SIGBUS",
        libc::SIGILL => "SIGILL",
        libc::SIGFPE => "SIGFPE",
        libc::SIGABRT => "SIGABRT",
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        _ => "a signal",
    }
}
