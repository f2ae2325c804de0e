//! Schema names and message definition texts, as ROS tools write them.
//!
//! An MCAP channel's schema is a name (`sensor_msgs/PointCloud2` for ROS1,
//! `sensor_msgs/msg/PointCloud2` for ROS2) and a definition text: the
//! message's own `.msg` text followed by each dependency, each introduced by a
//! line of 80 `=` and a `MSG: pkg/Type` line — the format `rosbag` and
//! `ros2 bag` (and `mcap convert`) write, and which the official MCAP readers
//! parse to decode messages dynamically.

use crate::encoding::Encoding;
use crate::msg::MessageKind;

macro_rules! sep {
    ($name:literal) => {
        concat!(
            "================================================================================\n",
            "MSG: ",
            $name,
            "\n"
        )
    };
}

macro_rules! ros1_header {
    () => {
        concat!(
            sep!("std_msgs/Header"),
            "# Standard metadata for higher-level stamped data types.\n",
            "uint32 seq\n",
            "time stamp\n",
            "string frame_id\n"
        )
    };
}

macro_rules! ros2_header {
    () => {
        concat!(
            sep!("std_msgs/Header"),
            "# Standard metadata for higher-level stamped data types.\n",
            "builtin_interfaces/Time stamp\n",
            "string frame_id\n",
            sep!("builtin_interfaces/Time"),
            "int32 sec\n",
            "uint32 nanosec\n"
        )
    };
}

macro_rules! point_field {
    () => {
        concat!(
            sep!("sensor_msgs/PointField"),
            "uint8 INT8    = 1\n",
            "uint8 UINT8   = 2\n",
            "uint8 INT16   = 3\n",
            "uint8 UINT16  = 4\n",
            "uint8 INT32   = 5\n",
            "uint8 UINT32  = 6\n",
            "uint8 FLOAT32 = 7\n",
            "uint8 FLOAT64 = 8\n",
            "string name      # Name of field\n",
            "uint32 offset    # Offset from start of point struct\n",
            "uint8  datatype  # Datatype enumeration, see above\n",
            "uint32 count     # How many elements in the field\n"
        )
    };
}

macro_rules! pointcloud2_body {
    () => {
        concat!(
            "uint32 height\n",
            "uint32 width\n",
            "PointField[] fields\n",
            "bool    is_bigendian # Is this data bigendian?\n",
            "uint32  point_step   # Length of a point in bytes\n",
            "uint32  row_step     # Length of a row in bytes\n",
            "uint8[] data         # Actual point data, size is (row_step*height)\n",
            "bool is_dense        # True if there are no invalid points\n"
        )
    };
}

macro_rules! livox_body {
    () => {
        concat!(
            "uint64 timebase           # The time of first point\n",
            "uint32 point_num          # Total number of pointclouds\n",
            "uint8  lidar_id           # Lidar device id number\n",
            "uint8[3]  rsvd            # Reserved use\n",
            "CustomPoint[] points      # Pointcloud data\n"
        )
    };
}

macro_rules! custom_point {
    ($pkg:literal) => {
        concat!(
            sep!($pkg),
            "uint32 offset_time      # offset time relative to the base time\n",
            "float32 x               # X axis, unit:m\n",
            "float32 y               # Y axis, unit:m\n",
            "float32 z               # Z axis, unit:m\n",
            "uint8 reflectivity      # reflectivity, 0~255\n",
            "uint8 tag               # livox tag\n",
            "uint8 line              # laser number in lidar\n"
        )
    };
}

macro_rules! image_body {
    () => {
        concat!(
            "uint32 height\n",
            "uint32 width\n",
            "string encoding\n",
            "uint8 is_bigendian\n",
            "uint32 step\n",
            "uint8[] data\n"
        )
    };
}

macro_rules! roi {
    () => {
        concat!(
            sep!("sensor_msgs/RegionOfInterest"),
            "uint32 x_offset\n",
            "uint32 y_offset\n",
            "uint32 height\n",
            "uint32 width\n",
            "bool do_rectify\n"
        )
    };
}

macro_rules! camera_info_tail {
    () => {
        concat!(
            "uint32 binning_x\n",
            "uint32 binning_y\n",
            "RegionOfInterest roi\n"
        )
    };
}

macro_rules! geometry_point {
    () => {
        concat!(
            sep!("geometry_msgs/Point"),
            "float64 x\n",
            "float64 y\n",
            "float64 z\n"
        )
    };
}

/// `geometry_msgs/Pose`; ROS2's Quaternion has default values, which ROS1
/// `.msg` syntax does not allow.
macro_rules! pose {
    (ros1) => {
        concat!(
            pose!(head),
            "float64 x\n",
            "float64 y\n",
            "float64 z\n",
            "float64 w\n"
        )
    };
    (ros2) => {
        concat!(
            pose!(head),
            "float64 x 0\n",
            "float64 y 0\n",
            "float64 z 0\n",
            "float64 w 1\n"
        )
    };
    (head) => {
        concat!(
            sep!("geometry_msgs/Pose"),
            "Point position\n",
            "Quaternion orientation\n",
            geometry_point!(),
            sep!("geometry_msgs/Quaternion")
        )
    };
}

const ROS1_POINTCLOUD2: &str = concat!(
    "Header header\n",
    pointcloud2_body!(),
    ros1_header!(),
    point_field!()
);
const ROS2_POINTCLOUD2: &str = concat!(
    "std_msgs/Header header\n",
    pointcloud2_body!(),
    ros2_header!(),
    point_field!()
);
const ROS1_LIVOX: &str = concat!(
    "Header header\n",
    livox_body!(),
    ros1_header!(),
    custom_point!("livox_ros_driver/CustomPoint")
);
const ROS2_LIVOX: &str = concat!(
    "std_msgs/Header header\n",
    livox_body!(),
    ros2_header!(),
    custom_point!("livox_ros_driver2/CustomPoint")
);
const ROS1_COMPRESSED_IMAGE: &str = concat!(
    "Header header\n",
    "string format\n",
    "uint8[] data\n",
    ros1_header!()
);
const ROS2_COMPRESSED_IMAGE: &str = concat!(
    "std_msgs/Header header\n",
    "string format\n",
    "uint8[] data\n",
    ros2_header!()
);
const ROS1_IMAGE: &str = concat!("Header header\n", image_body!(), ros1_header!());
const ROS2_IMAGE: &str = concat!("std_msgs/Header header\n", image_body!(), ros2_header!());
const ROS1_CAMERA_INFO: &str = concat!(
    "Header header\n",
    "uint32 height\n",
    "uint32 width\n",
    "string distortion_model\n",
    "float64[] D\n",
    "float64[9]  K\n",
    "float64[9]  R\n",
    "float64[12] P\n",
    camera_info_tail!(),
    ros1_header!(),
    roi!()
);
const ROS2_CAMERA_INFO: &str = concat!(
    "std_msgs/Header header\n",
    "uint32 height\n",
    "uint32 width\n",
    "string distortion_model\n",
    "float64[] d\n",
    "float64[9]  k\n",
    "float64[9]  r\n",
    "float64[12] p\n",
    camera_info_tail!(),
    ros2_header!(),
    roi!()
);
const ROS1_POINT_STAMPED: &str = concat!(
    "Header header\n",
    "Point point\n",
    ros1_header!(),
    geometry_point!()
);
const ROS2_POINT_STAMPED: &str = concat!(
    "std_msgs/Header header\n",
    "Point point\n",
    ros2_header!(),
    geometry_point!()
);
const ROS1_POSE_STAMPED: &str = concat!(
    "Header header\n",
    "Pose pose\n",
    ros1_header!(),
    pose!(ros1)
);
const ROS2_POSE_STAMPED: &str = concat!(
    "std_msgs/Header header\n",
    "Pose pose\n",
    ros2_header!(),
    pose!(ros2)
);

impl MessageKind {
    /// The schema name as ROS writes it: `sensor_msgs/PointCloud2` (ROS1) or
    /// `sensor_msgs/msg/PointCloud2` (ROS2). Livox is `livox_ros_driver/CustomMsg`
    /// for ROS1 and `livox_ros_driver2/msg/CustomMsg` for ROS2, the drivers' names.
    pub fn schema_name(self, encoding: Encoding) -> &'static str {
        match (encoding, self) {
            (Encoding::Ros1, MessageKind::PointCloud2) => "sensor_msgs/PointCloud2",
            (Encoding::Ros1, MessageKind::LivoxCustomMsg) => "livox_ros_driver/CustomMsg",
            (Encoding::Ros1, MessageKind::CompressedImage) => "sensor_msgs/CompressedImage",
            (Encoding::Ros1, MessageKind::Image) => "sensor_msgs/Image",
            (Encoding::Ros1, MessageKind::CameraInfo) => "sensor_msgs/CameraInfo",
            (Encoding::Ros1, MessageKind::PointStamped) => "geometry_msgs/PointStamped",
            (Encoding::Ros1, MessageKind::PoseStamped) => "geometry_msgs/PoseStamped",
            (Encoding::Ros2Cdr, MessageKind::PointCloud2) => "sensor_msgs/msg/PointCloud2",
            (Encoding::Ros2Cdr, MessageKind::LivoxCustomMsg) => "livox_ros_driver2/msg/CustomMsg",
            (Encoding::Ros2Cdr, MessageKind::CompressedImage) => "sensor_msgs/msg/CompressedImage",
            (Encoding::Ros2Cdr, MessageKind::Image) => "sensor_msgs/msg/Image",
            (Encoding::Ros2Cdr, MessageKind::CameraInfo) => "sensor_msgs/msg/CameraInfo",
            (Encoding::Ros2Cdr, MessageKind::PointStamped) => "geometry_msgs/msg/PointStamped",
            (Encoding::Ros2Cdr, MessageKind::PoseStamped) => "geometry_msgs/msg/PoseStamped",
        }
    }

    /// The full definition text (`ros1msg` or `ros2msg`) with dependencies.
    pub fn schema_text(self, encoding: Encoding) -> &'static str {
        match (encoding, self) {
            (Encoding::Ros1, MessageKind::PointCloud2) => ROS1_POINTCLOUD2,
            (Encoding::Ros1, MessageKind::LivoxCustomMsg) => ROS1_LIVOX,
            (Encoding::Ros1, MessageKind::CompressedImage) => ROS1_COMPRESSED_IMAGE,
            (Encoding::Ros1, MessageKind::Image) => ROS1_IMAGE,
            (Encoding::Ros1, MessageKind::CameraInfo) => ROS1_CAMERA_INFO,
            (Encoding::Ros1, MessageKind::PointStamped) => ROS1_POINT_STAMPED,
            (Encoding::Ros1, MessageKind::PoseStamped) => ROS1_POSE_STAMPED,
            (Encoding::Ros2Cdr, MessageKind::PointCloud2) => ROS2_POINTCLOUD2,
            (Encoding::Ros2Cdr, MessageKind::LivoxCustomMsg) => ROS2_LIVOX,
            (Encoding::Ros2Cdr, MessageKind::CompressedImage) => ROS2_COMPRESSED_IMAGE,
            (Encoding::Ros2Cdr, MessageKind::Image) => ROS2_IMAGE,
            (Encoding::Ros2Cdr, MessageKind::CameraInfo) => ROS2_CAMERA_INFO,
            (Encoding::Ros2Cdr, MessageKind::PointStamped) => ROS2_POINT_STAMPED,
            (Encoding::Ros2Cdr, MessageKind::PoseStamped) => ROS2_POSE_STAMPED,
        }
    }

    /// The message type used in error messages, e.g. `PointCloud2`.
    pub fn short_name(self) -> &'static str {
        match self {
            MessageKind::PointCloud2 => "PointCloud2",
            MessageKind::LivoxCustomMsg => "CustomMsg",
            MessageKind::CompressedImage => "CompressedImage",
            MessageKind::Image => "Image",
            MessageKind::CameraInfo => "CameraInfo",
            MessageKind::PointStamped => "PointStamped",
            MessageKind::PoseStamped => "PoseStamped",
        }
    }

    /// The kind for a schema name in either form. `pkg/msg/Type` and
    /// `pkg/Type` are both accepted whatever the encoding (converters differ),
    /// and both Livox driver packages are accepted.
    pub fn from_schema_name(schema_name: &str) -> Option<MessageKind> {
        let (package, rest) = schema_name.split_once('/')?;
        let type_name = rest.strip_prefix("msg/").unwrap_or(rest);
        match (package, type_name) {
            ("sensor_msgs", "PointCloud2") => Some(MessageKind::PointCloud2),
            ("livox_ros_driver" | "livox_ros_driver2", "CustomMsg") => {
                Some(MessageKind::LivoxCustomMsg)
            }
            ("sensor_msgs", "CompressedImage") => Some(MessageKind::CompressedImage),
            ("sensor_msgs", "Image") => Some(MessageKind::Image),
            ("sensor_msgs", "CameraInfo") => Some(MessageKind::CameraInfo),
            ("geometry_msgs", "PointStamped") => Some(MessageKind::PointStamped),
            ("geometry_msgs", "PoseStamped") => Some(MessageKind::PoseStamped),
            _ => None,
        }
    }
}
