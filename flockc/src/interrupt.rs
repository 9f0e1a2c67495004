//! The process's one Ctrl-C handler, installed by `main` before any command runs.
//!
//! Ctrl-C, in order of precedence:
//! 1. cancels a model request in progress (the REPL's, see [`cancel_requests_with`]);
//! 2. presses the stop button of a flight through a back end, which lands the drones (a
//!    second press stops their motors) instead of leaving them without setpoints;
//! 3. otherwise removes the temporary files of unfinished outputs and ends `flockc` with
//!    status 130, as an interrupted shell command does.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// While the first flag is set, Ctrl-C sets the second instead of stopping `flockc`.
static REQUEST: Mutex<Option<(Arc<AtomicBool>, Arc<AtomicBool>)>> = Mutex::new(None);

/// Installs the handler. Does nothing if one is installed already.
pub fn install() {
    let _ = ctrlc::set_handler(on_interrupt);
}

/// From now on, Ctrl-C while `busy` is set sets `cancel` (and stops nothing).
pub fn cancel_requests_with(busy: Arc<AtomicBool>, cancel: Arc<AtomicBool>) {
    *REQUEST.lock().unwrap_or_else(PoisonError::into_inner) = Some((busy, cancel));
}

fn on_interrupt() {
    let request = REQUEST
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone();
    if let Some((busy, cancel)) = request
        && busy.load(Ordering::SeqCst)
    {
        cancel.store(true, Ordering::SeqCst);
        return;
    }
    if crate::cmd::live::stop_active_flight() {
        return;
    }
    crate::output::remove_temporaries();
    std::process::exit(130);
}
