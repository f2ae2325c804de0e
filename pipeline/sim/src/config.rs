//! What a simulation run is asked to do: [`SimConfig`] (seed, length, drone
//! type, day or night, ROS encoding) and the drone catalogue key
//! [`DroneType`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::SimError;

/// The four simulated airframes (`--drone`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DroneType {
    /// DJI Mavic 2: 354 mm diagonal, dark grey.
    Mavic2,
    /// DJI Mavic 3: 380 mm diagonal, dark grey.
    Mavic3,
    /// DJI Phantom 4: 350 mm diagonal, white shell, landing skids.
    Phantom4,
    /// DJI Matrice 300 RTK: 895 mm diagonal, 21" propellers, landing legs.
    M300,
}

impl DroneType {
    /// Every type, in CLI order.
    pub const ALL: [DroneType; 4] = [Self::Mavic2, Self::Mavic3, Self::Phantom4, Self::M300];

    /// The CLI / truth name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mavic2 => "mavic2",
            Self::Mavic3 => "mavic3",
            Self::Phantom4 => "phantom4",
            Self::M300 => "m300",
        }
    }
}

impl fmt::Display for DroneType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for DroneType {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|d| d.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| SimError::UnknownDrone(s.to_owned()))
    }
}

/// The message encoding of the written MCAP log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogEncoding {
    /// ROS 2: `cdr` messages with `ros2msg` schemas (the default).
    Ros2,
    /// ROS 1: `ros1` messages with `ros1msg` schemas (`--ros1`).
    Ros1,
}

/// How a LiDAR's scans are published.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LidarMessageFormat {
    /// `sensor_msgs/PointCloud2` with float32 x, y, z, intensity and a
    /// per-point time.
    PointCloud2,
    /// `livox_ros_driver/CustomMsg` (ROS 1) or `livox_ros_driver2/CustomMsg`
    /// (ROS 2): per-point `offset_time` in ns from the message time base.
    LivoxCustom,
}

/// Which rig the simulator mounts (beyond the contract's `uavcast sim`,
/// `--rig-layout`): the sensors, where they sit and the camera's optics.
/// A log says which in its rig.yaml and camchain.yaml only, as a real rig's
/// would; the labeller and the estimator read those, never this.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RigLayout {
    /// The rig the default model is trained on: a 1280 × 720 ~200° fisheye
    /// (ξ 1.25, f 725 px) tilted 35° up, the Avia tilted 30° up, the
    /// Mid-360 upright on top, the radar tilted 10° up.
    #[default]
    Standard,
    /// A second rig nothing was tuned on: a 1024 × 768 ~200° fisheye (ξ
    /// 0.95, f 440 px: 0.70× the standard's pixels per radian at the
    /// centre) tilted 20° up and turned 15° to the left, mounted lower and
    /// to the side; the Avia tilted 20° up and turned 10° to the right, the
    /// Mid-360 behind the camera, the radar level.
    Compact,
    /// A third rig, of finer pixels: a 1920 × 1200 fisheye (ξ 1.1, f
    /// 1000 px: 1.53× the standard's pixels per radian at the centre)
    /// tilted 30° up and turned 5° to the right; the Avia tilted 25° up,
    /// the Mid-360 on top, the radar tilted 5° up.
    Fine,
}

impl RigLayout {
    /// Every layout, in CLI order.
    pub const ALL: [RigLayout; 3] = [Self::Standard, Self::Compact, Self::Fine];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Standard => "standard",
            Self::Compact => "compact",
            Self::Fine => "fine",
        }
    }
}

impl fmt::Display for RigLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RigLayout {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|d| d.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| SimError::config("rig_layout", format!("expected standard, compact or fine, got {s:?}")))
    }
}

/// One simulation run. [`SimConfig::default`] is a 20 s daytime Mavic 2
/// flight, seed 0, ROS 2, on the standard rig.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Master seed: everything random (scene, flight, clocks, extrinsic
    /// error, noise) derives from it; the same seed gives the same bytes.
    pub seed: u64,
    /// Log length in seconds of camera (reference) time.
    pub duration_s: f64,
    pub drone: DroneType,
    /// Night: no sun, a dark sky with light pollution, long exposure and
    /// high gain (noisy, low contrast), the drone's LEDs as the main cue.
    pub night: bool,
    pub encoding: LogEncoding,
    /// Format of the Avia topic.
    pub avia_format: LidarMessageFormat,
    /// Format of the Mid-360 topic. [`SimConfig::cli`] picks
    /// [`LidarMessageFormat::LivoxCustom`] for ROS 1 logs (as the ROS 1
    /// `livox_ros_driver` publishes) and PointCloud2 for ROS 2.
    pub mid360_format: LidarMessageFormat,
    /// JPEG quality of the camera frames (50–100).
    pub jpeg_quality: u8,
    /// The rig's sensors and optics.
    #[serde(default)]
    pub rig_layout: RigLayout,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self::cli(0, 20.0, DroneType::Mavic2, false, false)
    }
}

impl SimConfig {
    /// The configuration `uavcast sim` builds from its flags.
    pub fn cli(seed: u64, duration_s: f64, drone: DroneType, night: bool, ros1: bool) -> Self {
        Self {
            seed,
            duration_s,
            drone,
            night,
            encoding: if ros1 {
                LogEncoding::Ros1
            } else {
                LogEncoding::Ros2
            },
            avia_format: LidarMessageFormat::PointCloud2,
            mid360_format: if ros1 {
                LidarMessageFormat::LivoxCustom
            } else {
                LidarMessageFormat::PointCloud2
            },
            jpeg_quality: 82,
            rig_layout: RigLayout::Standard,
        }
    }

    /// Checks every field against what the simulator supports.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            return Err(SimError::config(
                "duration_s",
                format!("expected 0 < seconds ≤ 3600, got {}", self.duration_s),
            ));
        }
        if !(50..=100).contains(&self.jpeg_quality) {
            return Err(SimError::config(
                "jpeg_quality",
                format!("expected 50–100, got {}", self.jpeg_quality),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drone_names_round_trip_and_unknown_is_rejected() {
        for d in DroneType::ALL {
            assert_eq!(d.name().parse::<DroneType>().unwrap(), d);
        }
        assert_eq!("M300".parse::<DroneType>().unwrap(), DroneType::M300);
        let e = "inspire2".parse::<DroneType>().unwrap_err().to_string();
        assert!(e.contains("inspire2") && e.contains("mavic2"), "{e}");
    }

    #[test]
    fn validation_names_the_field() {
        let mut c = SimConfig {
            duration_s: 0.0,
            ..SimConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("duration_s"));
        c.duration_s = 1.0;
        c.jpeg_quality = 20;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("jpeg_quality")
        );
        assert!(SimConfig::default().validate().is_ok());
        assert_eq!(
            SimConfig::cli(1, 2.0, DroneType::M300, true, true).mid360_format,
            LidarMessageFormat::LivoxCustom
        );
    }
}
