//! `rig.yaml`: which topics carry which sensor, and where each sensor sits
//! (`T_rig_sensor`, 4×4 row-major, `p_rig = T_rig_sensor · p_sensor`).

use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::GeometryError;

/// The camera of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraMount {
    pub topic: String,
    /// The Kalibr camchain path as written in rig.yaml (relative to it).
    pub camchain: PathBuf,
    pub rig_from_camera: Isometry3<f64>,
}

/// A LiDAR or radar of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorMount {
    pub name: String,
    pub topic: String,
    pub rig_from_sensor: Isometry3<f64>,
}

/// A parsed rig description.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    pub camera: CameraMount,
    pub lidars: Vec<SensorMount>,
    pub radars: Vec<SensorMount>,
    /// Ground-truth topic (evaluation only).
    pub ground_truth_topic: Option<String>,
}

#[derive(Deserialize, Serialize)]
struct RawCamera {
    topic: String,
    camchain: String,
    #[serde(rename = "T_rig_sensor")]
    t_rig_sensor: Vec<Vec<f64>>,
}
#[derive(Deserialize, Serialize)]
struct RawSensor {
    name: String,
    topic: String,
    #[serde(rename = "T_rig_sensor")]
    t_rig_sensor: Vec<Vec<f64>>,
}
#[derive(Deserialize, Serialize)]
struct RawTopic {
    topic: String,
}
#[derive(Deserialize, Serialize)]
struct RawRig {
    camera: RawCamera,
    lidars: Vec<RawSensor>,
    #[serde(default)]
    radars: Vec<RawSensor>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ground_truth: Option<RawTopic>,
}

/// Converts a 4×4 row-major matrix into a rigid transform, checking that it is
/// one: finite, last row `[0 0 0 1]`, rotation orthonormal with det +1 (to
/// 1e-4; it is then re-orthonormalised).
pub fn isometry_from_rows(field: &str, rows: &[Vec<f64>]) -> Result<Isometry3<f64>, GeometryError> {
    if rows.len() != 4 || rows.iter().any(|r| r.len() != 4) {
        let shape: Vec<usize> = rows.iter().map(Vec::len).collect();
        return Err(GeometryError::invalid(field, format!("expected a 4×4 matrix, got rows of lengths {shape:?}")));
    }
    let m = Matrix4::from_fn(|r, c| rows[r][c]);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(GeometryError::invalid(field, "expected finite numbers"));
    }
    let last = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if last.iter().zip([0.0, 0.0, 0.0, 1.0]).any(|(a, b)| (a - b).abs() > 1e-9) {
        return Err(GeometryError::invalid(field, format!("expected last row [0, 0, 0, 1], got {last:?}")));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let orth = (r.transpose() * r - Matrix3::identity()).abs().max();
    if orth > 1e-4 || r.determinant() < 0.0 {
        return Err(GeometryError::invalid(
            field,
            format!("expected a rotation (RᵀR = I, det +1); RᵀR deviates by {orth:.2e}, det {:.4}", r.determinant()),
        ));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    let t = m.fixed_view::<3, 1>(0, 3);
    if t.norm() > 1e4 {
        return Err(GeometryError::invalid(field, format!("translation of {:.1} m is implausible", t.norm())));
    }
    Ok(Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), rotation))
}

/// The 4×4 row-major form of a transform.
pub fn isometry_to_rows(iso: &Isometry3<f64>) -> Vec<Vec<f64>> {
    let m = iso.to_homogeneous();
    (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect()).collect()
}

impl Rig {
    /// Parses rig.yaml text.
    pub fn from_yaml(text: &str) -> Result<Self, GeometryError> {
        let raw: RawRig = serde_yaml::from_str(text).map_err(|source| GeometryError::Yaml { what: "rig", source })?;
        if raw.lidars.is_empty() {
            return Err(GeometryError::invalid("lidars", "expected at least one LiDAR"));
        }
        let sensor = |kind: &str, i: usize, s: RawSensor| -> Result<SensorMount, GeometryError> {
            if s.topic.is_empty() {
                return Err(GeometryError::invalid(format!("{kind}[{i}].topic"), "expected a topic name"));
            }
            Ok(SensorMount {
                rig_from_sensor: isometry_from_rows(&format!("{kind}[{i}].T_rig_sensor"), &s.t_rig_sensor)?,
                name: s.name,
                topic: s.topic,
            })
        };
        let lidars = raw.lidars.into_iter().enumerate().map(|(i, s)| sensor("lidars", i, s)).collect::<Result<_, _>>()?;
        let radars = raw.radars.into_iter().enumerate().map(|(i, s)| sensor("radars", i, s)).collect::<Result<_, _>>()?;
        if raw.camera.topic.is_empty() {
            return Err(GeometryError::invalid("camera.topic", "expected a topic name"));
        }
        Ok(Self {
            camera: CameraMount {
                rig_from_camera: isometry_from_rows("camera.T_rig_sensor", &raw.camera.t_rig_sensor)?,
                topic: raw.camera.topic,
                camchain: PathBuf::from(raw.camera.camchain),
            },
            lidars,
            radars,
            ground_truth_topic: raw.ground_truth.map(|g| g.topic),
        })
    }

    /// Writes rig.yaml text.
    pub fn to_yaml(&self) -> String {
        let sensor = |s: &SensorMount| RawSensor {
            name: s.name.clone(),
            topic: s.topic.clone(),
            t_rig_sensor: isometry_to_rows(&s.rig_from_sensor),
        };
        let raw = RawRig {
            camera: RawCamera {
                topic: self.camera.topic.clone(),
                camchain: self.camera.camchain.to_string_lossy().into_owned(),
                t_rig_sensor: isometry_to_rows(&self.camera.rig_from_camera),
            },
            lidars: self.lidars.iter().map(sensor).collect(),
            radars: self.radars.iter().map(sensor).collect(),
            ground_truth: self.ground_truth_topic.clone().map(|topic| RawTopic { topic }),
        };
        serde_yaml::to_string(&raw).unwrap_or_default()
    }

    /// Every point-cloud sensor (LiDARs then radars).
    pub fn range_sensors(&self) -> impl Iterator<Item = &SensorMount> {
        self.lidars.iter().chain(self.radars.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RIG: &str = "camera:\n  topic: /cam0/image/compressed\n  camchain: camchain.yaml\n  \
        T_rig_sensor: [[1,0,0,0.1],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nlidars:\n  - name: avia\n    topic: /livox/avia\n    \
        T_rig_sensor: [[0,-1,0,0],[1,0,0,0],[0,0,1,0.2],[0,0,0,1]]\nradars:\n  - name: radar\n    topic: /radar/points\n    \
        T_rig_sensor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nground_truth:\n  topic: /leica/position\n";

    #[test]
    fn parses_and_round_trips() {
        let rig = Rig::from_yaml(RIG).unwrap();
        assert_eq!(rig.lidars[0].topic, "/livox/avia");
        let p = rig.lidars[0].rig_from_sensor * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!((p - nalgebra::Point3::new(0.0, 1.0, 0.2)).norm() < 1e-12);
        assert_eq!(rig.ground_truth_topic.as_deref(), Some("/leica/position"));
        let again = Rig::from_yaml(&rig.to_yaml()).unwrap();
        assert_eq!(again.lidars[0].name, "avia");
        assert!((again.camera.rig_from_camera.translation.x - 0.1).abs() < 1e-15);
    }

    #[test]
    fn rejects_non_rigid_matrices_naming_the_field() {
        let e = Rig::from_yaml(&RIG.replace("[[0,-1,0,0]", "[[0,-2,0,0]")).unwrap_err().to_string();
        assert!(e.contains("lidars[0].T_rig_sensor"), "{e}");
        let e = Rig::from_yaml(&RIG.replace("[0,0,0,1]]\nradars", "[0,0,1,1]]\nradars")).unwrap_err().to_string();
        assert!(e.contains("last row"), "{e}");
        let e = Rig::from_yaml(&RIG.replace("[[1,0,0,0.1],", "[[1,0,0],")).unwrap_err().to_string();
        assert!(e.contains("camera.T_rig_sensor") && e.contains("4×4"), "{e}");
        assert!(Rig::from_yaml("camera: 3").is_err());
    }
}
