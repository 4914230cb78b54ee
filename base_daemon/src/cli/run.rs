//! `base_daemon run` (under construction).
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn main(_args: Args) -> ExitCode {
    eprintln!("base_daemon run: not available in this build yet");
    ExitCode::from(2)
}
