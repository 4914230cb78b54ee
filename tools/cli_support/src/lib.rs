//! What every Outrider program (`base_daemon`, `hil_sim`, `agent_fw`,
//! `tools`, `fwimage`, `linkdump`) shares on its command line, so that none
//! of them copies it:
//!
//! - [`init_tracing`]: logs through `tracing` on stderr, filtered by
//!   `RUST_LOG` ([`DEFAULT_FILTER`] when unset or invalid). Stdout stays for
//!   a program's results.
//! - [`parse`]: `C::parse()`, except that `PROGRAM --generate KIND [--out-dir
//!   DIR]` (first argument) writes the program's man page or a shell
//!   completion, made from its clap definition ([`assets`]), and exits.
//! - [`assets::shell_assets`]: runs `--generate all` of every program
//!   ([`PROGRAMS`]) into one directory (`tools shell-assets`).
//!
//! Std only: the `no_std` firmware core never depends on it (only the
//! `agent_fw` program, behind its `std` feature).

pub mod assets;
pub mod units;

use std::ffi::OsString;

pub use assets::{Asset, GenerateError, generate, generate_all};

/// The `RUST_LOG` filter of every program when the variable is unset (or
/// does not parse): `info`.
pub const DEFAULT_FILTER: &str = "info";

/// Every Outrider program with a clap command line, as its binary is named.
pub const PROGRAMS: &[&str] = &[
    "base_daemon",
    "hil_sim",
    "agent_fw",
    "tools",
    "fwimage",
    "linkdump",
];

/// The first argument that turns any program into its own asset generator.
pub const GENERATE_FLAG: &str = "--generate";

/// Sets up `tracing` for a program: events on stderr (ANSI colours only on a
/// terminal), filtered by `RUST_LOG`, else by [`DEFAULT_FILTER`]. A second
/// call (or a subscriber set up already) is a no-op.
pub fn init_tracing() {
    use std::io::IsTerminal;
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
}

/// Parses the program's command line as `C::parse()` does, except
/// `PROGRAM --generate KIND [--out-dir DIR]`, which writes the asset (see
/// [`Asset`]; `all` needs `--out-dir`) and exits: 0 when written, 1 when
/// writing failed, 2 on a usage error.
pub fn parse<C: clap::Parser>() -> C {
    let args: Vec<OsString> = std::env::args_os().collect();
    if args.get(1).is_some_and(|a| a == GENERATE_FLAG) {
        let code = match assets::generate_main(C::command(), &args[2..]) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("{}: {e}", C::command().get_name());
                e.exit_code()
            }
        };
        std::process::exit(code);
    }
    C::parse()
}
