//! Everything a run is built from, derived from the seed: the world (scene,
//! flight, lighting), the rig (mounts, sensors and their clocks), the
//! camera's cached rays and rendered background; and the schedule of every
//! sensor frame, each on its own clock, in order of when its data is
//! complete.

use uavcast_geometry::MeiCamera;

use crate::camera_render::{Background, CameraRays};
use crate::clocks::SensorClock;
use crate::drone::DroneModel;
use crate::image_pipeline::Exposure;
use crate::lidar::{LIDAR_PERIOD_NS, Lidar};
use crate::mounts::Mounts;
use crate::radar::{RADAR_PERIOD_NS, Radar};
use crate::rng::{Stream, mix64, stream_rng};
use crate::scan_pattern::ScanPattern;
use crate::scene::Scene;
use crate::sky::Sky;
use crate::trajectory::Flight;
use crate::world::{Lighting, World};
use crate::{SimConfig, SimError};

pub(crate) const CAMERA_FPS: f64 = 30.0;
pub(crate) const LEICA_HZ: f64 = 20.0;
/// Phase of the total station's 20 Hz fixes, in periods.
const LEICA_PHASE: f64 = 0.37;
/// Camera readout after the exposure ends, s.
const CAMERA_READOUT_S: f64 = 0.008;
/// Radar chirp burst and on-chip processing after the frame stamp, s.
const RADAR_PROCESSING_S: f64 = 0.015;

/// One sensor frame to simulate.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Event {
    Camera { index: usize, t_mid_s: f64 },
    Lidar { sensor: usize, stamp_ns: i64 },
    Radar { stamp_ns: i64 },
    Leica { t_s: f64 },
}

/// The built run.
pub(crate) struct Setup {
    pub world: World,
    pub sky: Sky,
    pub mounts: Mounts,
    /// Avia, Mid-360.
    pub lidars: [Lidar; 2],
    pub radar: Radar,
    pub rays: CameraRays,
    pub background: Background,
    pub exposure: Exposure,
    /// Key of the camera's per-frame noise.
    pub camera_key: u64,
}

/// The run's geometry from its seed: where the sensors sit, the scene, the
/// airframe and its flight (what [`crate::flight_preview`] needs too).
pub(crate) fn geometry(
    config: &SimConfig,
) -> Result<(Mounts, Scene, DroneModel, Flight), SimError> {
    let seed = config.seed;
    let mounts = Mounts::new(&mut stream_rng(seed, Stream::Extrinsics), config.rig_layout)?;
    let scene = Scene::generate(&mut stream_rng(seed, Stream::Scene), mix64(seed ^ 0x5CE1E));
    let drone = DroneModel::new(config.drone);
    let flight = Flight::plan(
        &drone,
        &scene,
        config.duration_s,
        &mut stream_rng(seed, Stream::Flight),
    )?;
    Ok((mounts, scene, drone, flight))
}

impl Setup {
    pub fn new(config: &SimConfig) -> Result<Self, SimError> {
        let seed = config.seed;
        let (mounts, scene, drone, flight) = geometry(config)?;
        let lighting = Lighting::random(&mut stream_rng(seed, Stream::Sun), config.night);
        let world = World {
            scene,
            flight,
            drone,
            lighting,
        };
        let sky = Sky::new(lighting, mix64(seed ^ 0xC10D));
        let mut clock_rng = stream_rng(seed, Stream::Clocks);
        let mut clock = || SensorClock::random(&mut clock_rng);
        let (avia_clock, mid_clock, radar_clock) = (clock(), clock(), clock());
        let lidars = [
            Lidar::new(
                "avia",
                ScanPattern::Avia,
                mounts.rig_from_avia,
                avia_clock,
                stream_rng(seed, Stream::Avia),
            ),
            Lidar::new(
                "mid360",
                ScanPattern::Mid360,
                mounts.rig_from_mid360,
                mid_clock,
                stream_rng(seed, Stream::Mid360),
            ),
        ];
        let radar = Radar::new(
            mounts.rig_from_radar,
            radar_clock,
            stream_rng(seed, Stream::Radar),
        );
        let rays = CameraRays::new(mounts.camera, mounts.rig_from_camera);
        let background = Background::render(&world, &sky, &rays);
        Ok(Self {
            world,
            sky,
            mounts,
            lidars,
            radar,
            rays,
            background,
            exposure: Exposure::for_lighting(config.night),
            camera_key: mix64(seed ^ mix64(Stream::Camera as u64)),
        })
    }

    pub fn camera(&self) -> &MeiCamera {
        &self.mounts.camera
    }

    /// Every frame starting in `[0, duration_s)` of reference time, with
    /// the reference time its data is complete, in that order.
    pub fn schedule(&self, duration_s: f64) -> Vec<(f64, Event)> {
        let mut events: Vec<(f64, Event)> = Vec::new();
        let frames = (duration_s * CAMERA_FPS).floor() as usize;
        for index in 0..frames {
            // Stamped at mid-exposure.
            let t_mid_s = (index as f64 + 0.5) / CAMERA_FPS;
            let ready = t_mid_s + self.exposure.exposure_s / 2.0 + CAMERA_READOUT_S;
            events.push((ready, Event::Camera { index, t_mid_s }));
        }
        for (sensor, lidar) in self.lidars.iter().enumerate() {
            for stamp_ns in
                lidar
                    .clock
                    .frame_stamps(LIDAR_PERIOD_NS, lidar.phase_ns, 0.0, duration_s)
            {
                let ready = lidar.clock.reference_s(stamp_ns + LIDAR_PERIOD_NS);
                events.push((ready, Event::Lidar { sensor, stamp_ns }));
            }
        }
        let radar = &self.radar;
        for stamp_ns in radar
            .clock
            .frame_stamps(RADAR_PERIOD_NS, radar.phase_ns, 0.0, duration_s)
        {
            let ready = radar.clock.reference_s(stamp_ns) + RADAR_PROCESSING_S;
            events.push((ready, Event::Radar { stamp_ns }));
        }
        let fixes = (duration_s * LEICA_HZ - LEICA_PHASE).ceil().max(0.0) as usize;
        for j in 0..fixes {
            let t_s = (j as f64 + LEICA_PHASE) / LEICA_HZ;
            events.push((t_s, Event::Leica { t_s }));
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        events
    }
}
