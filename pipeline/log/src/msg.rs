//! The ROS message types this crate reads and writes, as plain Rust structs.
//!
//! Units are in the names: `stamp_ns` is nanoseconds since the Unix epoch on
//! the *sensor's* clock, positions are metres in the message's `frame_id`.
//! The wire formats (ROS1 and CDR) live in [`crate::codec`]; schema names and
//! definition texts in [`crate::schema`].

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    /// ROS1 sequence number; not on the wire in ROS2 (written as nothing,
    /// read as 0).
    pub seq: u32,
    /// Stamp in nanoseconds since the Unix epoch, on the sensor's own clock.
    pub stamp_ns: i64,
    /// Coordinate frame of the data.
    pub frame_id: String,
}

/// One point of a [`PointCloud`], in the cloud's `frame_id`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// Metres.
    pub x: f32,
    /// Metres.
    pub y: f32,
    /// Metres.
    pub z: f32,
    /// Return intensity or reflectivity, in the sensor's own units
    /// (meaningful only when [`PointCloud::has_intensity`]).
    pub intensity: f32,
    /// The point's capture time minus the cloud's header stamp
    /// (meaningful only when [`PointCloud::has_time`]).
    pub time_offset_ns: i64,
}

impl Point {
    /// Capture time of this point on the sensor clock, given its cloud.
    pub fn stamp_ns(&self, cloud: &PointCloud) -> i64 {
        cloud.header.stamp_ns.saturating_add(self.time_offset_ns)
    }
}

/// A LiDAR or radar scan: `sensor_msgs/PointCloud2` of any field layout, or a
/// Livox `CustomMsg` converted with [`LivoxCustomMsg::to_point_cloud`].
///
/// Decoding a `PointCloud2` accepts any layout with `x, y, z` as float32 (or
/// float64), honouring `point_step`, `row_step`, `height` and `is_bigendian`:
///
/// * intensity: the field `intensity`, of any numeric type, as f32;
/// * per-point time: the first of `t`, `offset_time`, `time`, `timestamp`,
///   read by type — uint32/int32: nanoseconds after the stamp (Ouster `t`);
///   float32: seconds after the stamp (Velodyne `time`); float64, by
///   magnitude since drivers disagree: |v| ≥ 1e15 absolute nanoseconds
///   (livox_ros_driver2), 1e6 ≤ |v| < 1e15 absolute seconds (Hesai,
///   Robosense), smaller a seconds offset. Absolute times become offsets from
///   the header stamp; other types are an error.
///
/// Points whose x, y, z or time is not finite are dropped. Written as
/// `sensor_msgs/PointCloud2` with float32 `x, y, z`, float32 `intensity` when
/// `has_intensity`, and uint32 `t` (nanoseconds after the stamp, so
/// `0..=u32::MAX`) when `has_time`; little endian, `height` 1.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCloud {
    /// Header; the stamp is the scan's reference time.
    pub header: Header,
    /// The valid points.
    pub points: Vec<Point>,
    /// Whether [`Point::intensity`] carries data.
    pub has_intensity: bool,
    /// Whether [`Point::time_offset_ns`] carries data.
    pub has_time: bool,
}

/// One point of a Livox `CustomMsg`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LivoxPoint {
    /// Nanoseconds after the message's `timebase_ns`.
    pub offset_time_ns: u32,
    /// Metres.
    pub x: f32,
    /// Metres.
    pub y: f32,
    /// Metres.
    pub z: f32,
    /// Reflectivity, 0–255.
    pub reflectivity: u8,
    /// Livox return tag.
    pub tag: u8,
    /// Laser line number.
    pub line: u8,
}

/// `livox_ros_driver/CustomMsg` (ROS1) or `livox_ros_driver2/msg/CustomMsg`
/// (ROS2). `point_num` is not stored: it is `points.len()` on the wire.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LivoxCustomMsg {
    /// Header.
    pub header: Header,
    /// Time of the first point, nanoseconds on the sensor clock.
    pub timebase_ns: u64,
    /// Lidar device id.
    pub lidar_id: u8,
    /// Reserved bytes, kept for a faithful round trip.
    pub rsvd: [u8; 3],
    /// The points, NaN ones included, as on the wire.
    pub points: Vec<LivoxPoint>,
}

impl LivoxCustomMsg {
    /// The points as a [`PointCloud`]: reflectivity becomes intensity and each
    /// point's time offset is `timebase_ns + offset_time_ns - header.stamp_ns`
    /// (saturating). Non-finite points are dropped.
    pub fn to_point_cloud(&self) -> PointCloud {
        let base = i128::from(self.timebase_ns) - i128::from(self.header.stamp_ns);
        let points = self
            .points
            .iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
            .map(|p| {
                let offset = base + i128::from(p.offset_time_ns);
                Point {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    intensity: f32::from(p.reflectivity),
                    time_offset_ns: i64::try_from(offset).unwrap_or(if offset < 0 {
                        i64::MIN
                    } else {
                        i64::MAX
                    }),
                }
            })
            .collect();
        PointCloud {
            header: self.header.clone(),
            points,
            has_intensity: true,
            has_time: true,
        }
    }
}

/// `sensor_msgs/CompressedImage`. Decode the pixels with
/// [`CompressedImage::to_dynamic_image`].
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// `jpeg`, `png`, or ROS's longer forms such as `rgb8; jpeg compressed bgr8`.
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

/// `sensor_msgs/Image`. Any encoding is decoded as a struct; pixel
/// conversion ([`Image::to_dynamic_image`]) supports `rgb8`, `bgr8` and `mono8`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Image {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding, e.g. `rgb8`.
    pub encoding: String,
    /// Whether multi-byte pixel values are big endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// `step * height` bytes.
    pub data: Vec<u8>,
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RegionOfInterest {
    /// Leftmost pixel of the region.
    pub x_offset: u32,
    /// Topmost pixel of the region.
    pub y_offset: u32,
    /// Height in pixels.
    pub height: u32,
    /// Width in pixels.
    pub width: u32,
    /// Whether a rectified sub-window is wanted.
    pub do_rectify: bool,
}

/// `sensor_msgs/CameraInfo` (ROS1 `D, K, R, P`; ROS2 `d, k, r, p`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Image rows.
    pub height: u32,
    /// Image columns.
    pub width: u32,
    /// e.g. `plumb_bob`.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major 3×3.
    pub k: [f64; 9],
    /// Rectification matrix, row-major 3×3.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `geometry_msgs/PointStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointStamped {
    /// Header.
    pub header: Header,
    /// Metres in `header.frame_id`.
    pub point: Point3<f64>,
}

/// `geometry_msgs/Pose`: position in metres and orientation as a quaternion,
/// kept exactly as on the wire (not necessarily unit length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Metres.
    pub position: Point3<f64>,
    /// Orientation (`nalgebra` stores `[x, y, z, w]`).
    pub orientation: Quaternion<f64>,
}

impl Pose {
    /// The pose as `frame_from_body`, normalising the quaternion; `None` when
    /// the quaternion is zero or not finite.
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        let norm = self.orientation.norm();
        if !norm.is_finite() || norm < 1e-12 || !self.position.coords.iter().all(|c| c.is_finite())
        {
            return None;
        }
        Some(Isometry3::from_parts(
            Translation3::from(self.position.coords),
            UnitQuaternion::from_quaternion(self.orientation),
        ))
    }
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose in `header.frame_id`.
    pub pose: Pose,
}

/// The message types this crate knows, independent of encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageKind {
    /// `sensor_msgs/PointCloud2`, as [`PointCloud`].
    PointCloud2,
    /// Livox `CustomMsg`.
    LivoxCustomMsg,
    /// `sensor_msgs/CompressedImage`.
    CompressedImage,
    /// `sensor_msgs/Image`.
    Image,
    /// `sensor_msgs/CameraInfo`.
    CameraInfo,
    /// `geometry_msgs/PointStamped`.
    PointStamped,
    /// `geometry_msgs/PoseStamped`.
    PoseStamped,
}

impl MessageKind {
    /// Every kind, for tables and error messages.
    pub const ALL: [MessageKind; 7] = [
        MessageKind::PointCloud2,
        MessageKind::LivoxCustomMsg,
        MessageKind::CompressedImage,
        MessageKind::Image,
        MessageKind::CameraInfo,
        MessageKind::PointStamped,
        MessageKind::PoseStamped,
    ];
}

/// A decoded message of any supported type.
#[derive(Debug, Clone, PartialEq)]
pub enum RosMessage {
    /// `sensor_msgs/PointCloud2`.
    PointCloud2(PointCloud),
    /// Livox `CustomMsg`.
    LivoxCustomMsg(LivoxCustomMsg),
    /// `sensor_msgs/CompressedImage`.
    CompressedImage(CompressedImage),
    /// `sensor_msgs/Image`.
    Image(Image),
    /// `sensor_msgs/CameraInfo` (boxed: it is several times larger than the rest).
    CameraInfo(Box<CameraInfo>),
    /// `geometry_msgs/PointStamped`.
    PointStamped(PointStamped),
    /// `geometry_msgs/PoseStamped`.
    PoseStamped(PoseStamped),
}

impl RosMessage {
    /// The message's type.
    pub fn kind(&self) -> MessageKind {
        match self {
            RosMessage::PointCloud2(_) => MessageKind::PointCloud2,
            RosMessage::LivoxCustomMsg(_) => MessageKind::LivoxCustomMsg,
            RosMessage::CompressedImage(_) => MessageKind::CompressedImage,
            RosMessage::Image(_) => MessageKind::Image,
            RosMessage::CameraInfo(_) => MessageKind::CameraInfo,
            RosMessage::PointStamped(_) => MessageKind::PointStamped,
            RosMessage::PoseStamped(_) => MessageKind::PoseStamped,
        }
    }

    /// The message's header (every supported type has one).
    pub fn header(&self) -> &Header {
        match self {
            RosMessage::PointCloud2(m) => &m.header,
            RosMessage::LivoxCustomMsg(m) => &m.header,
            RosMessage::CompressedImage(m) => &m.header,
            RosMessage::Image(m) => &m.header,
            RosMessage::CameraInfo(m) => &m.header,
            RosMessage::PointStamped(m) => &m.header,
            RosMessage::PoseStamped(m) => &m.header,
        }
    }

    /// The header stamp: the message's time on its sensor's clock.
    pub fn stamp_ns(&self) -> i64 {
        self.header().stamp_ns
    }

    /// The points of a PointCloud2 or Livox message; `None` for other types.
    pub fn into_point_cloud(self) -> Option<PointCloud> {
        match self {
            RosMessage::PointCloud2(cloud) => Some(cloud),
            RosMessage::LivoxCustomMsg(livox) => Some(livox.to_point_cloud()),
            RosMessage::CompressedImage(_)
            | RosMessage::Image(_)
            | RosMessage::CameraInfo(_)
            | RosMessage::PointStamped(_)
            | RosMessage::PoseStamped(_) => None,
        }
    }
}
