//! Outrider base-station daemon: the IO around the sans-IO core in
//! `base_core` — the tokio runtime (serial and UDP links, the operator's
//! stdin and control socket, console lines, the journal file) and the CLI.
//!
//! - [`runtime`]: `base_daemon run`, which drives one `base_core::station::Station`.
//! - [`cli`]: the subcommands `validate`, `eval`, `run` and `journal`.
pub mod cli;
pub mod runtime;
