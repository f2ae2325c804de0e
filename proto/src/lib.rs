//! # uavcast-proto
//!
//! The gRPC definitions of the uavcast service (`uavcast/v1/uavcast.proto`,
//! compiled by `build.rs` with tonic-prost-build), the file descriptor set
//! for gRPC reflection, and conversions between the wire types and the
//! geometry types of `uavcast-geometry`:
//!
//! * [`v1::Calibration`] ⇄ [`MeiCamera`] (`TryFrom` validates, naming the field);
//! * `t_rig_sensor` (16 row-major values) ⇄ [`Isometry3`] ([`isometry_from_row_major`],
//!   [`isometry_to_row_major`]);
//! * [`v1::Vec3`] ⇄ `[f64; 3]`.
//!
//! Conversions to the server's own types (estimates, models) live in the
//! server, which owns those types.

use nalgebra::Isometry3;
use uavcast_geometry::{GeometryError, MeiCamera};

/// The generated messages, clients and servers of package `uavcast.v1`.
#[allow(clippy::all, clippy::wildcard_enum_match_arm, missing_docs)]
pub mod v1 {
    tonic::include_proto!("uavcast.v1");
}

/// Encoded `FileDescriptorSet` of `uavcast.v1`, for `tonic-reflection`.
pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("uavcast_descriptor");

/// A wire value that does not convert to a valid geometry value.
#[derive(Debug, thiserror::Error)]
pub enum ConversionError {
    /// The geometry crate rejected it; the message names the field.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// A repeated field has the wrong number of values.
    #[error("{field}: expected {expected} values, got {got}")]
    Length { field: String, expected: usize, got: usize },
}

impl ConversionError {
    /// The (dotted) name of the offending field.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Geometry(GeometryError::InvalidField { field, .. }) => Some(field),
            Self::Geometry(GeometryError::Missing(field)) => Some(field),
            Self::Geometry(GeometryError::Yaml { what, .. }) => Some(what),
            Self::Length { field, .. } => Some(field),
        }
    }
}

impl TryFrom<&v1::Calibration> for MeiCamera {
    type Error = ConversionError;
    fn try_from(c: &v1::Calibration) -> Result<Self, ConversionError> {
        MeiCamera::new(c.xi, [c.fu, c.fv, c.pu, c.pv], [c.k1, c.k2, c.p1, c.p2], [c.width, c.height]).map_err(|e| {
            match e {
                GeometryError::InvalidField { field, problem } => {
                    GeometryError::InvalidField { field: format!("calibration.{field}"), problem }
                }
                other @ (GeometryError::Yaml { .. } | GeometryError::Missing(_)) => other,
            }
            .into()
        })
    }
}

impl From<&MeiCamera> for v1::Calibration {
    fn from(c: &MeiCamera) -> Self {
        Self {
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
}

/// Parses 16 row-major values into a rigid transform, checked by
/// [`uavcast_geometry::rig::isometry_from_rows`] (finite, rigid, plausible).
pub fn isometry_from_row_major(field: &str, values: &[f64]) -> Result<Isometry3<f64>, ConversionError> {
    if values.len() != 16 {
        return Err(ConversionError::Length { field: field.to_owned(), expected: 16, got: values.len() });
    }
    let rows: Vec<Vec<f64>> = values.chunks(4).map(<[f64]>::to_vec).collect();
    Ok(uavcast_geometry::rig::isometry_from_rows(field, &rows)?)
}

/// The 16 row-major values of a transform.
pub fn isometry_to_row_major(iso: &Isometry3<f64>) -> Vec<f64> {
    uavcast_geometry::rig::isometry_to_rows(iso).into_iter().flatten().collect()
}

impl From<[f64; 3]> for v1::Vec3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

impl From<v1::Vec3> for [f64; 3] {
    fn from(v: v1::Vec3) -> Self {
        [v.x, v.y, v.z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_round_trips_and_names_bad_fields() {
        let cam = MeiCamera::new(1.1, [400.0, 401.0, 320.0, 240.0], [-0.2, 0.05, 0.0, 0.0], [640, 480]).unwrap();
        let wire = v1::Calibration::from(&cam);
        assert_eq!(MeiCamera::try_from(&wire).unwrap(), cam);
        let bad = v1::Calibration { fu: f64::NAN, ..wire };
        let err = MeiCamera::try_from(&bad).unwrap_err();
        assert_eq!(err.field(), Some("calibration.intrinsics.fu"), "{err}");
    }

    #[test]
    fn transforms_round_trip_and_reject_wrong_lengths() {
        let mut m = vec![0.0; 16];
        for i in 0..4 {
            m[i * 5] = 1.0;
        }
        m[3] = 0.5;
        let iso = isometry_from_row_major("t_rig_sensor", &m).unwrap();
        assert_eq!(isometry_to_row_major(&iso), m);
        let err = isometry_from_row_major("t_rig_sensor", &m[..15]).unwrap_err();
        assert!(err.to_string().contains("expected 16 values, got 15"), "{err}");
        m[0] = 2.0;
        assert_eq!(isometry_from_row_major("t_rig_sensor", &m).unwrap_err().field(), Some("t_rig_sensor"));
        let v: [f64; 3] = v1::Vec3::from([1.0, 2.0, 3.0]).into();
        assert_eq!(v, [1.0, 2.0, 3.0]);
    }
}
