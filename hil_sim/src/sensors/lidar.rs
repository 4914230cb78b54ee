//! 2-D LIDAR stand-in: beams ray-cast against the world raster at 10 Hz, with
//! range noise.

use agent_fw::types::{LidarScan, MAX_BEAMS};

use crate::noise::Noise;
use crate::world::World;

#[derive(Clone, Debug, PartialEq)]
pub struct LidarParams {
    pub rate_hz: f64,
    pub beams: usize,
    pub range_max: f64,
    pub range_sigma: f64,
}

impl Default for LidarParams {
    fn default() -> Self {
        LidarParams {
            rate_hz: 10.0,
            beams: 180,
            range_max: 30.0,
            range_sigma: 0.02,
        }
    }
}

#[derive(Clone, Debug)]
pub struct LidarSim {
    pub params: LidarParams,
    noise: Noise,
    next_ms: u64,
}

impl LidarSim {
    pub fn new(params: LidarParams, seed: u64, stream: u64) -> Self {
        LidarSim {
            params,
            noise: Noise::new(seed, stream),
            next_ms: 0,
        }
    }

    /// A full 360° scan from pose `(x, y, yaw)` if one is due at `now_ms`.
    pub fn poll(
        &mut self,
        now_ms: u64,
        world: &World,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> Option<LidarScan> {
        if now_ms < self.next_ms {
            return None;
        }
        let period = (1000.0 / self.params.rate_hz.max(0.1)) as u64;
        self.next_ms = now_ms - now_ms % period.max(1) + period;
        let beams = self.params.beams.clamp(1, MAX_BEAMS);
        let inc = std::f64::consts::TAU / beams as f64;
        let angle_min = -std::f64::consts::PI;
        let mut ranges = heapless::Vec::new();
        for i in 0..beams {
            let a = angle_min + i as f64 * inc;
            let r = match world.ray_cast(x, y, yaw + a, self.params.range_max) {
                Some(r) => (r + self.params.range_sigma * self.noise.gaussian()).max(0.05),
                None => f64::INFINITY,
            };
            let _ = ranges.push(r as f32);
        }
        Some(LidarScan {
            t_ms: now_ms,
            angle_min: angle_min as f32,
            angle_increment: inc as f32,
            range_max: self.params.range_max as f32,
            ranges,
        })
    }
}
