//! The filter arithmetic: a 5-state EKF [x, y, yaw, v, gyro_bias] on nalgebra
//! fixed-size f32 matrices. One prediction (unicycle driven by the gyro and the
//! forward acceleration) and one generic gated measurement update that every
//! sensor uses. A step whose result is not finite is discarded, never committed.

use nalgebra::{SMatrix, SVector};

use super::wrap_angle;

/// State dimension.
pub const N: usize = 5;
/// State indices.
pub const IX: usize = 0;
pub const IY: usize = 1;
pub const IYAW: usize = 2;
pub const IV: usize = 3;
pub const IBG: usize = 4;

pub type State = SVector<f32, N>;
pub type Cov = SMatrix<f32, N, N>;

/// Inputs of one prediction step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    pub dt: f32,
    /// Measured yaw rate, rad/s.
    pub omega: f32,
    /// True if `omega` comes from the gyro and carries the estimated bias.
    pub biased: bool,
    /// Forward acceleration, m/s², if integrated.
    pub accel: Option<f32>,
    /// Propagate the position (false while the heading is still unknown).
    pub move_position: bool,
}

/// Process noise densities (per √s), see `EstimatorConfig`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessNoise {
    pub position: f32,
    pub yaw: f32,
    pub speed: f32,
    pub bias: f32,
}

/// Outcome of a measurement update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Update {
    /// Applied; squared Mahalanobis distance of the innovation.
    Accepted { d2: f32 },
    /// Outside the gate; nothing changed.
    Rejected { d2: f32 },
    /// The innovation covariance was not positive definite or the result not finite.
    Numeric,
}

/// State and covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ekf {
    pub x: State,
    pub p: Cov,
}

fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f32, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

impl Ekf {
    pub fn new(x: State, p: Cov) -> Self {
        Ekf { x, p }
    }

    /// Adds `q × dt` process noise without moving the mean (IMU gaps).
    pub fn inflate(&mut self, q: &ProcessNoise, dt: f32) {
        let qd = Self::q_diag(q, dt);
        for (i, v) in qd.iter().enumerate() {
            self.p[(i, i)] += v;
        }
    }

    fn q_diag(q: &ProcessNoise, dt: f32) -> [f32; N] {
        [
            q.position * q.position * dt,
            q.position * q.position * dt,
            q.yaw * q.yaw * dt,
            q.speed * q.speed * dt,
            q.bias * q.bias * dt,
        ]
    }

    /// One prediction step. Returns false (and changes nothing) if the result is not finite.
    pub fn predict(&mut self, m: &Motion, q: &ProcessNoise) -> bool {
        let dt = m.dt;
        let (s, c) = libm::sincosf(self.x[IYAW]);
        let v = self.x[IV];
        let bias = if m.biased { self.x[IBG] } else { 0.0 };
        let mut x = self.x;
        let mut f = Cov::identity();
        if m.move_position {
            x[IX] += v * c * dt;
            x[IY] += v * s * dt;
            f[(IX, IYAW)] = -v * s * dt;
            f[(IX, IV)] = c * dt;
            f[(IY, IYAW)] = v * c * dt;
            f[(IY, IV)] = s * dt;
        }
        x[IYAW] = wrap_angle(x[IYAW] + (m.omega - bias) * dt);
        if m.biased {
            f[(IYAW, IBG)] = -dt;
        }
        if let Some(a) = m.accel {
            x[IV] += a * dt;
        }
        let mut p = f * self.p * f.transpose();
        for (i, v) in Self::q_diag(q, dt).iter().enumerate() {
            p[(i, i)] += v;
        }
        self.commit(x, p)
    }

    /// Squared Mahalanobis distance of innovation `y` for measurement matrix `h`
    /// and noise `r`, with the innovation covariance's inverse; None if singular.
    pub fn mahalanobis<const M: usize>(
        &self,
        y: &SVector<f32, M>,
        h: &SMatrix<f32, M, N>,
        r: &SMatrix<f32, M, M>,
    ) -> Option<(f32, SMatrix<f32, M, M>)> {
        let s = h * self.p * h.transpose() + r;
        let s_inv = s.cholesky()?.inverse();
        let d2 = (y.transpose() * s_inv * y)[(0, 0)];
        (d2.is_finite() && d2 >= 0.0).then_some((d2, s_inv))
    }

    /// Gated update with innovation `y = z − h(x)` (angles already wrapped).
    /// `gate` is a χ² threshold on the Mahalanobis distance; None accepts all.
    pub fn update<const M: usize>(
        &mut self,
        y: &SVector<f32, M>,
        h: &SMatrix<f32, M, N>,
        r: &SMatrix<f32, M, M>,
        gate: Option<f32>,
    ) -> Update {
        if !all_finite(y) || !all_finite(r) {
            return Update::Numeric;
        }
        let Some((d2, s_inv)) = self.mahalanobis(y, h, r) else {
            return Update::Numeric;
        };
        if gate.is_some_and(|g| d2 > g) {
            return Update::Rejected { d2 };
        }
        let k = self.p * h.transpose() * s_inv;
        let mut x = self.x + k * y;
        x[IYAW] = wrap_angle(x[IYAW]);
        // Joseph form keeps P symmetric positive semi-definite in f32.
        let i_kh = Cov::identity() - k * h;
        let p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        if self.commit(x, p) {
            Update::Accepted { d2 }
        } else {
            Update::Numeric
        }
    }

    fn commit(&mut self, x: State, p: Cov) -> bool {
        let p = (p + p.transpose()) * 0.5;
        if !all_finite(&x) || !all_finite(&p) || (0..N).any(|i| p[(i, i)] < 0.0) {
            return false;
        }
        self.x = x;
        self.p = p;
        true
    }

    /// Replaces the position and its covariance (cross terms cleared).
    pub fn set_position(&mut self, x: f32, y: f32, var: f32) {
        self.x[IX] = x;
        self.x[IY] = y;
        for i in 0..N {
            for j in [IX, IY] {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
        }
        self.p[(IX, IX)] = var;
        self.p[(IY, IY)] = var;
    }

    /// Replaces the heading and its variance (cross terms cleared).
    pub fn set_yaw(&mut self, yaw: f32, var: f32) {
        self.x[IYAW] = wrap_angle(yaw);
        for i in 0..N {
            self.p[(i, IYAW)] = 0.0;
            self.p[(IYAW, i)] = 0.0;
        }
        self.p[(IYAW, IYAW)] = var;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise() -> ProcessNoise {
        ProcessNoise {
            position: 0.05,
            yaw: 0.01,
            speed: 0.3,
            bias: 0.0005,
        }
    }

    #[test]
    fn straight_drive_moves_along_the_heading() {
        let mut x = State::zeros();
        x[IYAW] = core::f32::consts::FRAC_PI_2;
        x[IV] = 2.0;
        let mut ekf = Ekf::new(x, Cov::identity() * 0.01);
        let m = Motion {
            dt: 0.5,
            omega: 0.0,
            biased: true,
            accel: None,
            move_position: true,
        };
        assert!(ekf.predict(&m, &noise()));
        assert!(ekf.x[IX].abs() < 1e-5);
        assert!((ekf.x[IY] - 1.0).abs() < 1e-5);
        // Heading uncertainty turns into cross-track (x) uncertainty.
        assert!(ekf.p[(IX, IX)] > ekf.p[(IY, IY)]);
    }

    #[test]
    fn a_gated_update_rejects_an_outlier_and_accepts_an_inlier() {
        let mut ekf = Ekf::new(State::zeros(), Cov::identity());
        let mut h = SMatrix::<f32, 2, N>::zeros();
        h[(0, IX)] = 1.0;
        h[(1, IY)] = 1.0;
        let r = SMatrix::<f32, 2, 2>::identity();
        let far = SVector::<f32, 2>::new(50.0, 0.0);
        assert!(matches!(
            ekf.update(&far, &h, &r, Some(13.8)),
            Update::Rejected { .. }
        ));
        assert_eq!(ekf.x, State::zeros());
        let near = SVector::<f32, 2>::new(1.0, 0.0);
        assert!(matches!(
            ekf.update(&near, &h, &r, Some(13.8)),
            Update::Accepted { .. }
        ));
        // Equal prior and measurement variance: the estimate moves half-way.
        assert!((ekf.x[IX] - 0.5).abs() < 1e-5);
        assert!((ekf.p[(IX, IX)] - 0.5).abs() < 1e-5);
    }

    #[test]
    fn a_non_finite_measurement_changes_nothing() {
        let mut ekf = Ekf::new(State::zeros(), Cov::identity());
        let mut h = SMatrix::<f32, 1, N>::zeros();
        h[(0, IV)] = 1.0;
        let r = SMatrix::<f32, 1, 1>::identity();
        let y = SVector::<f32, 1>::new(f32::NAN);
        assert_eq!(ekf.update(&y, &h, &r, None), Update::Numeric);
        assert_eq!(ekf.p, Cov::identity());
    }
}
