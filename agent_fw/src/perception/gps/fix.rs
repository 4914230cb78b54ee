//! One GPS epoch as the estimator consumes it: position, quality, dilution,
//! speed and course, independent of which NMEA sentences carried them.

use shared_msgs::geo::LocalFrame;

/// GGA fix quality indicator (field 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FixQuality {
    /// No fix (0).
    #[default]
    None,
    /// Autonomous GNSS (1).
    Gps,
    /// Differential / SBAS (2).
    Dgps,
    /// Precise positioning service (3).
    Pps,
    /// RTK fixed (4).
    Rtk,
    /// RTK float (5).
    FloatRtk,
    /// Dead reckoning (6): the receiver is guessing.
    Estimated,
    /// Manual input (7).
    Manual,
    /// Simulator (8).
    Simulation,
}

impl FixQuality {
    /// True for qualities that come from satellite measurements.
    pub fn is_measured(self) -> bool {
        matches!(
            self,
            FixQuality::Gps
                | FixQuality::Dgps
                | FixQuality::Pps
                | FixQuality::Rtk
                | FixQuality::FloatRtk
        )
    }
}

impl From<nmea::sentences::FixType> for FixQuality {
    fn from(t: nmea::sentences::FixType) -> Self {
        use nmea::sentences::FixType as F;
        match t {
            F::Invalid => FixQuality::None,
            F::Gps => FixQuality::Gps,
            F::DGps => FixQuality::Dgps,
            F::Pps => FixQuality::Pps,
            F::Rtk => FixQuality::Rtk,
            F::FloatRtk => FixQuality::FloatRtk,
            F::Estimated => FixQuality::Estimated,
            F::Manual => FixQuality::Manual,
            F::Simulation => FixQuality::Simulation,
        }
    }
}

/// Fix dimension, as GSA reports it (or derived from GGA when no GSA was seen).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FixMode {
    #[default]
    NoFix,
    Fix2D,
    Fix3D,
}

impl FixMode {
    /// gpsd's TPV `mode` number (1 no fix, 2 2-D, 3 3-D).
    pub fn gpsd_mode(self) -> u8 {
        match self {
            FixMode::NoFix => 1,
            FixMode::Fix2D => 2,
            FixMode::Fix3D => 3,
        }
    }
}

/// One GPS epoch (emitted on GGA, merged with the epoch's RMC/VTG and the latest GSA).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct GpsFix {
    /// Local monotonic time (ms) when the GGA sentence completed.
    pub t_ms: u64,
    /// UTC time of day of the fix, ms since midnight, if the receiver sent one.
    pub utc_ms: Option<u32>,
    /// WGS84 latitude, degrees (0 when `quality` is None and no position was sent).
    pub lat_deg: f64,
    /// WGS84 longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_m: Option<f32>,
    pub quality: FixQuality,
    pub mode: FixMode,
    /// Horizontal dilution of precision.
    pub hdop: Option<f32>,
    /// Satellites used.
    pub sats: u8,
    /// Speed over ground, m/s.
    pub speed_mps: Option<f32>,
    /// Course over ground, radians clockwise from true North (the NMEA convention);
    /// see [`GpsFix::heading_enu`] for the ENU yaw.
    pub course_rad: Option<f32>,
}

impl GpsFix {
    /// Satellites needed for a horizontal fix worth using.
    pub const MIN_SATS: u8 = 4;

    /// A measured fix with a finite position, at least [`Self::MIN_SATS`] satellites
    /// and an HDOP no worse than `max_hdop` (a fix without HDOP cannot be weighted and
    /// is not usable).
    pub fn usable(&self, max_hdop: f32) -> bool {
        self.quality.is_measured()
            && self.lat_deg.is_finite()
            && self.lon_deg.is_finite()
            && self.sats >= Self::MIN_SATS
            && self
                .hdop
                .is_some_and(|h| h.is_finite() && h > 0.0 && h <= max_hdop)
    }

    /// Position in the local ENU frame, metres (east, north).
    pub fn enu(&self, frame: &LocalFrame) -> (f32, f32) {
        let (e, n) = frame.to_enu_deg(self.lat_deg, self.lon_deg);
        (e as f32, n as f32)
    }

    /// Course as an ENU yaw (radians CCW from East, in (-π, π]).
    pub fn heading_enu(&self) -> Option<f32> {
        self.course_rad
            .filter(|c| c.is_finite())
            .map(|c| crate::perception::estimator::wrap_angle(core::f32::consts::FRAC_PI_2 - c))
    }
}
