//! Command-line front ends, one module per subcommand. Each exposes `Args`
//! (clap derive) and `main(Args) -> ExitCode`; `src/main.rs` only dispatches.
pub mod eval;
pub mod generate;
pub mod journal;
pub mod run;
pub mod validate;
