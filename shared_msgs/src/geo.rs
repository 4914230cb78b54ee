//! Positions: WGS84 in fixed point (1e-7 degree, as u-blox and MAVLink carry it)
//! and local East-North-Up metres relative to the mission datum.

use serde::{Deserialize, Serialize};

/// Degrees per fixed-point unit.
pub const DEG_PER_UNIT: f64 = 1e-7;

/// A WGS84 position in 1e-7 degree units (about 1.1 cm of latitude).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct GeoPoint {
    pub lat_e7: i32,
    pub lon_e7: i32,
}

impl GeoPoint {
    /// From degrees; out-of-range inputs are clamped to the valid WGS84 range.
    pub fn from_degrees(lat: f64, lon: f64) -> Self {
        let lat = lat.clamp(-90.0, 90.0);
        let lon = lon.clamp(-180.0, 180.0);
        GeoPoint {
            lat_e7: libm::round(lat / DEG_PER_UNIT) as i32,
            lon_e7: libm::round(lon / DEG_PER_UNIT) as i32,
        }
    }
    pub fn lat_deg(&self) -> f64 {
        self.lat_e7 as f64 * DEG_PER_UNIT
    }
    pub fn lon_deg(&self) -> f64 {
        self.lon_e7 as f64 * DEG_PER_UNIT
    }
}

/// A point in the local ENU frame of the mission datum, in metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Enu {
    pub e: f32,
    pub n: f32,
}

impl Enu {
    pub const fn new(e: f32, n: f32) -> Self {
        Enu { e, n }
    }
    pub fn distance(&self, other: &Enu) -> f32 {
        libm::hypotf(self.e - other.e, self.n - other.n)
    }
}

/// WGS84 semi-major axis (m).
const WGS84_A: f64 = 6_378_137.0;
/// WGS84 first eccentricity squared.
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// A local tangent-plane frame anchored at a datum. Uses the exact geodetic →
/// ECEF → ENU transform, so it holds over the kilometres of a mission.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    datum: GeoPoint,
    sin_lat: f64,
    cos_lat: f64,
    sin_lon: f64,
    cos_lon: f64,
    ecef0: [f64; 3],
}

fn ecef(lat_rad: f64, lon_rad: f64) -> [f64; 3] {
    let (sl, cl) = (libm::sin(lat_rad), libm::cos(lat_rad));
    let (so, co) = (libm::sin(lon_rad), libm::cos(lon_rad));
    let n = WGS84_A / libm::sqrt(1.0 - WGS84_E2 * sl * sl);
    [n * cl * co, n * cl * so, n * (1.0 - WGS84_E2) * sl]
}

impl LocalFrame {
    pub fn new(datum: GeoPoint) -> Self {
        let lat = datum.lat_deg().to_radians();
        let lon = datum.lon_deg().to_radians();
        LocalFrame {
            datum,
            sin_lat: libm::sin(lat),
            cos_lat: libm::cos(lat),
            sin_lon: libm::sin(lon),
            cos_lon: libm::cos(lon),
            ecef0: ecef(lat, lon),
        }
    }
    pub fn datum(&self) -> GeoPoint {
        self.datum
    }
    /// WGS84 (degrees) → local ENU metres (height assumed equal to the datum's).
    pub fn to_enu_deg(&self, lat: f64, lon: f64) -> (f64, f64) {
        let p = ecef(lat.to_radians(), lon.to_radians());
        let d = [
            p[0] - self.ecef0[0],
            p[1] - self.ecef0[1],
            p[2] - self.ecef0[2],
        ];
        let e = -self.sin_lon * d[0] + self.cos_lon * d[1];
        let n = -self.sin_lat * self.cos_lon * d[0] - self.sin_lat * self.sin_lon * d[1]
            + self.cos_lat * d[2];
        (e, n)
    }
    pub fn to_enu(&self, p: GeoPoint) -> Enu {
        let (e, n) = self.to_enu_deg(p.lat_deg(), p.lon_deg());
        Enu::new(e as f32, n as f32)
    }
    /// Local ENU metres → WGS84 degrees (iterated inverse of [`Self::to_enu_deg`]).
    pub fn to_geo_deg(&self, e: f64, n: f64) -> (f64, f64) {
        // Start from the spherical approximation and correct twice: error < 1 mm over 10 km.
        let m_per_deg_lat = 111_132.954;
        let m_per_deg_lon = 111_319.49 * self.cos_lat;
        let mut lat = self.datum.lat_deg() + n / m_per_deg_lat;
        let mut lon = self.datum.lon_deg() + e / m_per_deg_lon.max(1e-6);
        for _ in 0..3 {
            let (ee, nn) = self.to_enu_deg(lat, lon);
            lat += (n - nn) / m_per_deg_lat;
            lon += (e - ee) / m_per_deg_lon.max(1e-6);
        }
        (lat, lon)
    }
    pub fn to_geo(&self, p: Enu) -> GeoPoint {
        let (lat, lon) = self.to_geo_deg(p.e as f64, p.n as f64);
        GeoPoint::from_degrees(lat, lon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enu_round_trip_is_centimetre_exact() {
        let frame = LocalFrame::new(GeoPoint::from_degrees(42.3601, -71.0942));
        for &(e, n) in &[
            (0.0, 0.0),
            (120.5, -33.25),
            (-850.0, 910.0),
            (2500.0, 2500.0),
        ] {
            let g = frame.to_geo(Enu::new(e, n));
            let back = frame.to_enu(g);
            assert!((back.e - e).abs() < 0.02, "e {e} -> {}", back.e);
            assert!((back.n - n).abs() < 0.02, "n {n} -> {}", back.n);
        }
    }

    #[test]
    fn one_degree_of_latitude_is_about_111_km() {
        let frame = LocalFrame::new(GeoPoint::from_degrees(0.0, 0.0));
        let (e, n) = frame.to_enu_deg(0.01, 0.0);
        assert!(e.abs() < 1e-6);
        assert!((n - 1105.7).abs() < 1.0, "{n}");
    }
}
