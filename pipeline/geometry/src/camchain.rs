//! Kalibr `camchain.yaml` with the unified camera model:
//!
//! ```yaml
//! cam0:
//!   camera_model: omni
//!   intrinsics: [xi, fu, fv, pu, pv]
//!   distortion_model: radtan
//!   distortion_coeffs: [k1, k2, p1, p2]
//!   resolution: [1280, 720]
//!   rostopic: /cam0/image/compressed
//! ```
//!
//! Extra Kalibr keys (`T_cn_cnm1`, `cam_overlaps`, …) are ignored.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::{GeometryError, MeiCamera};

/// One camera entry as Kalibr writes it.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct CamchainEntry {
    pub camera_model: String,
    pub intrinsics: Vec<f64>,
    pub distortion_model: String,
    pub distortion_coeffs: Vec<f64>,
    pub resolution: Vec<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rostopic: Option<String>,
}

/// A parsed camera: its name in the file (`cam0`), intrinsics and topic.
#[derive(Clone, Debug, PartialEq)]
pub struct Camchain {
    pub name: String,
    pub camera: MeiCamera,
    pub rostopic: Option<String>,
}

/// Parses the first camera (`cam0`, else the lowest-named `camN`) of a
/// Kalibr camchain file.
pub fn parse(text: &str) -> Result<Camchain, GeometryError> {
    let entries: BTreeMap<String, serde_yaml::Value> =
        serde_yaml::from_str(text).map_err(|source| GeometryError::Yaml { what: "camchain", source })?;
    let (name, value) = entries
        .iter()
        .filter(|(k, _)| k.starts_with("cam"))
        .min_by_key(|(k, _)| (k.len(), (*k).clone()))
        .ok_or_else(|| GeometryError::Missing("camchain: a `cam0` entry".into()))?;
    let entry: CamchainEntry = serde_yaml::from_value(value.clone())
        .map_err(|source| GeometryError::Yaml { what: "camchain entry", source })?;
    let field = |f: &str| format!("{name}.{f}");
    if entry.camera_model != "omni" {
        return Err(GeometryError::invalid(
            field("camera_model"),
            format!("expected `omni` (unified / Mei model), got `{}`", entry.camera_model),
        ));
    }
    let [xi, fu, fv, pu, pv]: [f64; 5] = entry.intrinsics.as_slice().try_into().map_err(|_| {
        GeometryError::invalid(
            field("intrinsics"),
            format!("expected 5 values [xi, fu, fv, pu, pv], got {}", entry.intrinsics.len()),
        )
    })?;
    let distortion: [f64; 4] = match entry.distortion_model.as_str() {
        "radtan" => entry.distortion_coeffs.as_slice().try_into().map_err(|_| {
            GeometryError::invalid(
                field("distortion_coeffs"),
                format!("expected 4 values [k1, k2, p1, p2], got {}", entry.distortion_coeffs.len()),
            )
        })?,
        "none" => [0.0; 4],
        other => {
            return Err(GeometryError::invalid(
                field("distortion_model"),
                format!("expected `radtan` (or `none`), got `{other}`"),
            ));
        }
    };
    let [w, h]: [u32; 2] = entry.resolution.as_slice().try_into().map_err(|_| {
        GeometryError::invalid(field("resolution"), format!("expected [width, height], got {:?}", entry.resolution))
    })?;
    let camera = MeiCamera::new(xi, [fu, fv, pu, pv], distortion, [w, h]).map_err(|e| match e {
        GeometryError::InvalidField { field: f, problem } => GeometryError::InvalidField { field: field(&f), problem },
        e @ (GeometryError::Yaml { .. } | GeometryError::Missing(_)) => e,
    })?;
    Ok(Camchain { name: name.clone(), camera, rostopic: entry.rostopic })
}

/// Writes a one-camera Kalibr camchain file.
pub fn to_yaml(camera: &MeiCamera, rostopic: &str) -> String {
    let c = camera;
    format!(
        "cam0:\n  camera_model: omni\n  intrinsics: [{:?}, {:?}, {:?}, {:?}, {:?}]\n  distortion_model: radtan\n  \
         distortion_coeffs: [{:?}, {:?}, {:?}, {:?}]\n  resolution: [{}, {}]\n  rostopic: {}\n",
        c.xi, c.fu, c.fv, c.pu, c.pv, c.k1, c.k2, c.p1, c.p2, c.width_px, c.height_px, rostopic
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const KALIBR: &str = "cam0:\n  cam_overlaps: []\n  camera_model: omni\n  distortion_coeffs: [-0.28, 0.07, 0.0002, -0.0001]\n  \
        distortion_model: radtan\n  intrinsics: [1.12, 410.5, 411.0, 640.2, 359.8]\n  resolution: [1280, 720]\n  rostopic: /cam0/image_raw\n";

    #[test]
    fn parses_kalibr_and_round_trips() {
        let chain = parse(KALIBR).unwrap();
        assert_eq!(chain.name, "cam0");
        assert_eq!(chain.camera.xi, 1.12);
        assert_eq!(chain.camera.k1, -0.28);
        assert_eq!(chain.camera.width_px, 1280);
        let again = parse(&to_yaml(&chain.camera, "/cam0/image_raw")).unwrap();
        assert_eq!(again.camera, chain.camera);
    }

    #[test]
    fn rejects_wrong_model_and_bad_values_naming_the_field() {
        let e = parse(&KALIBR.replace("omni", "pinhole")).unwrap_err().to_string();
        assert!(e.contains("cam0.camera_model") && e.contains("pinhole"), "{e}");
        let e = parse(&KALIBR.replace("410.5", "-3.0")).unwrap_err().to_string();
        assert!(e.contains("cam0.intrinsics.fu"), "{e}");
        let e = parse(&KALIBR.replace("[1280, 720]", "[1280]")).unwrap_err().to_string();
        assert!(e.contains("cam0.resolution"), "{e}");
        let e = parse(&KALIBR.replace("640.2", "5000.0")).unwrap_err().to_string();
        assert!(e.contains("cam0.intrinsics.pu"), "{e}");
        assert!(parse("not: [valid").is_err());
        assert!(parse("foo: 1").unwrap_err().to_string().contains("cam0"));
    }
}
