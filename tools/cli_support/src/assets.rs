//! Shell completions and man pages, made from a program's clap definition
//! when asked (`PROGRAM --generate KIND`), never checked in: they cannot go
//! stale, and every program offers the same kinds the same way.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command as Process;

use clap::{Command, CommandFactory, Parser, ValueEnum};
use clap_complete::Shell;

/// What `--generate` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Asset {
    /// The man page (roff), section 1.
    Man,
    CompleteBash,
    CompleteZsh,
    CompleteFish,
    CompletePowershell,
    CompleteElvish,
    /// Every kind above, into `--out-dir` (with a man page per subcommand).
    All,
}

impl Asset {
    /// The single kinds `All` stands for.
    pub const EACH: [Asset; 6] = [
        Asset::Man,
        Asset::CompleteBash,
        Asset::CompleteZsh,
        Asset::CompleteFish,
        Asset::CompletePowershell,
        Asset::CompleteElvish,
    ];

    fn shell(self) -> Option<Shell> {
        match self {
            Asset::CompleteBash => Some(Shell::Bash),
            Asset::CompleteZsh => Some(Shell::Zsh),
            Asset::CompleteFish => Some(Shell::Fish),
            Asset::CompletePowershell => Some(Shell::PowerShell),
            Asset::CompleteElvish => Some(Shell::Elvish),
            Asset::Man | Asset::All => None,
        }
    }
}

/// Why an asset was not written.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("{0}")]
    Usage(String),
    #[error("writing {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("no `{program}` program at {} (build the workspace first: cargo build)", path.display())]
    MissingProgram { program: String, path: PathBuf },
    #[error("`{program} --generate all` failed ({status}): {stderr}")]
    ProgramFailed {
        program: String,
        status: String,
        stderr: String,
    },
}

impl GenerateError {
    /// The exit status of a program whose `--generate` failed: 2 for a usage
    /// error (as clap's), else 1.
    pub fn exit_code(&self) -> i32 {
        match self {
            GenerateError::Usage(_) => 2,
            _ => 1,
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> GenerateError + '_ {
    move |source| GenerateError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes one asset of `cmd` (not `All`) to `out`.
pub fn generate(mut cmd: Command, what: Asset, out: &mut dyn Write) -> Result<(), GenerateError> {
    let stdout = Path::new("<stdout>");
    match (what, what.shell()) {
        (_, Some(shell)) => {
            let name = cmd.get_name().to_string();
            clap_complete::generate(shell, &mut cmd, name, out);
            Ok(())
        }
        (Asset::Man, _) => clap_mangen::Man::new(cmd)
            .render(out)
            .map_err(io_err(stdout)),
        (_, None) => Err(GenerateError::Usage(
            "`all` writes several files: give --out-dir DIR".into(),
        )),
    }
}

/// Writes one asset of `cmd` into `dir` under its conventional name (for
/// `All`: every kind, and a man page per subcommand); returns the files.
pub fn generate_to(cmd: Command, what: Asset, dir: &Path) -> Result<Vec<PathBuf>, GenerateError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let name = cmd.get_name().to_string();
    match (what, what.shell()) {
        (_, Some(shell)) => {
            let mut cmd = cmd;
            clap_complete::generate_to(shell, &mut cmd, name, dir)
                .map(|p| vec![p])
                .map_err(io_err(dir))
        }
        (Asset::Man, _) => clap_mangen::Man::new(cmd)
            .generate_to(dir)
            .map(|p| vec![p])
            .map_err(io_err(dir)),
        (_, None) => generate_all(cmd, dir),
    }
}

/// Every asset of `cmd` into `dir`: the completions for every shell, the man
/// page, and one man page per subcommand (`NAME-SUB.1`).
pub fn generate_all(cmd: Command, dir: &Path) -> Result<Vec<PathBuf>, GenerateError> {
    let mut files = Vec::new();
    for what in Asset::EACH.into_iter().filter(|a| *a != Asset::Man) {
        files.extend(generate_to(cmd.clone(), what, dir)?);
    }
    clap_mangen::generate_to(cmd, dir).map_err(io_err(dir))?;
    let mut pages: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io_err(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "1"))
        .collect();
    pages.sort();
    files.extend(pages);
    Ok(files)
}

/// The arguments after `--generate`.
#[derive(Parser, Debug)]
struct GenerateArgs {
    /// What to write.
    #[arg(value_enum)]
    kind: Asset,
    /// Write into this directory (conventional file names) instead of stdout.
    #[arg(long, value_name = "DIR")]
    out_dir: Option<PathBuf>,
}

/// `PROGRAM --generate KIND [--out-dir DIR]` for the program `cmd` describes;
/// `args` are those after `--generate`.
pub(crate) fn generate_main(cmd: Command, args: &[OsString]) -> Result<(), GenerateError> {
    let usage = GenerateArgs::command().bin_name(format!("{} --generate", cmd.get_name()));
    let matches = usage
        .try_get_matches_from(std::iter::once(OsString::new()).chain(args.iter().cloned()))
        .map_err(|e| GenerateError::Usage(e.render().to_string().trim_end().to_string()))?;
    let parsed = <GenerateArgs as clap::FromArgMatches>::from_arg_matches(&matches)
        .map_err(|e| GenerateError::Usage(e.to_string()))?;
    match parsed.out_dir {
        Some(dir) => {
            for file in generate_to(cmd, parsed.kind, &dir)? {
                println!("wrote {}", file.display());
            }
            Ok(())
        }
        None => {
            let mut out = std::io::stdout().lock();
            generate(cmd, parsed.kind, &mut out)?;
            out.flush().map_err(io_err(Path::new("<stdout>")))
        }
    }
}

/// Runs `PROGRAM --generate all --out-dir OUT/PROGRAM` for each of `programs`
/// found in `bin_dir` (the programs of one build); returns the directories.
pub fn shell_assets(
    bin_dir: &Path,
    programs: &[&str],
    out: &Path,
) -> Result<Vec<PathBuf>, GenerateError> {
    let mut dirs = Vec::new();
    for program in programs {
        let path = bin_dir.join(program);
        if !path.is_file() {
            return Err(GenerateError::MissingProgram {
                program: program.to_string(),
                path,
            });
        }
        let dir = out.join(program);
        let output = Process::new(&path)
            .arg(crate::GENERATE_FLAG)
            .arg("all")
            .arg("--out-dir")
            .arg(&dir)
            .output()
            .map_err(io_err(&path))?;
        if !output.status.success() {
            return Err(GenerateError::ProgramFailed {
                program: program.to_string(),
                status: output.status.to_string(),
                stderr: String::from_utf8_lossy(&output.stderr).trim().to_string(),
            });
        }
        dirs.push(dir);
    }
    Ok(dirs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Command {
        Command::new("sample")
            .about("A sample program")
            .subcommand(Command::new("first").about("The first"))
            .subcommand(Command::new("second").arg(clap::Arg::new("file")))
    }

    fn text(what: Asset) -> String {
        let mut out = Vec::new();
        generate(sample(), what, &mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn each_completion_knows_the_subcommands() {
        for what in Asset::EACH.into_iter().filter(|a| *a != Asset::Man) {
            let t = text(what);
            assert!(t.contains("first") && t.contains("second"), "{what:?}: {t}");
        }
        assert!(text(Asset::CompleteBash).contains("complete -F _sample"));
    }

    #[test]
    fn the_man_page_has_a_title_and_names_the_program() {
        let t = text(Asset::Man);
        assert!(t.lines().any(|l| l.starts_with(".TH sample 1")), "{t}");
        assert!(t.contains("sample \\- A sample program"), "{t}");
    }

    #[test]
    fn all_writes_every_shell_and_a_page_per_subcommand() {
        let dir = tempfile::tempdir().unwrap();
        let files = generate_to(sample(), Asset::All, dir.path()).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "sample.bash",
                "_sample",
                "sample.fish",
                "_sample.ps1",
                "sample.elv",
                "sample-first.1",
                "sample-second.1",
                "sample.1"
            ]
        );
        let mut out = Vec::new();
        let e = generate(sample(), Asset::All, &mut out).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(
            e.to_string(),
            "`all` writes several files: give --out-dir DIR"
        );
    }

    #[test]
    fn generate_arguments_are_checked() {
        let e = generate_main(sample(), &["complete-tcsh".into()]).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string().contains("invalid value 'complete-tcsh'"),
            "{e}"
        );
    }

    #[test]
    fn shell_assets_names_a_missing_program() {
        let dir = tempfile::tempdir().unwrap();
        let e = shell_assets(dir.path(), &["base_daemon"], dir.path()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "no `base_daemon` program at {} (build the workspace first: cargo build)",
                dir.path().join("base_daemon").display()
            )
        );
    }
}
