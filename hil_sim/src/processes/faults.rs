//! The scenario's hardware fault timeline in a process run, so that
//! `run --processes` strikes the real `agent_fw` with the same faults, meaning
//! the same, as the lockstep runner strikes its in-process firmware. The
//! timeline itself is shared with lockstep ([`FaultTimeline`]); this module
//! applies it to one robot of a process run, one [`RobotFaults::tick`] call per
//! tick before its sensors are measured:
//!
//! - `gps_glitch`, `gps_dropout`, `gps_fix_loss`: the [`GpsFault`] handed to
//!   the GPS stand-in (the NMEA the agent is served is offset, missing or without fix);
//! - `motor_stall`: the vehicle ignores its motor commands while it lasts;
//! - `reboot` (once, at `at_s`): a power cycle of the onboard computer. The
//!   vehicle is commanded to stop, `agent_fw` is killed (SIGKILL: nothing is
//!   flushed) and started again with the same key and NV store (it resumes from
//!   its persisted executor state) but the config without the initial pose
//!   (`agent-reboot.toml`: it knows only what GPS tells it). Its new sensor
//!   connection replaces the old one; its log goes on in the same file, after a
//!   `--- hil_sim: power cycle …` line. The daemon sees a new Hello. A robot
//!   with a reboot on its timeline has its radio's serial port held open by
//!   the simulator from the start (see `PortUnlocker`).
//!
//! `link_outage` is the radio's: the bridge applies it (see [`super::bridge`]).
//!
//! The firmware's fault counters live in its process; [`onboard_from_log`] reads
//! them back from its log for the report.

use std::fs::File;
use std::net::TcpListener;
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use agent_fw::types::MotorCommand;

use crate::hardware::Hardware;
use crate::lockstep::OnboardCounts;
use crate::scenario::FaultTimeline;
use crate::sensors::gps::GpsFault;

use super::ProcessError;
use super::children::{AgentLaunch, ChildGuard};
use super::files::AgentFiles;
use super::robot::SensorLink;

/// The line `agent_fw` logs at every boot.
pub const BOOT_LINE: &str = "agent booted";
/// The line `agent_fw` logs whenever one of its fault counters changed.
pub const COUNTS_LINE: &str = "onboard counts";
/// The start of the line the simulator writes into the agent's log at a power cycle.
pub const POWER_CYCLE_NOTE: &str = "--- hil_sim: power cycle";

/// One robot's fault timeline in a process run, and what a reboot needs.
pub struct RobotFaults {
    robot: String,
    agent_id: u8,
    timeline: FaultTimeline,
    /// Where the agent's sensor connections come in (again after a reboot).
    listener: TcpListener,
    launch: AgentLaunch,
    /// The config a rebooted agent starts with.
    reboot_config: PathBuf,
    /// Set if the timeline has a reboot.
    port: Option<PortUnlocker>,
    boots: u32,
}

/// The agent's serial port (a pseudo-terminal slave), held open by the
/// simulator so it can lift a killed agent's exclusive lock. `agent_fw` opens
/// its port exclusively (`TIOCEXCL`) and lifts that on close, which a SIGKILL
/// skips: the lock outlives the process, and the restarted agent's open would
/// fail with EBUSY (for anyone without CAP_SYS_ADMIN). Only a descriptor of
/// the same slave can lift it, and one cannot be opened once it is locked: so
/// this one is opened before the agent's first boot, with no `flock`, which
/// would keep the agent from taking its own.
struct PortUnlocker {
    path: String,
    file: File,
}

impl PortUnlocker {
    fn open(path: &str, agent: &str) -> Result<PortUnlocker, ProcessError> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK)
            .open(path)
            .map_err(|e| ProcessError::Pty {
                agent: agent.into(),
                why: format!("cannot open {path} to hold it: {e}"),
            })?;
        Ok(PortUnlocker {
            path: path.into(),
            file,
        })
    }

    /// Lifts the exclusive lock of the port, if any.
    fn unlock(&self, agent: &str) -> Result<(), ProcessError> {
        // SAFETY: TIOCNXCL takes no argument and only clears a flag of the
        // terminal behind the descriptor, which `self.file` keeps open.
        let r = unsafe { libc::ioctl(self.file.as_raw_fd(), libc::TIOCNXCL) };
        if r != 0 {
            return Err(ProcessError::Pty {
                agent: agent.into(),
                why: format!(
                    "cannot lift the exclusive lock of {}: {}",
                    self.path,
                    std::io::Error::last_os_error()
                ),
            });
        }
        Ok(())
    }
}

impl RobotFaults {
    /// Robot `robot` (agent `agent_id`), started by `launch` with `files`,
    /// whose sensor connections `listener` accepts. Call before the agent's
    /// first boot (a reboot needs its serial port held from the start).
    pub fn new(
        robot: &str,
        agent_id: u8,
        timeline: FaultTimeline,
        listener: TcpListener,
        launch: AgentLaunch,
        files: &AgentFiles,
    ) -> Result<RobotFaults, ProcessError> {
        let port = if timeline.has_reboot() {
            Some(PortUnlocker::open(&launch.link_port, robot)?)
        } else {
            None
        };
        Ok(RobotFaults {
            robot: robot.into(),
            agent_id,
            timeline,
            listener,
            launch,
            reboot_config: files.reboot_config.clone(),
            port,
            boots: 1,
        })
    }

    /// Where the agent's sensor connections come in.
    pub fn listener(&self) -> &TcpListener {
        &self.listener
    }

    /// How the agent is started.
    pub fn launch(&self) -> &AgentLaunch {
        &self.launch
    }

    /// Applies the faults of the tick at `now` (simulated ms): stalls or frees
    /// the motors, power-cycles `agent` if a reboot is due (replacing its
    /// simulator `link`, if it has one: over ROS the robot's drivers stay),
    /// and returns the GPS fault for this tick's measurement.
    pub fn tick(
        &mut self,
        now: u64,
        hw: &mut Hardware,
        link: Option<&mut SensorLink>,
        agent: &mut ChildGuard,
    ) -> Result<Option<GpsFault>, ProcessError> {
        let faults = self.timeline.at(now as f64 / 1000.0);
        hw.vehicle.stalled = faults.stalled;
        if faults.reboot {
            hw.vehicle.command(now, MotorCommand::STOP);
            self.power_cycle(now, link, agent)?;
        }
        Ok(faults.gps)
    }

    /// How many times the agent has been started.
    pub fn boots(&self) -> u32 {
        self.boots
    }

    /// The agent's log (all its boots).
    pub fn log(&self) -> &Path {
        &self.launch.log
    }

    fn power_cycle(
        &mut self,
        now: u64,
        link: Option<&mut SensorLink>,
        agent: &mut ChildGuard,
    ) -> Result<(), ProcessError> {
        agent.kill();
        if let Some(port) = &self.port {
            port.unlock(&self.robot)?;
        }
        self.boots += 1;
        let note = format!(
            "{POWER_CYCLE_NOTE} at {:.2} s simulated: agent_fw killed (SIGKILL), boot {} from {} with the same NV store",
            now as f64 / 1000.0,
            self.boots,
            self.reboot_config.display()
        );
        *agent = self.launch.respawn(&self.reboot_config, &note)?;
        if let Some(link) = link {
            *link = SensorLink::accept(&self.listener, &self.robot, self.agent_id, || match agent
                .try_wait()
            {
                Some(s) => Err(super::exited(agent, s.to_string())),
                None => Ok(()),
            })?;
        }
        Ok(())
    }
}

/// The firmware's fault counters over all the boots `log` holds: per boot
/// (from one [`BOOT_LINE`] to the next) the last [`COUNTS_LINE`], summed.
/// Lines that do not parse count as zero.
pub fn onboard_from_log(log: &str) -> OnboardCounts {
    let mut total = OnboardCounts::default();
    let mut boot = OnboardCounts::default();
    for line in log.lines() {
        if line.contains(BOOT_LINE) {
            total = total.plus(boot);
            boot = OnboardCounts::default();
        } else if line.contains(COUNTS_LINE) {
            boot = counts_of(line);
        }
    }
    total.plus(boot)
}

/// The `key=value` fields of one [`COUNTS_LINE`].
fn counts_of(line: &str) -> OnboardCounts {
    let mut c = OnboardCounts::default();
    for (key, value) in line
        .split_whitespace()
        .filter_map(|w| w.split_once('='))
        .filter_map(|(k, v)| Some((k, v.parse::<u32>().ok()?)))
    {
        let slot = match key {
            "gps_rejected" => &mut c.gps_rejected,
            "gps_relocations" => &mut c.gps_relocations,
            "nav_no_path" => &mut c.nav.no_path,
            "nav_stalled" => &mut c.nav.stalled,
            "nav_timeout" => &mut c.nav.timeout,
            "nav_retries" => &mut c.nav.retries,
            _ => continue,
        };
        *slot = value;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "\
2026-12-22T17:00:00.000Z  INFO agent_fw::host::run: agent booted, saying Hello agent=1 boot=7 restored=false
2026-12-22T17:00:01.000Z  INFO agent_fw::host::run: onboard counts gps_rejected=1 gps_relocations=0 nav_no_path=0 nav_stalled=0 nav_timeout=0 nav_retries=0
2026-12-22T17:00:02.000Z  INFO agent_fw::host::run: onboard counts gps_rejected=6 gps_relocations=1 nav_no_path=0 nav_stalled=1 nav_timeout=0 nav_retries=1
--- hil_sim: power cycle at 4.00 s simulated: agent_fw killed (SIGKILL), boot 2
2026-12-22T17:00:03.000Z  INFO agent_fw::host::run: agent booted, saying Hello agent=1 boot=8 restored=true
2026-12-22T17:00:04.000Z  INFO agent_fw::host::run: onboard counts gps_rejected=2 gps_relocations=1 nav_no_path=1 nav_stalled=0 nav_timeout=3 nav_retries=x
";

    #[test]
    fn the_counters_are_the_last_line_of_each_boot_summed() {
        let c = onboard_from_log(LOG);
        assert_eq!((c.gps_rejected, c.gps_relocations), (8, 2));
        let n = c.nav;
        assert_eq!((n.no_path, n.stalled, n.timeout, n.retries), (1, 1, 3, 1));
        assert_eq!(onboard_from_log(""), OnboardCounts::default());
        assert_eq!(
            onboard_from_log("garbage\nonboard counts =\n"),
            OnboardCounts::default()
        );
    }
}
