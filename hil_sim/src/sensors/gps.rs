//! The GPS receiver's stand-in: NMEA 0183 sentences (GGA, RMC, VTG) as bytes at
//! 5 Hz, with correlated (Gauss–Markov) position noise, and the faults a real
//! receiver shows: dropout (silence), glitch (a position jump), fix loss
//! (sentences keep coming with fix quality 0).

use std::fmt::Write as _;

use shared_msgs::geo::LocalFrame;

use crate::noise::{GaussMarkov, Noise};

/// GPS stand-in settings.
#[derive(Clone, Debug, PartialEq)]
pub struct GpsParams {
    pub rate_hz: f64,
    /// Standard deviation of the correlated position error per axis, m.
    pub sigma_m: f64,
    /// Correlation time of the position error, s.
    pub tau_s: f64,
    pub hdop: f64,
    pub satellites: u8,
}

impl Default for GpsParams {
    fn default() -> Self {
        GpsParams {
            rate_hz: 5.0,
            sigma_m: 0.4,
            tau_s: 20.0,
            hdop: 0.9,
            satellites: 12,
        }
    }
}

/// A GPS fault active over a time window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GpsFault {
    /// No sentences at all.
    Dropout,
    /// Positions offset by `(de, dn)` metres.
    Glitch { de: f64, dn: f64 },
    /// Sentences with fix quality 0 and no position.
    FixLoss,
}

/// The simulated receiver.
#[derive(Clone, Debug)]
pub struct GpsSim {
    pub params: GpsParams,
    frame: LocalFrame,
    noise: Noise,
    err_e: GaussMarkov,
    err_n: GaussMarkov,
    next_ms: u64,
}

/// The truth the receiver measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpsTruth {
    pub e: f64,
    pub n: f64,
    pub speed_mps: f64,
    /// Course, radians counter-clockwise from East.
    pub course: f64,
}

impl GpsSim {
    pub fn new(params: GpsParams, frame: LocalFrame, seed: u64, stream: u64) -> Self {
        let mut noise = Noise::new(seed, stream);
        let err_e = GaussMarkov::new(params.sigma_m, params.tau_s, &mut noise);
        let err_n = GaussMarkov::new(params.sigma_m, params.tau_s, &mut noise);
        GpsSim {
            params,
            frame,
            noise,
            err_e,
            err_n,
            next_ms: 0,
        }
    }

    /// Appends the sentences due at `now_ms` (if any) to `out`.
    pub fn poll(
        &mut self,
        now_ms: u64,
        truth: &GpsTruth,
        fault: Option<GpsFault>,
        out: &mut Vec<u8>,
    ) {
        if now_ms < self.next_ms {
            return;
        }
        let period = (1000.0 / self.params.rate_hz.max(0.1)) as u64;
        self.next_ms = now_ms - now_ms % period.max(1) + period;
        let dt = period as f64 / 1000.0;
        let de = self.err_e.step(dt, &mut self.noise);
        let dn = self.err_n.step(dt, &mut self.noise);
        let (mut e, mut n) = (truth.e + de, truth.n + dn);
        match fault {
            Some(GpsFault::Dropout) => return,
            Some(GpsFault::Glitch { de, dn }) => {
                e += de;
                n += dn;
            }
            _ => {}
        }
        let fix = !matches!(fault, Some(GpsFault::FixLoss));
        let (lat, lon) = self.frame.to_geo_deg(e, n);
        let s = Sentences {
            time: utc(now_ms),
            lat,
            lon,
            fix,
            sats: self.params.satellites,
            hdop: self.params.hdop,
            speed_mps: truth.speed_mps.abs(),
            course_deg: compass_deg(truth.course),
        };
        for sentence in [s.gga(), s.rmc(), s.vtg()] {
            out.extend_from_slice(sentence.as_bytes());
        }
    }
}

/// East-CCW radians → compass degrees (clockwise from North) in [0, 360).
fn compass_deg(course: f64) -> f64 {
    (90.0 - course.to_degrees()).rem_euclid(360.0)
}

fn utc(now_ms: u64) -> (u64, u64, f64) {
    // The mission clock starts at 12:00:00 UTC.
    let t = 12.0 * 3600.0 + now_ms as f64 / 1000.0;
    let h = (t / 3600.0) as u64 % 24;
    let m = (t / 60.0) as u64 % 60;
    (h, m, t % 60.0)
}

struct Sentences {
    time: (u64, u64, f64),
    lat: f64,
    lon: f64,
    fix: bool,
    sats: u8,
    hdop: f64,
    speed_mps: f64,
    course_deg: f64,
}

impl Sentences {
    fn hms(&self) -> String {
        format!("{:02}{:02}{:05.2}", self.time.0, self.time.1, self.time.2)
    }
    fn latlon(&self) -> String {
        let (la, lo) = (self.lat.abs(), self.lon.abs());
        format!(
            "{:02}{:010.7},{},{:03}{:010.7},{}",
            la.trunc() as u32,
            la.fract() * 60.0,
            if self.lat >= 0.0 { 'N' } else { 'S' },
            lo.trunc() as u32,
            lo.fract() * 60.0,
            if self.lon >= 0.0 { 'E' } else { 'W' }
        )
    }
    fn gga(&self) -> String {
        let body = if self.fix {
            format!(
                "GPGGA,{},{},1,{:02},{:.1},30.0,M,-33.0,M,,",
                self.hms(),
                self.latlon(),
                self.sats,
                self.hdop
            )
        } else {
            format!("GPGGA,{},,,,,0,00,99.9,,M,,M,,", self.hms())
        };
        wrap(&body)
    }
    fn rmc(&self) -> String {
        let knots = self.speed_mps / 0.514_444;
        let body = if self.fix {
            format!(
                "GPRMC,{},A,{},{:.3},{:.1},131226,,,A",
                self.hms(),
                self.latlon(),
                knots,
                self.course_deg
            )
        } else {
            format!("GPRMC,{},V,,,,,,,131226,,,N", self.hms())
        };
        wrap(&body)
    }
    fn vtg(&self) -> String {
        let knots = self.speed_mps / 0.514_444;
        let body = if self.fix {
            format!(
                "GPVTG,{:.1},T,,M,{:.3},N,{:.3},K,A",
                self.course_deg,
                knots,
                self.speed_mps * 3.6
            )
        } else {
            "GPVTG,,T,,M,,N,,K,N".to_string()
        };
        wrap(&body)
    }
}

/// `$body*CS\r\n` with the NMEA XOR checksum.
pub fn wrap(body: &str) -> String {
    let cs = body.bytes().fold(0u8, |a, b| a ^ b);
    let mut s = String::with_capacity(body.len() + 6);
    let _ = write!(s, "${body}*{cs:02X}\r\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_msgs::GeoPoint;

    fn sim() -> GpsSim {
        GpsSim::new(
            GpsParams::default(),
            LocalFrame::new(GeoPoint::from_degrees(42.36, -71.09)),
            1,
            0,
        )
    }
    const TRUTH: GpsTruth = GpsTruth {
        e: 10.0,
        n: -5.0,
        speed_mps: 1.0,
        course: 0.0,
    };

    #[test]
    fn emits_three_checksummed_sentences_at_5_hz() {
        let mut g = sim();
        let mut out = Vec::new();
        for t in (0..1000).step_by(10) {
            g.poll(t, &TRUTH, None, &mut out);
        }
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 15, "5 epochs × GGA/RMC/VTG");
        for l in &lines {
            let (body, cs) = l[1..].split_once('*').unwrap();
            assert_eq!(
                u8::from_str_radix(cs, 16).unwrap(),
                body.bytes().fold(0, |a, b| a ^ b)
            );
        }
        assert!(
            lines[0].starts_with("$GPGGA,120000.00,4221.") && lines[0].contains(",W,1,12,0.9,"),
            "{}",
            lines[0]
        );
        assert!(
            lines[2].starts_with("$GPVTG,90.0,T"),
            "course East = 90° compass: {}",
            lines[2]
        );
    }

    #[test]
    fn faults_change_what_is_sent() {
        let mut out = Vec::new();
        sim().poll(0, &TRUTH, Some(GpsFault::Dropout), &mut out);
        assert!(out.is_empty());
        sim().poll(0, &TRUTH, Some(GpsFault::FixLoss), &mut out);
        assert!(String::from_utf8_lossy(&out).contains(",0,00,99.9,"));
    }
}
