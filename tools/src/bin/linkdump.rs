//! `linkdump --key KEYFILE [CAPTURE]`: decode a captured Outrider radio byte
//! stream (raw file, or hex/raw on stdin when CAPTURE is omitted or `-`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use tools::linkdump;

/// Decode a captured Outrider link byte stream and count rejected frames by reason.
#[derive(Parser, Debug)]
#[command(name = "linkdump", version)]
struct Args {
    /// Link key file: 64 hex digits or 32 raw bytes, readable by its owner only (0600).
    #[arg(long, short)]
    key: PathBuf,
    /// Capture file (raw bytes or hex text); stdin when omitted or `-`.
    capture: Option<PathBuf>,
}

fn run(args: &Args) -> Result<(), linkdump::LinkdumpError> {
    let key = linkdump::load_key(&args.key)?;
    let stream = linkdump::read_capture(args.capture.as_deref())?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    linkdump::dump(&key, &stream, &mut out)?;
    std::io::Write::flush(&mut out)?;
    Ok(())
}

fn main() -> ExitCode {
    let args = outrider_cli::parse::<Args>();
    outrider_cli::init_tracing();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("linkdump: {e}");
            ExitCode::FAILURE
        }
    }
}
