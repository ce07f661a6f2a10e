//! Ctrl-C for the command-line programs: SIGINT (and SIGTERM) set one
//! [`Cancel`] flag that every run of the process reads between steps, so a
//! run stops within a step and writes what it has; the programs then exit
//! with [`EXIT_INTERRUPTED`]. Child processes (agents of a run over Zenoh)
//! are passed the interrupt ([`forward`]) and write their parts.

use crate::Cancel;
use std::process::Child;
use std::sync::OnceLock;

/// The exit status of a program stopped by SIGINT (128 + 2, the shells' convention).
pub const EXIT_INTERRUPTED: u8 = 130;

static FLAG: OnceLock<Cancel> = OnceLock::new();

/// The process's interrupt flag; the first call installs the handler.
/// Where no handler can be installed the flag is never set, and Ctrl-C
/// ends the process as it would without one.
pub fn flag() -> Cancel {
    FLAG.get_or_init(|| {
        let cancel = Cancel::new();
        let set = cancel.clone();
        if let Err(e) = ctrlc::set_handler(move || set.cancel()) {
            eprintln!("warning: Ctrl-C stops the program at once, without writing its records: {e}");
        }
        cancel
    })
    .clone()
}

/// Whether the process was interrupted.
pub fn interrupted() -> bool {
    FLAG.get().is_some_and(Cancel::is_cancelled)
}

/// Passes an interrupt to `child` (SIGINT on Unix, so that it writes what
/// it has; elsewhere it is stopped).
pub fn forward(child: &mut Child) {
    #[cfg(unix)]
    {
        if let Ok(pid) = libc::pid_t::try_from(child.id()) {
            // SAFETY: kill(2) with a process id we started and a valid signal number.
            unsafe { libc::kill(pid, libc::SIGINT) };
        }
    }
    #[cfg(not(unix))]
    {
        let _ = child.kill();
    }
}
