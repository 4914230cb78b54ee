//! SIGINT / SIGTERM → a stop flag the main loop polls, so the program stops its
//! motors and flushes the NV store instead of dying mid-write.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Registers SIGINT and SIGTERM to set the returned flag.
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let f = Arc::clone(&flag);
        // SAFETY: the action only stores to an atomic, which is async-signal-safe
        // (no allocation, no locks); `f` lives as long as the registration.
        unsafe {
            signal_hook_registry::register(signal, move || f.store(true, Ordering::Relaxed))?;
        }
    }
    Ok(flag)
}
