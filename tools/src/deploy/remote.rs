//! The `ssh://user@host/DIR` form of deploy: stream the image to the robot and
//! run `tools deploy` there, both with the system `ssh`. The robot runs the same
//! `tools` binary as the launcher, so verification happens there, against the
//! robot's own trusted key.
//!
//! ssh hands the remote command to the robot user's login shell as one string,
//! so every operator-supplied word in it is single-quoted for a POSIX shell
//! ([`shell_quote`]). The image is uploaded with `cat > FILE` on ssh's stdin
//! rather than with `scp`: scp interprets a remote path differently by protocol
//! (SFTP since OpenSSH 9 takes it literally, the legacy protocol passes it to the
//! remote shell), so no single quoting is right for both. Directories with
//! control characters (newlines included) are refused outright, and a host that
//! begins with `-` could pass for an ssh option, so it is refused too.

use std::process::Command;

/// A parsed `ssh://[user@]host[:port]/DIR`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SshTarget {
    /// `user@host` or `host`.
    pub destination: String,
    pub port: Option<u16>,
    /// Absolute directory on the robot.
    pub dir: String,
}

/// Quotes `s` as one word for a POSIX shell: inside single quotes nothing is
/// special except `'` itself, which is written as `'\''`.
pub fn shell_quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('\'');
    for c in s.chars() {
        if c == '\'' {
            out.push_str("'\\''");
        } else {
            out.push(c);
        }
    }
    out.push('\'');
    out
}

impl SshTarget {
    pub fn parse(url: &str) -> Result<SshTarget, String> {
        let rest = url
            .strip_prefix("ssh://")
            .ok_or_else(|| format!("`{url}` does not start with ssh://"))?;
        let (authority, dir) = rest
            .split_once('/')
            .ok_or_else(|| format!("`{url}` has no directory (expected ssh://user@host/DIR)"))?;
        if authority.is_empty() || dir.is_empty() {
            return Err(format!("`{url}`: host and directory must not be empty"));
        }
        if url.chars().any(char::is_control) {
            return Err(format!(
                "{url:?}: control characters (such as newlines) are not allowed in an ssh target"
            ));
        }
        let (destination, port) = match authority.rsplit_once(':') {
            Some((h, p)) => (
                h.to_string(),
                Some(
                    p.parse::<u16>()
                        .map_err(|_| format!("`{url}`: bad port `{p}`"))?,
                ),
            ),
            None => (authority.to_string(), None),
        };
        if destination.is_empty() || destination.starts_with('-') {
            return Err(format!(
                "`{url}`: bad host `{destination}` (it must not be empty or start with `-`)"
            ));
        }
        Ok(SshTarget {
            destination,
            port,
            dir: format!("/{dir}"),
        })
    }

    /// Where the image is uploaded on the robot.
    pub fn remote_image(&self) -> String {
        format!("{}/.incoming.img", self.dir.trim_end_matches('/'))
    }

    fn ssh(&self, remote_command: String) -> Command {
        let mut ssh = Command::new("ssh");
        if let Some(p) = self.port {
            ssh.arg("-p").arg(p.to_string());
        }
        ssh.arg("--").arg(&self.destination).arg(remote_command);
        ssh
    }

    /// Writes its stdin (the image) to [`Self::remote_image`] on the robot.
    pub fn upload_command(&self) -> Command {
        self.ssh(format!("cat > {}", shell_quote(&self.remote_image())))
    }

    /// Installs the uploaded image with the robot's own `tools deploy`.
    pub fn install_command(&self, pubkey_remote: Option<&str>) -> Command {
        let mut remote = format!(
            "tools deploy --image {} --target {}",
            shell_quote(&self.remote_image()),
            shell_quote(&self.dir)
        );
        if let Some(pk) = pubkey_remote {
            remote.push_str(&format!(" --pubkey {}", shell_quote(pk)));
        }
        self.ssh(remote)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(c: &Command) -> Vec<String> {
        c.get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect()
    }

    /// The words a POSIX shell makes of `command` when `tools` and `cat` print
    /// their arguments (NUL-terminated) instead of running.
    fn shell_words(command: &str) -> Vec<String> {
        let script = format!(
            "tools() {{ printf 'tools\\0'; printf '%s\\0' \"$@\"; }}\n\
             cat() {{ printf 'cat\\0'; printf '%s\\0' \"$@\"; }}\n\
             {command}"
        );
        let out = Command::new("sh").arg("-c").arg(script).output().unwrap();
        assert!(out.status.success(), "{command}: {out:?}");
        let text = String::from_utf8(out.stdout).unwrap();
        let mut words: Vec<String> = text.split('\0').map(str::to_string).collect();
        assert_eq!(words.pop().as_deref(), Some(""), "{text:?}");
        words
    }

    const HOSTILE: [&str; 9] = [
        "/opt/x; rm -rf /",
        "/opt/$(id)",
        "/opt/`id`",
        "/opt/it's",
        "/opt/x'; printf INJECTED; '",
        "/opt/\"quoted\" $HOME",
        "/opt/new\nline",
        "/opt/''",
        "/opt/a\\'b *",
    ];

    #[test]
    fn quoted_words_reach_the_shell_unchanged() {
        for s in HOSTILE.iter().copied().chain(["", "'", "plain"]) {
            let words = shell_words(&format!("tools {}", shell_quote(s)));
            assert_eq!(words, ["tools", s], "{s:?} quoted as {}", shell_quote(s));
        }
    }

    #[test]
    fn hostile_directories_reach_the_robot_as_one_argument() {
        for dir in HOSTILE.iter().filter(|d| !d.contains('\n')) {
            let t = SshTarget::parse(&format!("ssh://robot@husky{dir}")).unwrap();
            let img = format!("{}/.incoming.img", dir.trim_end_matches('/'));
            let install = args(&t.install_command(Some("/etc/it's.pub")));
            assert_eq!(install[..2], ["--", "robot@husky"]);
            assert_eq!(
                shell_words(&install[2]),
                [
                    "tools",
                    "deploy",
                    "--image",
                    &img,
                    "--target",
                    dir,
                    "--pubkey",
                    "/etc/it's.pub"
                ],
                "{dir:?}"
            );
            let upload = args(&t.upload_command());
            // `cat > FILE`: the redirection target is one word, so cat gets none.
            let script = upload[2].replace("cat > ", "cat ");
            assert_eq!(shell_words(&script), ["cat", &img], "{dir:?}");
        }
    }

    #[test]
    fn control_characters_and_option_like_hosts_are_refused() {
        let err = SshTarget::parse("ssh://robot@husky/opt/new\nline").unwrap_err();
        assert!(err.contains("control characters"), "{err}");
        let err = SshTarget::parse("ssh://-oProxyCommand=id/opt/o").unwrap_err();
        assert!(err.contains("bad host"), "{err}");
        assert!(SshTarget::parse("ssh://:22/opt/o").is_err());
    }

    #[test]
    fn parses_ssh_urls() {
        let t = SshTarget::parse("ssh://robot@jackal.local:2222/opt/outrider").unwrap();
        assert_eq!(t.destination, "robot@jackal.local");
        assert_eq!(t.port, Some(2222));
        assert_eq!(t.dir, "/opt/outrider");
        assert!(SshTarget::parse("ssh://host").is_err());
        assert!(SshTarget::parse("ftp://host/x").is_err());
        assert!(
            SshTarget::parse("ssh://h:port/x")
                .unwrap_err()
                .contains("bad port")
        );
    }

    #[test]
    fn builds_upload_then_install() {
        let t = SshTarget::parse("ssh://robot@husky:2222/opt/o/").unwrap();
        assert_eq!(
            args(&t.upload_command()),
            [
                "-p",
                "2222",
                "--",
                "robot@husky",
                "cat > '/opt/o/.incoming.img'"
            ]
        );
        assert_eq!(
            args(&t.install_command(None))[4],
            "tools deploy --image '/opt/o/.incoming.img' --target '/opt/o/'"
        );
    }
}
