//! IMU (100 Hz, noise and drifting gyro bias) and wheel odometry (with slip)
//! stand-ins, measured from the true vehicle state.

use agent_fw::types::{ImuSample, OdomSample};

use crate::noise::{GaussMarkov, Noise};

/// IMU and odometry noise settings.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuParams {
    pub rate_hz: f64,
    /// Gyro white noise, rad/s.
    pub gyro_sigma: f64,
    /// Gyro bias magnitude (Gauss–Markov σ), rad/s, and its correlation time, s.
    pub gyro_bias_sigma: f64,
    pub gyro_bias_tau_s: f64,
    /// Accelerometer white noise, m/s².
    pub accel_sigma: f64,
    /// Odometry speed noise, fraction of speed, and systematic slip (fraction lost).
    pub odom_sigma: f64,
    pub slip: f64,
}

impl Default for ImuParams {
    fn default() -> Self {
        ImuParams {
            rate_hz: 100.0,
            gyro_sigma: 0.01,
            gyro_bias_sigma: 0.01,
            gyro_bias_tau_s: 300.0,
            accel_sigma: 0.05,
            odom_sigma: 0.02,
            slip: 0.03,
        }
    }
}

/// The simulated IMU + wheel encoders.
#[derive(Clone, Debug)]
pub struct ImuSim {
    pub params: ImuParams,
    noise: Noise,
    bias: GaussMarkov,
    next_ms: u64,
    last_v: f64,
}

impl ImuSim {
    pub fn new(params: ImuParams, seed: u64, stream: u64) -> Self {
        let mut noise = Noise::new(seed, stream);
        let bias = GaussMarkov::new(params.gyro_bias_sigma, params.gyro_bias_tau_s, &mut noise);
        ImuSim {
            params,
            noise,
            bias,
            next_ms: 0,
            last_v: 0.0,
        }
    }

    /// Samples due at `now_ms` given the true forward speed and yaw rate.
    pub fn poll(&mut self, now_ms: u64, v: f64, omega: f64) -> Option<(ImuSample, OdomSample)> {
        if now_ms < self.next_ms {
            return None;
        }
        let period = (1000.0 / self.params.rate_hz.max(1.0)) as u64;
        self.next_ms = now_ms - now_ms % period.max(1) + period;
        let dt = period as f64 / 1000.0;
        let p = &self.params;
        let accel = (v - self.last_v) / dt;
        self.last_v = v;
        let bias = self.bias.step(dt, &mut self.noise);
        let imu = ImuSample {
            t_ms: now_ms,
            gyro_z: (omega + bias + p.gyro_sigma * self.noise.gaussian()) as f32,
            accel_x: (accel + p.accel_sigma * self.noise.gaussian()) as f32,
            accel_y: (v * omega + p.accel_sigma * self.noise.gaussian()) as f32,
        };
        let slip = 1.0 + p.slip;
        let odom = OdomSample {
            t_ms: now_ms,
            v: (v * slip * (1.0 + p.odom_sigma * self.noise.gaussian())) as f32,
            omega: (omega * slip * (1.0 + p.odom_sigma * self.noise.gaussian())) as f32,
        };
        Some((imu, odom))
    }

    /// The current true gyro bias (for tests and reports).
    pub fn gyro_bias(&self) -> f64 {
        self.bias.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_at_100_hz_and_reads_the_truth() {
        let mut imu = ImuSim::new(ImuParams::default(), 5, 1);
        let mut n = 0;
        let mut gyro = 0.0;
        for t in 0..1000 {
            if let Some((i, o)) = imu.poll(t, 1.0, 0.2) {
                n += 1;
                gyro += i.gyro_z as f64;
                assert!((o.v - 1.03).abs() < 0.1, "{}", o.v);
            }
        }
        assert_eq!(n, 100);
        assert!((gyro / n as f64 - 0.2 - imu.gyro_bias()).abs() < 0.01);
    }
}
