//! The `ssh://user@host/DIR` form of deploy: copy the image with the system
//! `scp`, then run `tools deploy` on the robot with the system `ssh`. The robot
//! runs the same `tools` binary as the launcher, so verification happens there,
//! against the robot's own trusted key.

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
        Ok(SshTarget {
            destination,
            port,
            dir: format!("/{dir}"),
        })
    }

    /// The two commands a deploy runs: copy, then install.
    pub fn commands(&self, image: &str, pubkey_remote: Option<&str>) -> (Command, Command) {
        let remote_img = format!("{}/.incoming.img", self.dir.trim_end_matches('/'));
        let mut scp = Command::new("scp");
        if let Some(p) = self.port {
            scp.arg("-P").arg(p.to_string());
        }
        scp.arg(image)
            .arg(format!("{}:{remote_img}", self.destination));
        let mut ssh = Command::new("ssh");
        if let Some(p) = self.port {
            ssh.arg("-p").arg(p.to_string());
        }
        let mut remote = format!(
            "tools deploy --image '{remote_img}' --target '{}'",
            self.dir
        );
        if let Some(pk) = pubkey_remote {
            remote.push_str(&format!(" --pubkey '{pk}'"));
        }
        ssh.arg(&self.destination).arg(remote);
        (scp, ssh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn builds_scp_then_ssh() {
        let t = SshTarget::parse("ssh://robot@husky/opt/o").unwrap();
        let (scp, ssh) = t.commands("husky.img", None);
        let args: Vec<_> = scp
            .get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(args, ["husky.img", "robot@husky:/opt/o/.incoming.img"]);
        let args: Vec<_> = ssh
            .get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            args[1],
            "tools deploy --image '/opt/o/.incoming.img' --target '/opt/o'"
        );
    }
}
