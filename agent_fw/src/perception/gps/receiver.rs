//! The GPS receiver front end: bytes in, one [`GpsFix`] per epoch out. Frames
//! sentences, parses GGA/RMC/VTG/GSA with the `nmea` crate and merges an epoch's
//! speed/course (RMC, VTG, which u-blox sends before GGA) and dilution (GSA)
//! into the fix emitted on GGA. Everything it drops is counted in [`GpsStats`].

use chrono::Timelike;
use nmea::ParseResult;
use nmea::sentences::gsa::GsaMode2;
use nmea::sentences::rmc::RmcStatusOfFix;
use nmea::sentences::{GgaData, GsaData, RmcData};

use super::fix::{FixMode, FixQuality, GpsFix};
use super::framer::{FrameEvent, LineError, NmeaFramer, verify_checksum};

/// Metres per second in one knot.
pub const MPS_PER_KNOT: f32 = 0.514_444;

/// A GSA older than this (ms, local clock) no longer describes the current fix.
pub const GSA_MAX_AGE_MS: u64 = 3_000;

/// Counters of everything the receiver saw or dropped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpsStats {
    pub bytes: u64,
    /// Bytes outside any sentence (binary protocols, comment lines, noise).
    pub skipped: u64,
    /// Lines with a valid checksum.
    pub sentences: u32,
    /// GGA/RMC/VTG/GSA sentences decoded.
    pub decoded: u32,
    /// Valid sentences of other types (GSV, GLL, ZDA, proprietary $P…), skipped.
    pub ignored: u32,
    /// Fixes emitted.
    pub fixes: u32,
    /// Fixes emitted but replaced by a later one in the same `push_bytes` call.
    pub superseded: u32,
    pub bad_checksum: u32,
    /// Lines without a `*hh` checksum, or with non-hex digits.
    pub malformed: u32,
    /// Valid checksum but the fields did not parse (or non-ASCII).
    pub parse_errors: u32,
    /// Lines cut short by a new `$`.
    pub truncated: u32,
    /// Lines broken by a non-text byte (binary protocol, noise).
    pub garbage: u32,
    /// Lines longer than the line buffer.
    pub overflow: u32,
}

impl GpsStats {
    /// Lines that were started but rejected for any reason.
    pub fn rejected(&self) -> u32 {
        self.bad_checksum
            + self.malformed
            + self.parse_errors
            + self.truncated
            + self.garbage
            + self.overflow
    }
}

/// Speed/course of an epoch, from RMC and/or VTG.
#[derive(Clone, Copy, Debug, Default)]
struct Motion {
    utc_ms: Option<u32>,
    speed_mps: Option<f32>,
    course_rad: Option<f32>,
}

impl Motion {
    fn belongs_to(&self, utc: Option<u32>) -> bool {
        self.utc_ms.is_none() || utc.is_none() || self.utc_ms == utc
    }
    fn merge_into(&self, fix: &mut GpsFix) {
        fix.speed_mps = self.speed_mps.or(fix.speed_mps);
        fix.course_rad = self.course_rad.or(fix.course_rad);
    }
}

#[derive(Clone, Copy, Debug)]
struct Dop {
    t_ms: u64,
    mode: FixMode,
    hdop: Option<f32>,
}

/// Incremental NMEA receiver: `push_bytes` as bytes arrive, get fixes out.
///
/// Epoch assembly works with either sentence order. u-blox sends RMC, VTG, then
/// GGA: the fix goes out on GGA with the epoch's speed and course. Receivers (and
/// the simulator) that send GGA first have their GGA held until the RMC/VTG of
/// the same epoch completes it, or until the next GGA or [`EPOCH_HOLD_MS`] passes.
#[derive(Clone, Debug, Default)]
pub struct GpsReceiver {
    framer: NmeaFramer,
    /// Speed/course seen before their GGA.
    motion: Option<Motion>,
    /// A GGA waiting for its epoch's RMC/VTG.
    held: Option<GpsFix>,
    /// UTC time of the last emitted fix (a VTG after it belongs to it).
    last_utc: Option<u32>,
    dop: Option<Dop>,
    stats: GpsStats,
}

/// Longest a GGA waits for its epoch's RMC/VTG before it is emitted without them, ms.
pub const EPOCH_HOLD_MS: u64 = 300;

fn utc_ms(t: Option<chrono::NaiveTime>) -> Option<u32> {
    t.map(|t| t.num_seconds_from_midnight() * 1000 + t.nanosecond() / 1_000_000)
}

fn finite(x: Option<f32>) -> Option<f32> {
    x.filter(|v| v.is_finite())
}

fn knots_to_mps(knots: Option<f32>) -> Option<f32> {
    finite(knots).map(|k| k * MPS_PER_KNOT)
}

fn course_rad(deg: Option<f32>) -> Option<f32> {
    finite(deg).map(|d| d.to_radians())
}

impl GpsReceiver {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn stats(&self) -> &GpsStats {
        &self.stats
    }

    /// Feeds bytes received at local time `now_ms`; returns the newest fix they
    /// completed (earlier ones in the same call are counted as `superseded`).
    pub fn push_bytes(&mut self, now_ms: u64, bytes: &[u8]) -> Option<GpsFix> {
        let mut last = None;
        let mut count = 0u32;
        self.push_bytes_each(now_ms, bytes, |fix| {
            last = Some(*fix);
            count += 1;
        });
        self.stats.superseded += count.saturating_sub(1);
        last
    }

    /// Emits a GGA that has waited longer than [`EPOCH_HOLD_MS`] for its RMC/VTG
    /// (call it when no bytes arrived; `push_bytes` does the same check).
    pub fn poll(&mut self, now_ms: u64) -> Option<GpsFix> {
        self.push_bytes(now_ms, &[])
    }

    /// Feeds bytes and calls `on_fix` for every fix they complete. Call it also with
    /// no bytes now and then: a held GGA older than [`EPOCH_HOLD_MS`] is emitted.
    pub fn push_bytes_each(&mut self, now_ms: u64, bytes: &[u8], mut on_fix: impl FnMut(&GpsFix)) {
        if self
            .held
            .is_some_and(|h| now_ms.saturating_sub(h.t_ms) > EPOCH_HOLD_MS)
        {
            self.release(&mut on_fix);
        }
        for &b in bytes {
            self.stats.bytes += 1;
            match self.framer.push(b) {
                FrameEvent::Pending => {}
                FrameEvent::Skipped => self.stats.skipped += 1,
                FrameEvent::Truncated => self.stats.truncated += 1,
                FrameEvent::Garbage => self.stats.garbage += 1,
                FrameEvent::Overflow => self.stats.overflow += 1,
                FrameEvent::Line(_) => self.handle_line(now_ms, &mut on_fix),
            }
        }
    }

    fn emit(&mut self, fix: GpsFix, on_fix: &mut impl FnMut(&GpsFix)) {
        self.stats.fixes += 1;
        self.last_utc = fix.utc_ms;
        on_fix(&fix);
    }

    /// Emits the held GGA, if any.
    fn release(&mut self, on_fix: &mut impl FnMut(&GpsFix)) {
        if let Some(fix) = self.held.take() {
            self.emit(fix, on_fix);
        }
    }

    fn handle_line(&mut self, now_ms: u64, on_fix: &mut impl FnMut(&GpsFix)) {
        let line = self.framer.line();
        match verify_checksum(line) {
            Ok(_) => {}
            Err(LineError::ChecksumMismatch { .. }) => {
                self.stats.bad_checksum += 1;
                return;
            }
            Err(_) => {
                self.stats.malformed += 1;
                return;
            }
        }
        self.stats.sentences += 1;
        // Proprietary sentences ($P…, e.g. u-blox PUBX) are not ours to parse.
        if line.get(1) == Some(&b'P') {
            self.stats.ignored += 1;
            return;
        }
        let parsed = match core::str::from_utf8(line) {
            Ok(s) => nmea::parse_str(s),
            Err(_) => {
                self.stats.parse_errors += 1;
                return;
            }
        };
        match parsed {
            Ok(ParseResult::GGA(gga)) => {
                self.stats.decoded += 1;
                self.on_gga(now_ms, &gga, on_fix);
            }
            Ok(ParseResult::RMC(rmc)) => {
                self.stats.decoded += 1;
                self.on_rmc(&rmc, on_fix);
            }
            Ok(ParseResult::VTG(vtg)) => {
                self.stats.decoded += 1;
                let m = Motion {
                    utc_ms: None,
                    speed_mps: knots_to_mps(vtg.speed_over_ground),
                    course_rad: course_rad(vtg.true_course),
                };
                self.on_motion(m, on_fix);
            }
            Ok(ParseResult::GSA(gsa)) => {
                self.stats.decoded += 1;
                self.on_gsa(now_ms, &gsa);
            }
            Ok(_)
            | Err(nmea::Error::DisabledSentence)
            | Err(nmea::Error::Unsupported(_))
            | Err(nmea::Error::Unknown(_)) => self.stats.ignored += 1,
            Err(_) => self.stats.parse_errors += 1,
        }
    }

    fn on_rmc(&mut self, rmc: &RmcData, on_fix: &mut impl FnMut(&GpsFix)) {
        let valid = rmc.status_of_fix != RmcStatusOfFix::Invalid;
        let m = Motion {
            utc_ms: utc_ms(rmc.fix_time),
            speed_mps: knots_to_mps(rmc.speed_over_ground).filter(|_| valid),
            course_rad: course_rad(rmc.true_course).filter(|_| valid),
        };
        self.on_motion(m, on_fix);
    }

    /// RMC or VTG: completes a held GGA of the same epoch, else waits for its GGA.
    fn on_motion(&mut self, m: Motion, on_fix: &mut impl FnMut(&GpsFix)) {
        if let Some(mut held) = self.held
            && m.belongs_to(held.utc_ms)
        {
            self.held = None;
            m.merge_into(&mut held);
            self.emit(held, on_fix);
            return;
        }
        self.release(on_fix);
        self.motion = Some(match (self.motion, m.utc_ms) {
            // VTG (no time) joins the RMC before it.
            (Some(prev), None) => Motion {
                utc_ms: prev.utc_ms,
                speed_mps: m.speed_mps.or(prev.speed_mps),
                course_rad: m.course_rad.or(prev.course_rad),
            },
            // A VTG right after an emitted epoch belongs to that epoch.
            (None, None) => Motion {
                utc_ms: self.last_utc,
                ..m
            },
            (_, Some(_)) => m,
        });
    }

    fn on_gsa(&mut self, now_ms: u64, gsa: &GsaData) {
        let mode = match gsa.mode2 {
            GsaMode2::NoFix => FixMode::NoFix,
            GsaMode2::Fix2D => FixMode::Fix2D,
            GsaMode2::Fix3D => FixMode::Fix3D,
        };
        self.dop = Some(Dop {
            t_ms: now_ms,
            mode,
            hdop: finite(gsa.hdop),
        });
    }

    fn on_gga(&mut self, now_ms: u64, gga: &GgaData, on_fix: &mut impl FnMut(&GpsFix)) {
        // A GGA still waiting for motion is complete as far as it will ever be.
        self.release(on_fix);
        let mut fix = self.fix_from_gga(now_ms, gga);
        match self.motion.take() {
            Some(m) if m.belongs_to(fix.utc_ms) => {
                m.merge_into(&mut fix);
                self.emit(fix, on_fix);
            }
            _ => self.held = Some(fix),
        }
    }

    fn fix_from_gga(&self, now_ms: u64, gga: &GgaData) -> GpsFix {
        let position = match (gga.latitude, gga.longitude) {
            (Some(lat), Some(lon))
                if lat.is_finite()
                    && lon.is_finite()
                    && lat.abs() <= 90.0
                    && lon.abs() <= 180.0 =>
            {
                Some((lat, lon))
            }
            _ => None,
        };
        let quality = match position {
            Some(_) => gga.fix_type.map(FixQuality::from).unwrap_or_default(),
            None => FixQuality::None,
        };
        let altitude = finite(gga.altitude);
        let recent_dop = self
            .dop
            .filter(|d| now_ms.saturating_sub(d.t_ms) <= GSA_MAX_AGE_MS);
        let mode = if quality == FixQuality::None {
            FixMode::NoFix
        } else {
            match recent_dop {
                Some(d) => d.mode,
                None if altitude.is_some() => FixMode::Fix3D,
                None => FixMode::Fix2D,
            }
        };
        let (lat_deg, lon_deg) = position.unwrap_or((0.0, 0.0));
        GpsFix {
            t_ms: now_ms,
            utc_ms: utc_ms(gga.fix_time),
            lat_deg,
            lon_deg,
            alt_m: altitude,
            quality,
            mode,
            hdop: finite(gga.hdop).or(recent_dop.and_then(|d| d.hdop)),
            sats: gga
                .fix_satellites
                .map_or(0, |n| u8::try_from(n).unwrap_or(u8::MAX)),
            speed_mps: None,
            course_rad: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `$body*hh\r\n` with the right checksum, in a fixed buffer.
    fn sentence(body: &str) -> heapless::Vec<u8, 128> {
        let ck = body.bytes().fold(0u8, |c, b| c ^ b);
        let mut out = heapless::Vec::new();
        let hex = b"0123456789ABCDEF";
        let _ = out.push(b'$');
        let _ = out.extend_from_slice(body.as_bytes());
        let _ = out.extend_from_slice(&[
            b'*',
            hex[(ck >> 4) as usize],
            hex[(ck & 15) as usize],
            b'\r',
            b'\n',
        ]);
        out
    }

    fn feed(rx: &mut GpsReceiver, now: u64, body: &str) -> Option<GpsFix> {
        rx.push_bytes(now, &sentence(body))
    }

    /// A GGA with nothing after it: emitted once the hold time has passed.
    fn gga_alone(rx: &mut GpsReceiver, now: u64, body: &str) -> Option<GpsFix> {
        assert_eq!(feed(rx, now, body), None, "held for its RMC/VTG");
        rx.push_bytes(now + EPOCH_HOLD_MS + 1, &[])
    }

    const GGA: &str = "GNGGA,171926.00,4404.14063,N,12118.85478,W,1,12,0.91,1147.2,M,-21.3,M,,";
    const RMC: &str = "GNRMC,171926.00,A,4404.14063,N,12118.85478,W,10.0,90.0,180315,,,A";

    #[test]
    fn rmc_before_gga_of_the_same_epoch_gives_speed_and_course_at_once() {
        let mut rx = GpsReceiver::new();
        assert!(feed(&mut rx, 1, RMC).is_none());
        let fix = feed(&mut rx, 2, GGA).unwrap_or_default();
        assert_eq!(fix.t_ms, 2);
        assert_eq!(fix.utc_ms, Some((17 * 3600 + 19 * 60 + 26) * 1000));
        assert!((fix.lat_deg - (44.0 + 4.14063 / 60.0)).abs() < 1e-9);
        assert!((fix.lon_deg + (121.0 + 18.85478 / 60.0)).abs() < 1e-9);
        assert_eq!(
            (fix.quality, fix.sats, fix.hdop),
            (FixQuality::Gps, 12, Some(0.91))
        );
        assert!((fix.speed_mps.unwrap_or(0.0) - 5.14444).abs() < 1e-4);
        // 90° true = due East = ENU yaw 0.
        assert!(fix.heading_enu().unwrap_or(1.0).abs() < 1e-6);
        assert_eq!(fix.mode, FixMode::Fix3D, "altitude present, no GSA");
    }

    #[test]
    fn gga_before_rmc_is_held_and_completed_by_its_rmc() {
        let mut rx = GpsReceiver::new();
        assert_eq!(feed(&mut rx, 1, GGA), None);
        let fix = feed(&mut rx, 5, RMC).unwrap_or_default();
        assert_eq!(fix.t_ms, 1, "stamped when its GGA arrived");
        assert!((fix.speed_mps.unwrap_or(0.0) - 5.14444).abs() < 1e-4);
        // The VTG after it belongs to the emitted epoch, not to the next GGA.
        feed(&mut rx, 6, "GNVTG,0.0,T,,M,3.0,N,5.6,K,A");
        let next = "GNGGA,171927.00,4404.14063,N,12118.85478,W,1,12,0.91,1147.2,M,-21.3,M,,";
        let alone = gga_alone(&mut rx, 1001, next).unwrap_or_default();
        assert_eq!((alone.t_ms, alone.speed_mps), (1001, None));
        assert_eq!(rx.stats().fixes, 2);
    }

    #[test]
    fn a_held_gga_is_released_by_the_next_gga() {
        let mut rx = GpsReceiver::new();
        feed(&mut rx, 1, GGA);
        let next = "GNGGA,171927.00,4404.14063,N,12118.85478,W,1,12,0.91,1147.2,M,-21.3,M,,";
        let first = feed(&mut rx, 1001, next).unwrap_or_default();
        assert_eq!(first.t_ms, 1);
        assert_eq!(rx.stats().fixes, 1);
    }

    #[test]
    fn rmc_of_another_epoch_is_not_merged_and_invalid_rmc_gives_no_speed() {
        let mut rx = GpsReceiver::new();
        let stale = "GNRMC,171925.00,A,4404.14063,N,12118.85478,W,10.0,90.0,180315,,,A";
        feed(&mut rx, 1, stale);
        let fix = gga_alone(&mut rx, 2, GGA).unwrap_or_default();
        assert_eq!((fix.t_ms, fix.speed_mps), (2, None));
        let invalid = "GNRMC,171926.00,V,4404.14063,N,12118.85478,W,10.0,90.0,180315,,,N";
        feed(&mut rx, 400, invalid);
        let fix = feed(&mut rx, 401, GGA).unwrap_or_default();
        assert_eq!((fix.t_ms, fix.speed_mps), (401, None));
    }

    #[test]
    fn vtg_alone_supplies_the_epoch_motion_and_gsa_the_mode() {
        let mut rx = GpsReceiver::new();
        feed(&mut rx, 1, "GNGSA,A,2,01,11,31,14,,,,,,,,,1.56,0.91,1.27");
        feed(&mut rx, 1, "GNVTG,180.0,T,,M,2.0,N,3.7,K,A");
        let fix = feed(&mut rx, 2, GGA).unwrap_or_default();
        assert_eq!(fix.mode, FixMode::Fix2D);
        assert!((fix.speed_mps.unwrap_or(0.0) - 1.02889).abs() < 1e-4);
        assert!((fix.course_rad.unwrap_or(0.0) - core::f32::consts::PI).abs() < 1e-6);
        // The motion was consumed by that epoch; a stale GSA no longer sets the mode.
        let later = gga_alone(&mut rx, 2 + GSA_MAX_AGE_MS + 1, GGA).unwrap_or_default();
        assert_eq!((later.speed_mps, later.mode), (None, FixMode::Fix3D));
    }

    #[test]
    fn quality_hdop_and_satellites_decide_usability() {
        let mut rx = GpsReceiver::new();
        let mut t = 0;
        let mut fix = |body: &str| {
            t += 1000;
            gga_alone(&mut rx, t, body).unwrap_or_default()
        };
        let rtk = fix("GPGGA,120000.00,4404.1,N,12118.8,W,4,20,0.5,100.0,M,0.0,M,,");
        assert_eq!(rtk.quality, FixQuality::Rtk);
        assert!(rtk.usable(2.0));
        let dr = fix("GPGGA,120001.00,4404.1,N,12118.8,W,6,20,0.5,100.0,M,0.0,M,,");
        assert_eq!(dr.quality, FixQuality::Estimated);
        assert!(!dr.usable(2.0), "dead reckoning is not a measurement");
        let no_hdop = fix("GPGGA,120002.00,4404.1,N,12118.8,W,1,20,,100.0,M,0.0,M,,");
        assert!(no_hdop.quality.is_measured() && !no_hdop.usable(2.0));
        let few = fix("GPGGA,120003.00,4404.1,N,12118.8,W,1,3,0.9,100.0,M,0.0,M,,");
        assert!(few.quality.is_measured() && !few.usable(2.0));
        let empty = fix("GPGGA,,,,,,0,,,,,,,,");
        assert_eq!(
            (empty.quality, empty.mode),
            (FixQuality::None, FixMode::NoFix)
        );
        assert!(!empty.usable(99.0));
        let off_earth = fix("GPGGA,120004.00,9404.1,N,12118.8,W,1,20,0.5,100.0,M,0.0,M,,");
        assert_eq!(off_earth.quality, FixQuality::None, "latitude 94°");
        assert_eq!(rx.stats().fixes, 6);
    }

    #[test]
    fn unknown_and_disabled_sentences_are_ignored_not_errors() {
        let mut rx = GpsReceiver::new();
        feed(&mut rx, 1, "GPGSV,4,4,13,32,76,331,31");
        feed(&mut rx, 1, "PUBX,00,081350.00,4717.113210,N");
        feed(&mut rx, 1, "GNZDA,000941.00,10,01,2017,00,00");
        let s = rx.stats();
        assert_eq!((s.sentences, s.ignored, s.parse_errors), (3, 3, 0), "{s:?}");
    }
}
