//! A `sensor_msgs/PointCloud2` flattened to the 2-D scan the occupancy map
//! takes, for robots whose LIDAR driver publishes a cloud (a 3-D LIDAR, or a
//! 2-D one through a cloud pipeline): the points of a height band around the
//! laser are binned by bearing, and each bin keeps its nearest point.
//!
//! The cloud's layout is read from its fields (`x`, `y`, `z` as FLOAT32 or
//! FLOAT64, either byte order); a layout without them, or a buffer shorter
//! than it claims, drops the cloud ([`Dropped::NotFinite`]); NaN or infinite
//! points are skipped. Nothing here indexes out of bounds or panics on input.

use crate::types::{LidarScan, MAX_BEAMS};

use super::convert::Dropped;

/// `sensor_msgs/PointField` datatypes Outrider reads.
pub const FLOAT32: u8 = 7;
pub const FLOAT64: u8 = 8;

/// One `sensor_msgs/PointField`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldIn<'a> {
    pub name: &'a str,
    pub offset: u32,
    pub datatype: u8,
}

/// A `PointCloud2`'s layout and bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CloudIn<'a> {
    pub fields: &'a [FieldIn<'a>],
    pub is_bigendian: bool,
    pub point_step: u32,
    pub width: u32,
    pub height: u32,
    pub row_step: u32,
    pub data: &'a [u8],
}

/// How a cloud is flattened (the `[ros]` table's `cloud_*` keys).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flatten {
    /// Points with `z` in `[z_min, z_max]` (the cloud's frame, metres) count.
    pub z_min: f32,
    pub z_max: f32,
    /// Nearer points are the robot itself.
    pub range_min: f32,
    pub range_max: f32,
    /// Bearing bins over the full circle (at most [`MAX_BEAMS`]).
    pub beams: usize,
}

impl Default for Flatten {
    fn default() -> Self {
        Flatten {
            z_min: -0.2,
            z_max: 0.5,
            range_min: 0.3,
            range_max: 30.0,
            beams: MAX_BEAMS,
        }
    }
}

/// The fields of a cloud of packed float32 `x`, `y`, `z` at offsets 0, 4, 8
/// (the common layout; other fields may follow within `point_step`).
pub const XYZ32: [FieldIn<'static>; 3] = [
    FieldIn {
        name: "x",
        offset: 0,
        datatype: FLOAT32,
    },
    FieldIn {
        name: "y",
        offset: 4,
        datatype: FLOAT32,
    },
    FieldIn {
        name: "z",
        offset: 8,
        datatype: FLOAT32,
    },
];

/// Points a cloud may hold at most (a 128-beam LIDAR at 2048 columns is 262 144).
pub const MAX_CLOUD_POINTS: u64 = 1 << 20;

#[derive(Clone, Copy)]
struct Field {
    offset: usize,
    f64: bool,
}

fn field(cloud: &CloudIn<'_>, name: &str) -> Option<Field> {
    let f = cloud.fields.iter().find(|f| f.name == name)?;
    let f64 = match f.datatype {
        FLOAT32 => false,
        FLOAT64 => true,
        _ => return None,
    };
    let size = if f64 { 8 } else { 4 };
    let offset = usize::try_from(f.offset).ok()?;
    (offset + size <= cloud.point_step as usize).then_some(Field { offset, f64 })
}

fn read(point: &[u8], f: Field, big: bool) -> Option<f32> {
    if f.f64 {
        let b: [u8; 8] = point.get(f.offset..f.offset + 8)?.try_into().ok()?;
        Some(if big {
            f64::from_be_bytes(b)
        } else {
            f64::from_le_bytes(b)
        } as f32)
    } else {
        let b: [u8; 4] = point.get(f.offset..f.offset + 4)?.try_into().ok()?;
        Some(if big {
            f32::from_be_bytes(b)
        } else {
            f32::from_le_bytes(b)
        })
    }
}

/// The cloud as a scan from bearing −π in `cfg.beams` steps (see the module doc).
pub fn flatten(t_ms: u64, cloud: &CloudIn<'_>, cfg: &Flatten) -> Result<LidarScan, Dropped> {
    let bad = Dropped::NotFinite;
    let (Some(fx), Some(fy), Some(fz)) = (field(cloud, "x"), field(cloud, "y"), field(cloud, "z"))
    else {
        return Err(bad);
    };
    let points = u64::from(cloud.width) * u64::from(cloud.height);
    let (step, row_step) = (cloud.point_step as usize, cloud.row_step as usize);
    let needed = (cloud.height as usize).saturating_mul(row_step);
    let usable = step > 0
        && points <= MAX_CLOUD_POINTS
        && row_step >= (cloud.width as usize).saturating_mul(step)
        && needed <= cloud.data.len()
        && (1..=MAX_BEAMS).contains(&cfg.beams)
        && cfg.range_max.is_finite()
        && cfg.range_max > 0.0;
    if !usable {
        return Err(bad);
    }
    let mut ranges: heapless::Vec<f32, MAX_BEAMS> = heapless::Vec::new();
    for _ in 0..cfg.beams {
        let _ = ranges.push(f32::INFINITY);
    }
    let inc = core::f32::consts::TAU / cfg.beams as f32;
    for row in cloud
        .data
        .chunks(row_step.max(1))
        .take(cloud.height as usize)
    {
        for p in row.chunks_exact(step).take(cloud.width as usize) {
            let (Some(x), Some(y), Some(z)) = (
                read(p, fx, cloud.is_bigendian),
                read(p, fy, cloud.is_bigendian),
                read(p, fz, cloud.is_bigendian),
            ) else {
                continue;
            };
            if !(x.is_finite() && y.is_finite() && z.is_finite()) || z < cfg.z_min || z > cfg.z_max
            {
                continue;
            }
            let r = x.hypot(y);
            if r < cfg.range_min || r >= cfg.range_max {
                continue;
            }
            let bin = ((y.atan2(x) + core::f32::consts::PI) / inc) as usize;
            if let Some(slot) = ranges.get_mut(bin.min(cfg.beams - 1))
                && r < *slot
            {
                *slot = r;
            }
        }
    }
    Ok(LidarScan {
        t_ms,
        angle_min: -core::f32::consts::PI,
        angle_increment: inc,
        range_max: cfg.range_max,
        ranges,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 16-byte points (x, y, z, intensity), little endian, one row.
    fn bytes(points: &[[f32; 3]]) -> Vec<u8> {
        points
            .iter()
            .flat_map(|p| p.iter().chain(&[7.0f32]).flat_map(|v| v.to_le_bytes()))
            .collect()
    }

    fn cloud<'a>(data: &'a [u8], n: u32) -> CloudIn<'a> {
        CloudIn {
            fields: &XYZ32,
            is_bigendian: false,
            point_step: 16,
            width: n,
            height: 1,
            row_step: 16 * n,
            data,
        }
    }

    fn bin_of(bearing: f32, beams: usize) -> usize {
        ((bearing + core::f32::consts::PI) / (core::f32::consts::TAU / beams as f32)) as usize
    }

    #[test]
    fn points_in_the_band_become_the_nearest_return_of_their_bearing() {
        let pts = [
            [5.0, 0.0, 0.1],  // ahead, 5 m
            [4.0, 0.0, 0.0],  // ahead, nearer: kept
            [0.0, 3.0, 0.2],  // left, 3 m
            [0.0, -2.0, 2.0], // right but above the band: ignored
            [0.1, 0.1, 0.0],  // the robot itself: ignored
            [f32::NAN, 1.0, 0.0],
            [-40.0, 0.0, 0.0], // beyond range_max
        ];
        let data = bytes(&pts);
        let s = flatten(9, &cloud(&data, pts.len() as u32), &Flatten::default()).expect("scan");
        assert_eq!((s.t_ms, s.ranges.len()), (9, MAX_BEAMS));
        assert_eq!(s.ranges[bin_of(0.0, MAX_BEAMS)], 4.0);
        assert_eq!(
            s.ranges[bin_of(core::f32::consts::FRAC_PI_2, MAX_BEAMS)],
            3.0
        );
        let returns = s.ranges.iter().filter(|r| r.is_finite()).count();
        assert_eq!(returns, 2);
    }

    #[test]
    fn big_endian_float64_clouds_read_the_same() {
        let fields = [
            FieldIn {
                name: "z",
                offset: 16,
                datatype: FLOAT64,
            },
            FieldIn {
                name: "x",
                offset: 0,
                datatype: FLOAT64,
            },
            FieldIn {
                name: "y",
                offset: 8,
                datatype: FLOAT64,
            },
        ];
        let data: Vec<u8> = [2.0f64, -2.0, 0.0]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let c = CloudIn {
            fields: &fields,
            is_bigendian: true,
            point_step: 24,
            width: 1,
            height: 1,
            row_step: 24,
            data: &data,
        };
        let s = flatten(0, &c, &Flatten::default()).expect("scan");
        let want = bin_of(-core::f32::consts::FRAC_PI_4, MAX_BEAMS);
        assert!((s.ranges[want] - 8.0f32.sqrt()).abs() < 1e-5);
    }

    #[test]
    fn clouds_whose_layout_does_not_add_up_are_dropped() {
        let data = bytes(&[[1.0, 0.0, 0.0]]);
        let ok = cloud(&data, 1);
        assert!(flatten(0, &ok, &Flatten::default()).is_ok());
        let short = CloudIn {
            width: 2,
            row_step: 32,
            ..ok
        };
        let no_z = CloudIn {
            fields: &XYZ32[..2],
            ..ok
        };
        let mut ints = XYZ32;
        ints[0].datatype = 2;
        let int_x = CloudIn {
            fields: &ints,
            ..ok
        };
        let mut past_point = XYZ32;
        past_point[0].offset = 14;
        let overhang = CloudIn {
            fields: &past_point,
            ..ok
        };
        let zero_step = CloudIn {
            point_step: 0,
            ..ok
        };
        for (what, c) in [
            ("data shorter than its rows", short),
            ("no z field", no_z),
            ("an integer x", int_x),
            ("a field past the point", overhang),
            ("a zero point step", zero_step),
        ] {
            assert_eq!(
                flatten(0, &c, &Flatten::default()),
                Err(Dropped::NotFinite),
                "{what}"
            );
        }
        let no_beams = Flatten {
            beams: 0,
            ..Flatten::default()
        };
        assert_eq!(flatten(0, &ok, &no_beams), Err(Dropped::NotFinite));
    }
}
