//! The base station's live web console for a lockstep run (`hil_sim run
//! --console ADDR`): the same console the daemon serves (`base_console`), fed
//! by the run's monitor and taking operator commands between ticks, so a
//! simulated mission is watched and commanded exactly as a real one.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::{Arc, Mutex};

use base_console::{Console, ConsoleConfig, ConsoleError};
use base_core::coordinator::OperatorCommand;
use base_core::graph::Mission;

use crate::lockstep::{OperatorInbox, RunSettings};

/// A console serving on its own thread; it stops when the last clone goes.
#[derive(Clone)]
pub struct LiveConsole {
    console: Arc<Mutex<Console>>,
    addr: SocketAddr,
}

impl LiveConsole {
    /// Binds `addr` (a token file is required off loopback) and serves the
    /// console of `mission`; its sink and command inbox go into `settings`.
    pub fn attach(
        addr: SocketAddr,
        token_file: Option<&Path>,
        mission: &Mission,
        settings: &mut RunSettings,
    ) -> Result<LiveConsole, ConsoleError> {
        let (console, sink) = Console::spawn(ConsoleConfig::new(addr, token_file)?, mission)?;
        let live = LiveConsole {
            addr: console.local_addr(),
            console: Arc::new(Mutex::new(console)),
        };
        settings.sinks.push(Box::new(sink));
        settings.operator = Some(Box::new(live.clone()));
        Ok(live)
    }

    /// The address it serves on (the real port when asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// `http://ADDR/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }
}

impl OperatorInbox for LiveConsole {
    fn poll(&mut self, apply: &mut dyn FnMut(OperatorCommand) -> Result<(), String>) {
        let Ok(mut console) = self.console.lock() else {
            return;
        };
        while let Ok(c) = console.commands().try_recv() {
            let r = apply(c.command);
            c.answer(r);
        }
    }
}
