//! Ctrl-C (and SIGTERM) for the CLI: the first stops the run between two steps, so that its
//! log is finished as interrupted and its results are written; a second ends the process at
//! once (exit code 130), leaving the log's `.part` with every flushed episode.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate as rfx;

/// The interrupt flag, set by the signal handlers.
#[derive(Clone)]
pub struct Interrupt(Arc<AtomicBool>);

impl Interrupt {
    /// Installs the handlers.
    pub fn install() -> rfx::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // In this order: the shutdown fires only when the flag was already set.
            signal_hook::flag::register_conditional_shutdown(signal, 130, flag.clone())?;
            signal_hook::flag::register(signal, flag.clone())?;
        }
        Ok(Interrupt(flag))
    }

    /// An [`rfx_core::Error::Interrupted`] once a signal came.
    pub fn check(&self) -> rfx_core::Result<()> {
        if self.0.load(Ordering::Relaxed) {
            return Err(rfx_core::Error::Interrupted {
                reason: "Ctrl-C or SIGTERM (a second one quits at once)".into(),
            });
        }
        Ok(())
    }
}
