//! The estimator's health flag, reported in telemetry: a pure function of how
//! long ago GPS last confirmed the pose and how uncertain the pose is.

use shared_msgs::msg::EstimatorHealth;

use super::config::EstimatorConfig;

/// What the health decision looks at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HealthInputs {
    /// A position exists (initialised from GPS or given).
    pub has_position: bool,
    /// The heading is known (from motion, GPS course or given).
    pub has_heading: bool,
    /// ms since the position was last confirmed (GPS accepted, or set).
    pub since_fix_ms: u64,
    /// Position σ along the major axis of the covariance ellipse, m.
    pub sigma_xy_m: f32,
    /// Heading σ, rad.
    pub sigma_yaw_rad: f32,
}

/// Ok / Degraded / Lost from the thresholds in `cfg`.
pub fn assess(cfg: &EstimatorConfig, h: &HealthInputs) -> EstimatorHealth {
    let finite = h.sigma_xy_m.is_finite() && h.sigma_yaw_rad.is_finite();
    if !h.has_position
        || !finite
        || h.since_fix_ms > cfg.lost_after_ms
        || h.sigma_xy_m > cfg.lost_sigma_m
    {
        EstimatorHealth::Lost
    } else if !h.has_heading
        || h.since_fix_ms > cfg.degraded_after_ms
        || h.sigma_xy_m > cfg.degraded_sigma_m
        || h.sigma_yaw_rad > cfg.degraded_yaw_sigma_rad
    {
        EstimatorHealth::Degraded
    } else {
        EstimatorHealth::Ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> HealthInputs {
        HealthInputs {
            has_position: true,
            has_heading: true,
            since_fix_ms: 100,
            sigma_xy_m: 0.5,
            sigma_yaw_rad: 0.05,
        }
    }

    #[test]
    fn each_threshold_moves_the_flag() {
        let cfg = EstimatorConfig::default();
        assert_eq!(assess(&cfg, &good()), EstimatorHealth::Ok);
        let cases = [
            (
                HealthInputs {
                    has_position: false,
                    ..good()
                },
                EstimatorHealth::Lost,
            ),
            (
                HealthInputs {
                    has_heading: false,
                    ..good()
                },
                EstimatorHealth::Degraded,
            ),
            (
                HealthInputs {
                    since_fix_ms: cfg.degraded_after_ms + 1,
                    ..good()
                },
                EstimatorHealth::Degraded,
            ),
            (
                HealthInputs {
                    since_fix_ms: cfg.lost_after_ms + 1,
                    ..good()
                },
                EstimatorHealth::Lost,
            ),
            (
                HealthInputs {
                    sigma_xy_m: cfg.degraded_sigma_m + 0.1,
                    ..good()
                },
                EstimatorHealth::Degraded,
            ),
            (
                HealthInputs {
                    sigma_xy_m: f32::NAN,
                    ..good()
                },
                EstimatorHealth::Lost,
            ),
            (
                HealthInputs {
                    sigma_yaw_rad: cfg.degraded_yaw_sigma_rad + 0.1,
                    ..good()
                },
                EstimatorHealth::Degraded,
            ),
        ];
        for (inputs, want) in cases {
            assert_eq!(assess(&cfg, &inputs), want, "{inputs:?}");
        }
    }

    /// Every threshold is strict: a value exactly at it keeps the better flag.
    #[test]
    fn a_value_at_a_threshold_keeps_the_better_flag() {
        let cfg = EstimatorConfig::default();
        let at = |h: HealthInputs| assess(&cfg, &h);
        let ok = EstimatorHealth::Ok;
        let degraded = EstimatorHealth::Degraded;
        assert_eq!(
            at(HealthInputs {
                since_fix_ms: cfg.degraded_after_ms,
                ..good()
            }),
            ok
        );
        assert_eq!(
            at(HealthInputs {
                since_fix_ms: cfg.lost_after_ms,
                ..good()
            }),
            degraded
        );
        assert_eq!(
            at(HealthInputs {
                sigma_xy_m: cfg.degraded_sigma_m,
                ..good()
            }),
            ok
        );
        assert_eq!(
            at(HealthInputs {
                sigma_xy_m: cfg.lost_sigma_m,
                ..good()
            }),
            degraded
        );
        assert_eq!(
            at(HealthInputs {
                sigma_xy_m: cfg.lost_sigma_m + 0.01,
                ..good()
            }),
            EstimatorHealth::Lost
        );
        assert_eq!(
            at(HealthInputs {
                sigma_yaw_rad: cfg.degraded_yaw_sigma_rad,
                ..good()
            }),
            ok
        );
    }
}
