//! Quadrotor trajectories: a flight is a chain of minimum-jerk (quintic)
//! segments (planned by [`crate::planner`]) plus a small smooth
//! position-hold disturbance (wind, GNSS), so the drone never hovers
//! perfectly still. Position, velocity and acceleration are analytic.
//!
//! Attitude follows from differential flatness: the thrust axis is parallel
//! to `a + g·ẑ`, the yaw turns smoothly towards each segment's direction.
//! Time is seconds of reference (camera) time since the log start.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

pub(crate) const GRAVITY_MPS2: f64 = 9.80665;

/// Kinematic state of the drone (world = rig frame).
#[derive(Clone, Copy, Debug)]
pub(crate) struct DroneState {
    pub position_m: Vector3<f64>,
    pub velocity_mps: Vector3<f64>,
    pub acceleration_mps2: Vector3<f64>,
    pub world_from_body: UnitQuaternion<f64>,
}

/// One quintic piece of a flight.
#[derive(Clone, Debug)]
pub(crate) struct Segment {
    pub t0_s: f64,
    pub duration_s: f64,
    /// Position polynomial `Σ c[k] τᵏ`, τ in seconds from `t0_s`.
    pub c: [Vector3<f64>; 6],
    pub yaw0: f64,
    pub yaw1: f64,
}

/// One sinusoid per axis of the position-hold disturbance.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Wobble {
    pub amplitude_m: Vector3<f64>,
    pub omega: Vector3<f64>,
    pub phase: Vector3<f64>,
}

/// A planned flight (see [`crate::planner`] for how it is made).
#[derive(Clone, Debug)]
pub(crate) struct Flight {
    pub(crate) segments: Vec<Segment>,
    pub(crate) wobble: [Wobble; 3],
}

/// Quintic with position, velocity and acceleration fixed at both ends.
pub(crate) fn quintic(
    p0: Vector3<f64>,
    v0: Vector3<f64>,
    a0: Vector3<f64>,
    p1: Vector3<f64>,
    v1: Vector3<f64>,
    a1: Vector3<f64>,
    t: f64,
) -> [Vector3<f64>; 6] {
    let dp = p1 - p0;
    let (t2, t3) = (t * t, t * t * t);
    [
        p0,
        v0,
        a0 / 2.0,
        (dp * 20.0 - (v1 * 8.0 + v0 * 12.0) * t - (a0 * 3.0 - a1) * t2) / (2.0 * t3),
        (dp * -30.0 + (v1 * 14.0 + v0 * 16.0) * t + (a0 * 3.0 - a1 * 2.0) * t2) / (2.0 * t3 * t),
        (dp * 12.0 - (v1 + v0) * 6.0 * t - (a0 - a1) * t2) / (2.0 * t3 * t2),
    ]
}

impl Segment {
    /// Position, velocity and acceleration `tau` seconds into the segment.
    pub fn eval(&self, tau: f64) -> [Vector3<f64>; 3] {
        let c = &self.c;
        let p = c[0] + (c[1] + (c[2] + (c[3] + (c[4] + c[5] * tau) * tau) * tau) * tau) * tau;
        let v =
            c[1] + (c[2] * 2.0 + (c[3] * 3.0 + (c[4] * 4.0 + c[5] * 5.0 * tau) * tau) * tau) * tau;
        let a = c[2] * 2.0 + (c[3] * 6.0 + (c[4] * 12.0 + c[5] * 20.0 * tau) * tau) * tau;
        [p, v, a]
    }

    fn yaw(&self, tau: f64) -> f64 {
        let s = (tau / self.duration_s).clamp(0.0, 1.0);
        let blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        self.yaw0 + (self.yaw1 - self.yaw0) * blend
    }
}

impl Flight {
    /// A drone flying a straight line at constant velocity, at
    /// `position_m` at t = 0 (tests; zero velocity hovers).
    #[cfg(test)]
    pub fn straight(position_m: Vector3<f64>, velocity_mps: Vector3<f64>) -> Self {
        let z = Vector3::zeros();
        let yaw = velocity_mps.y.atan2(velocity_mps.x);
        let seg = Segment {
            t0_s: -1e3,
            duration_s: 1e6,
            c: [position_m - velocity_mps * 1e3, velocity_mps, z, z, z, z],
            yaw0: yaw,
            yaw1: yaw,
        };
        let still = Wobble {
            amplitude_m: z,
            omega: z,
            phase: z,
        };
        Self {
            segments: vec![seg],
            wobble: [still; 3],
        }
    }

    fn segment_at(&self, t_s: f64) -> &Segment {
        let i = self.segments.partition_point(|s| s.t0_s <= t_s);
        &self.segments[i.saturating_sub(1)]
    }

    /// Full state at reference time `t_s`.
    pub fn state(&self, t_s: f64) -> DroneState {
        let seg = self.segment_at(t_s);
        let tau = (t_s - seg.t0_s).clamp(0.0, seg.duration_s);
        let [mut p, mut v, mut a] = seg.eval(tau);
        for w in &self.wobble {
            for k in 0..3 {
                let (s, c) = (w.omega[k] * t_s + w.phase[k]).sin_cos();
                p[k] += w.amplitude_m[k] * s;
                v[k] += w.amplitude_m[k] * w.omega[k] * c;
                a[k] -= w.amplitude_m[k] * w.omega[k] * w.omega[k] * s;
            }
        }
        let thrust = (a + Vector3::new(0.0, 0.0, GRAVITY_MPS2)).normalize();
        let yaw = seg.yaw(tau);
        let heading = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let b2 = thrust.cross(&heading).normalize();
        let b1 = b2.cross(&thrust);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, thrust]));
        DroneState {
            position_m: p,
            velocity_mps: v,
            acceleration_mps2: a,
            world_from_body: UnitQuaternion::from_rotation_matrix(&rot),
        }
    }
}

#[cfg(test)]
mod tests;
