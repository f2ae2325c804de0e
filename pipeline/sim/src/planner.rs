//! Flight planning: random waypoints in front of the rig (8–80 m away,
//! 3–40 m above ground), cruise speeds 2–15 m/s, hovers of 1–4 s, smooth and
//! sharp turns (a sharp one reaches the corner still flying the incoming
//! leg and turns at the acceleration limit). Each minimum-jerk segment is
//! stretched in time until it respects the airframe's horizontal-speed,
//! climb, descent and acceleration limits, and rejected when it would come
//! within a safety margin of a building, vehicle, tree or the ground; every
//! waypoint velocity leaves room to brake to a stop inside the envelope.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::SimError;
use crate::drone::DroneModel;
use crate::scene::Scene;
use crate::trajectory::{Flight, Segment, Wobble, quintic};

/// Flight envelope about the rig.
const RANGE_MIN_M: f64 = 8.0;
const RANGE_MAX_M: f64 = 80.0;
const ALTITUDE_MIN_M: f64 = 3.0;
const ALTITUDE_MAX_M: f64 = 40.0;
const SPEED_MIN_MPS: f64 = 2.0;
const SPEED_MAX_MPS: f64 = 15.0;

#[derive(Clone, Copy)]
struct Limits {
    speed_h: f64,
    ascent: f64,
    descent: f64,
    accel: f64,
}

impl Segment {
    fn within_limits(&self, lim: &Limits) -> bool {
        let n = (self.duration_s * 25.0).ceil() as usize + 2;
        (0..=n).all(|i| {
            let [_, v, a] = self.eval(self.duration_s * i as f64 / n as f64);
            v.xy().norm() <= lim.speed_h
                && v.z <= lim.ascent
                && -v.z <= lim.descent
                && a.norm() <= lim.accel
        })
    }
}

/// Shortest signed angle from `a` to `b`.
fn angle_diff(a: f64, b: f64) -> f64 {
    (b - a + PI).rem_euclid(TAU) - PI
}

struct Planner<'a> {
    scene: &'a Scene,
    clearance_m: f64,
    lim: Limits,
    cruise_max: f64,
}

impl Planner<'_> {
    fn in_envelope(&self, p: &Vector3<f64>) -> bool {
        let alt = p.z - self.scene.ground_z;
        let r = p.xy().norm();
        (2.5..=ALTITUDE_MAX_M + 2.0).contains(&alt) && r <= RANGE_MAX_M + 10.0 && p.norm() >= 6.0
    }

    fn sample_waypoint(&self, rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            // Mostly in front of the rig, sometimes out to the sides of the
            // fisheye's 200° field.
            let az = if rng.gen_bool(0.85) {
                rng.gen_range(-65f64..65.0)
            } else {
                rng.gen_range(-100f64..100.0)
            }
            .to_radians();
            let r = RANGE_MIN_M + (RANGE_MAX_M - RANGE_MIN_M) * rng.gen_range(0f64..1.0).powf(1.5);
            let z = self.scene.ground_z + rng.gen_range(ALTITUDE_MIN_M..ALTITUDE_MAX_M);
            let p = Vector3::new(r * az.cos(), r * az.sin(), z);
            if p.norm() >= RANGE_MIN_M && !self.scene.is_near_obstacle(&p, self.clearance_m + 1.0) {
                return p;
            }
        }
    }

    /// The shortest duration at which the quintic respects the limits.
    fn fit(
        &self,
        p0: Vector3<f64>,
        v0: Vector3<f64>,
        p1: Vector3<f64>,
        v1: Vector3<f64>,
        cruise: f64,
    ) -> Option<Segment> {
        let z = Vector3::zeros();
        let mut t = ((p1 - p0).norm() / cruise * 1.2).max(0.8);
        for _ in 0..80 {
            let seg = Segment {
                t0_s: 0.0,
                duration_s: t,
                c: quintic(p0, v0, z, p1, v1, z, t),
                yaw0: 0.0,
                yaw1: 0.0,
            };
            if seg.within_limits(&self.lim) {
                return Some(seg);
            }
            t *= 1.08;
        }
        None
    }

    fn collision_free(&self, seg: &Segment) -> bool {
        let n = (seg.duration_s / 0.1).ceil() as usize + 1;
        (0..=n).all(|i| {
            let [p, _, _] = seg.eval(seg.duration_s * i as f64 / n as f64);
            self.in_envelope(&p) && !self.scene.is_near_obstacle(&p, self.clearance_m)
        })
    }

    /// Velocity through `target` when the drone continues to `after`.
    /// Smooth: along the bisector of the two legs, slower the sharper the
    /// turn. Sharp (for turns over 60°): still along the incoming leg at
    /// 2–5 m/s, so that the turn happens after the waypoint at the
    /// acceleration limit.
    fn through_velocity(
        &self,
        p: &Vector3<f64>,
        target: &Vector3<f64>,
        after: &Vector3<f64>,
        cruise: f64,
        sharp: Option<f64>,
    ) -> Vector3<f64> {
        let (d_in, d_out) = ((target - p).normalize(), (after - target).normalize());
        let mut v = if let Some(speed) = sharp.filter(|_| d_in.dot(&d_out) < 0.5) {
            d_in * speed.min(cruise)
        } else {
            let cos_half = ((1.0 + d_in.dot(&d_out)) / 2.0).max(0.0).sqrt();
            let speed = cruise * cos_half * cos_half;
            match (d_in + d_out).try_normalize(1e-6) {
                Some(dir) if speed >= 1.0 => dir * speed,
                _ => return Vector3::zeros(),
            }
        };
        v.z = v.z.clamp(-0.7 * self.lim.descent, 0.7 * self.lim.ascent);
        // Keep room to stop: braking at half the acceleration limit from the
        // waypoint must stay in the envelope and clear of obstacles.
        for _ in 0..8 {
            let stop = v * (v.norm() / self.lim.accel);
            if (1..=6)
                .map(|k| target + stop * (f64::from(k) / 6.0))
                .all(|q| self.in_envelope(&q) && !self.scene.is_near_obstacle(&q, self.clearance_m))
            {
                return v;
            }
            v *= 0.7;
        }
        Vector3::zeros()
    }

    /// A segment braking from `(p, v)` to a stop straight ahead.
    fn brake(&self, p: Vector3<f64>, v: Vector3<f64>) -> Option<Segment> {
        let speed = v.norm();
        [0.9, 0.6].into_iter().find_map(|k| {
            let target = p + v * (speed / (2.0 * k * self.lim.accel));
            let seg = self.fit(p, v, target, Vector3::zeros(), speed.max(SPEED_MIN_MPS))?;
            self.collision_free(&seg).then_some(seg)
        })
    }
}

impl Flight {
    /// Plans a flight covering `[0, duration_s]` plus a margin.
    pub fn plan(
        model: &DroneModel,
        scene: &Scene,
        duration_s: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, SimError> {
        let d = &model.dims;
        let planner = Planner {
            scene,
            clearance_m: 2.0 + model.bounding_radius_m,
            // Margins leave room for the position-hold disturbance.
            lim: Limits {
                speed_h: d.max_speed_mps.min(SPEED_MAX_MPS) - 0.3,
                ascent: d.max_ascent_mps - 0.2,
                descent: d.max_descent_mps - 0.2,
                accel: d.max_accel_mps2 - 0.4,
            },
            cruise_max: d.max_speed_mps.min(SPEED_MAX_MPS) - 0.3,
        };
        let mut p = planner.sample_waypoint(rng);
        let mut v = Vector3::zeros();
        let mut yaw = rng.gen_range(-PI..PI);
        let mut t = 0.0;
        let mut segments = Vec::new();
        let hover = |p: Vector3<f64>, t0: f64, dur: f64, yaw0: f64, yaw1: f64| Segment {
            t0_s: t0,
            duration_s: dur,
            c: [
                p,
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
            ],
            yaw0,
            yaw1,
        };
        let first = rng.gen_range(0.3..1.5);
        segments.push(hover(p, -1.0, first + 1.0, yaw, yaw));
        t += first;
        let mut next: Option<Vector3<f64>> = None;
        while t < duration_s + 3.0 {
            let mut accepted = false;
            for attempt in 0..150 {
                let target = match (attempt, next.take()) {
                    (0, Some(n)) => n,
                    _ => planner.sample_waypoint(rng),
                };
                if (target - p).norm() < 6.0 {
                    continue;
                }
                let after = planner.sample_waypoint(rng);
                let stop = rng.gen_bool(0.2);
                let cruise = rng.gen_range(SPEED_MIN_MPS..=planner.cruise_max);
                let sharp = rng.gen_bool(0.4).then(|| rng.gen_range(2.0..5.0));
                let v_end = if stop {
                    Vector3::zeros()
                } else {
                    planner.through_velocity(&p, &target, &after, cruise, sharp)
                };
                let Some(mut seg) = planner.fit(p, v, target, v_end, cruise) else {
                    continue;
                };
                if !planner.collision_free(&seg) {
                    continue;
                }
                let heading = (target - p).y.atan2((target - p).x);
                seg.t0_s = t;
                seg.yaw0 = yaw;
                seg.yaw1 = yaw + angle_diff(yaw, heading);
                yaw = seg.yaw1;
                t += seg.duration_s;
                segments.push(seg);
                (p, v) = (target, v_end);
                if stop || v_end == Vector3::zeros() {
                    let dur = rng.gen_range(1.0..4.0);
                    let turn = if rng.gen_bool(0.5) {
                        rng.gen_range(-1.5..1.5)
                    } else {
                        0.0
                    };
                    segments.push(hover(p, t, dur, yaw, yaw + turn));
                    yaw += turn;
                    t += dur;
                } else {
                    next = Some(after);
                }
                accepted = true;
                break;
            }
            if !accepted {
                // Boxed in at speed: brake to a hover and replan from rest.
                let Some(mut seg) = (v.norm() > 0.1).then(|| planner.brake(p, v)).flatten() else {
                    return Err(SimError::Planning(format!(
                        "no feasible, collision-free segment from ({:.1}, {:.1}, {:.1}) m at t = {t:.1} s",
                        p.x, p.y, p.z
                    )));
                };
                seg.t0_s = t;
                (seg.yaw0, seg.yaw1) = (yaw, yaw);
                t += seg.duration_s;
                p = seg.eval(seg.duration_s)[0];
                v = Vector3::zeros();
                segments.push(seg);
                segments.push(hover(p, t, 1.0, yaw, yaw));
                t += 1.0;
                next = None;
            }
        }
        let end = segments.last().map_or(0.0, |s| s.t0_s + s.duration_s);
        segments.push(hover(p, end, 1e6, yaw, yaw));
        let mut wobble = [Wobble {
            amplitude_m: Vector3::zeros(),
            omega: Vector3::zeros(),
            phase: Vector3::zeros(),
        }; 3];
        for w in &mut wobble {
            let amp = Vector3::new(
                rng.gen_range(0.02..0.05),
                rng.gen_range(0.02..0.05),
                rng.gen_range(0.01..0.03),
            );
            let omega = Vector3::from_fn(|_, _| TAU / rng.gen_range(3.0..9.0));
            let phase = Vector3::from_fn(|_, _| rng.gen_range(0.0..TAU));
            *w = Wobble {
                amplitude_m: amp,
                omega,
                phase,
            };
        }
        Ok(Self { segments, wobble })
    }
}
