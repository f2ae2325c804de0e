//! Cameras: registration with a validated calibration, list, get, delete.
//!
//! A calibration arrives as a Kalibr camchain text or as fields; both go
//! through `uavcast-geometry` (`camchain::parse`, `MeiCamera::new`:
//! finiteness, ranges, principal point inside the image) and then through
//! [`check_image_circle`]: the rays 30° off the optical axis must project
//! inside the sensor, or the focal length / principal point cannot be a
//! fisheye of that sensor. `T_rig_sensor` must be a rigid transform
//! (`rig::isometry_from_rows`). Every rejection names the field.

use nalgebra::{Isometry3, Vector3};
use uavcast_geometry::{GeometryError, MeiCamera, camchain, rig};
use uavcast_store::{NewCamera, StoreError, StoredCamera};

use super::ForecastService;
use super::types::{CalibrationFields, CameraView};
use crate::error::ServiceError;
use crate::estimator::CameraRecord;

/// Where a calibration comes from.
#[derive(Clone, Debug)]
pub enum CalibrationInput {
    /// A Kalibr `camchain.yaml` file's text (its first camera).
    CamchainYaml(String),
    Fields(CalibrationFields),
}

/// A camera to register, as a transport received it.
#[derive(Clone, Debug)]
pub struct CameraSpec {
    pub name: String,
    pub calibration: CalibrationInput,
    /// 4×4 row-major.
    pub t_rig_sensor: Vec<Vec<f64>>,
}

impl CameraSpec {
    /// Builds a spec from a request that may carry the camchain text, the
    /// fields, both or neither (exactly one is accepted).
    pub fn from_parts(
        name: String,
        camchain_yaml: Option<String>,
        calibration: Option<CalibrationFields>,
        t_rig_sensor: Vec<Vec<f64>>,
    ) -> Result<Self, ServiceError> {
        let calibration = match (camchain_yaml, calibration) {
            (Some(yaml), None) => CalibrationInput::CamchainYaml(yaml),
            (None, Some(fields)) => CalibrationInput::Fields(fields),
            (Some(_), Some(_)) => {
                return Err(ServiceError::InvalidRequest("give either `camchain_yaml` or `calibration`, not both".into()));
            }
            (None, None) => {
                return Err(ServiceError::InvalidRequest("a calibration is required: `camchain_yaml` or `calibration`".into()));
            }
        };
        Ok(Self { name, calibration, t_rig_sensor })
    }
}

fn invalid(e: GeometryError, prefix: &str) -> ServiceError {
    match e {
        GeometryError::InvalidField { field, problem } => {
            ServiceError::InvalidCalibration { field: format!("{prefix}{field}"), problem }
        }
        GeometryError::Missing(what) => ServiceError::InvalidCalibration { field: what, problem: "missing".into() },
        GeometryError::Yaml { what, source } => {
            ServiceError::InvalidCalibration { field: "camchain_yaml".into(), problem: format!("{what}: {source}") }
        }
    }
}

/// Off-axis angle whose rays must land inside the sensor: any fisheye sees
/// at least 60° across.
const MIN_HALF_FOV_DEG: f64 = 30.0;

/// The image circle (rays `MIN_HALF_FOV_DEG` off the axis) must be
/// projectable and inside the sensor.
pub fn check_image_circle(camera: &MeiCamera, prefix: &str) -> Result<(), ServiceError> {
    let theta = MIN_HALF_FOV_DEG.to_radians();
    for k in 0..16 {
        let phi = f64::from(k) * std::f64::consts::TAU / 16.0;
        let ray = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
        let Some(px) = camera.project_unbounded(&ray) else {
            return Err(ServiceError::InvalidCalibration {
                field: format!("{prefix}distortion_coeffs"),
                problem: format!("the lens model folds back before {MIN_HALF_FOV_DEG}° off the optical axis"),
            });
        };
        if !camera.in_image(&px) {
            let u_out = px.x < 0.0 || px.x >= f64::from(camera.width_px);
            let field = if u_out { "intrinsics.fu" } else { "intrinsics.fv" };
            return Err(ServiceError::InvalidCalibration {
                field: format!("{prefix}{field}"),
                problem: format!(
                    "a ray {MIN_HALF_FOV_DEG}° off the optical axis projects to ({:.0}, {:.0}), outside the {}×{} \
                     sensor: the image circle does not fit (focal length or principal point implausible)",
                    px.x, px.y, camera.width_px, camera.height_px
                ),
            });
        }
    }
    Ok(())
}

fn check_name(name: &str) -> Result<(), ServiceError> {
    let ok_chars = name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if name.is_empty() || name.len() > 64 || !ok_chars {
        return Err(ServiceError::InvalidRequest(format!(
            "name: expected 1–64 characters of [A-Za-z0-9._-], got {name:?}"
        )));
    }
    Ok(())
}

/// Validates a spec: the camera, its pose and the canonical camchain text.
pub fn validate(spec: &CameraSpec) -> Result<(MeiCamera, Isometry3<f64>, String), ServiceError> {
    check_name(&spec.name)?;
    let (camera, rostopic, prefix) = match &spec.calibration {
        CalibrationInput::CamchainYaml(text) => {
            let chain = camchain::parse(text).map_err(|e| invalid(e, "camchain_yaml."))?;
            (chain.camera, chain.rostopic, format!("camchain_yaml.{}.", chain.name))
        }
        CalibrationInput::Fields(c) => {
            let camera = MeiCamera::new(c.xi, [c.fu, c.fv, c.pu, c.pv], [c.k1, c.k2, c.p1, c.p2], [c.width, c.height])
                .map_err(|e| invalid(e, "calibration."))?;
            (camera, None, "calibration.".to_owned())
        }
    };
    check_image_circle(&camera, &prefix)?;
    let pose = rig::isometry_from_rows("T_rig_sensor", &spec.t_rig_sensor).map_err(|e| invalid(e, ""))?;
    Ok((camera, pose, camchain::to_yaml(&camera, rostopic.as_deref().unwrap_or(""))))
}

fn fields(c: &MeiCamera) -> CalibrationFields {
    CalibrationFields {
        xi: c.xi,
        fu: c.fu,
        fv: c.fv,
        pu: c.pu,
        pv: c.pv,
        k1: c.k1,
        k2: c.k2,
        p1: c.p1,
        p2: c.p2,
        width: c.width_px,
        height: c.height_px,
    }
}

fn record(stored: &StoredCamera) -> Result<CameraRecord, ServiceError> {
    let corrupt = |problem: String| {
        ServiceError::Store(StoreError::Corrupt { what: "camera", key: stored.id.clone(), problem })
    };
    let intrinsics = camchain::parse(&stored.camchain_yaml).map_err(|e| corrupt(e.to_string()))?.camera;
    let rows: Vec<Vec<f64>> = stored.t_rig_sensor.iter().map(|r| r.to_vec()).collect();
    let rig_from_camera = rig::isometry_from_rows("T_rig_sensor", &rows).map_err(|e| corrupt(e.to_string()))?;
    Ok(CameraRecord {
        id: stored.id.clone(),
        name: stored.name.clone(),
        intrinsics,
        rig_from_camera,
        created_at_ms: stored.created_at_ms,
    })
}

fn view(stored: StoredCamera) -> Result<CameraView, ServiceError> {
    let rec = record(&stored)?;
    Ok(CameraView {
        id: stored.id,
        name: stored.name,
        calibration: fields(&rec.intrinsics),
        t_rig_sensor: stored.t_rig_sensor.iter().map(|r| r.to_vec()).collect(),
        camchain_yaml: stored.camchain_yaml,
        created_at_ms: stored.created_at_ms,
    })
}

impl ForecastService {
    pub async fn do_register_camera(&self, spec: CameraSpec) -> Result<CameraView, ServiceError> {
        let (_, pose, camchain_yaml) = validate(&spec)?;
        let m = pose.to_homogeneous();
        let t_rig_sensor = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
        let new = NewCamera { name: spec.name.clone(), camchain_yaml, t_rig_sensor };
        let stored = self.store().insert_camera(&new).await.map_err(|e| match e {
            StoreError::Conflict { .. } => ServiceError::CameraExists(spec.name.clone()),
            other @ (StoreError::Open { .. }
            | StoreError::Migrate(_)
            | StoreError::Corrupt { .. }
            | StoreError::LeaseLost(_)
            | StoreError::InvalidArtifactKey(_)
            | StoreError::ArtifactMissing(_)
            | StoreError::Artifact { .. }
            | StoreError::Database(_)) => other.into(),
        })?;
        tracing::info!(camera_id = %stored.id, name = %stored.name, "camera registered");
        view(stored)
    }

    pub async fn do_list_cameras(&self) -> Result<Vec<CameraView>, ServiceError> {
        self.store().list_cameras().await?.into_iter().map(view).collect()
    }

    pub async fn do_get_camera(&self, camera_id: &str) -> Result<CameraView, ServiceError> {
        view(self.stored_camera(camera_id).await?)
    }

    /// Deletes a camera. Streams already open on it keep their copy.
    pub async fn do_delete_camera(&self, camera_id: &str) -> Result<(), ServiceError> {
        if self.store().delete_camera(camera_id).await? {
            Ok(())
        } else {
            Err(ServiceError::CameraNotFound(camera_id.to_owned()))
        }
    }

    async fn stored_camera(&self, camera_id: &str) -> Result<StoredCamera, ServiceError> {
        self.store().get_camera(camera_id).await?.ok_or_else(|| ServiceError::CameraNotFound(camera_id.to_owned()))
    }

    /// The parsed camera, for a new stream's estimator.
    pub(crate) async fn camera_record(&self, camera_id: &str) -> Result<CameraRecord, ServiceError> {
        record(&self.stored_camera(camera_id).await?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(fu: f64) -> CameraSpec {
        let c = CalibrationFields {
            xi: 1.0, fu, fv: fu, pu: 160.0, pv: 120.0, k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, width: 320, height: 240,
        };
        let id = vec![vec![1.0, 0.0, 0.0, 0.0], vec![0.0, 1.0, 0.0, 0.0], vec![0.0, 0.0, 1.0, 0.0], vec![0.0, 0.0, 0.0, 1.0]];
        CameraSpec { name: "cam".into(), calibration: CalibrationInput::Fields(c), t_rig_sensor: id }
    }

    #[test]
    fn image_circle_must_fit_the_sensor() {
        validate(&spec(100.0)).unwrap();
        // fu = 2000 px: 30° off-axis lands ~540 px from the centre of a 320-px sensor.
        match validate(&spec(2000.0)) {
            Err(ServiceError::InvalidCalibration { field, .. }) => assert_eq!(field, "calibration.intrinsics.fu"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn canonical_yaml_parses_back() {
        let (cam, _, yaml) = validate(&spec(100.0)).unwrap();
        assert_eq!(camchain::parse(&yaml).unwrap().camera, cam);
    }
}
