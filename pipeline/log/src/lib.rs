//! uavcast-log: ROS messages in MCAP logs, streamed.
//!
//! This crate owns everything between a rig's raw log bytes and typed sensor
//! messages:
//!
//! * [`msg`]: plain Rust structs for the messages a rig records —
//!   `sensor_msgs/PointCloud2` (any field layout, as a [`PointCloud`]), Livox
//!   `CustomMsg`, `CompressedImage`, `Image`, `CameraInfo`, `PointStamped`,
//!   `PoseStamped` — and the [`RosMessage`] enum over them.
//! * [`codec`]: hand-written `ros1` and `cdr` codecs (both directions,
//!   big-endian CDR on read) that never panic on malformed input; [`schema`]:
//!   the schema names and definition texts ROS tools write.
//! * [`read`]: [`LogReader`], a streaming, constant-memory MCAP reader over
//!   any `std::io::Read`, with a topic filter; [`ordered`]: per-topic header
//!   stamp order; [`summary`]: [`list_channels`].
//! * [`mod@write`]: [`LogWriter`], for the simulator.
//!
//! The library opens no files: callers hand it readers, writers or bytes.
//! Every failure is a [`LogError`] saying what was expected, what was found
//! and where.
//!
//! ```
//! use uavcast_log::{Encoding, Header, LogReader, LogWriter, PointStamped, RosMessage};
//!
//! let mut writer = LogWriter::new(std::io::Cursor::new(Vec::new()), Encoding::Ros2Cdr)?;
//! let fix = RosMessage::PointStamped(PointStamped {
//!     header: Header { seq: 0, stamp_ns: 1_700_000_000_000_000_000, frame_id: "rig".into() },
//!     point: nalgebra::Point3::new(1.0, 2.0, 3.0),
//! });
//! writer.write("/leica/position", 1_700_000_000_000_100_000, &fix)?;
//! let bytes = writer.finish()?.into_inner();
//!
//! for message in LogReader::new(bytes.as_slice()).with_topics(["/leica/position"]) {
//!     assert_eq!(message?.decode()?, fix);
//! }
//! # Ok::<(), uavcast_log::LogError>(())
//! ```

mod cloud_layout;
pub mod codec;
mod encoding;
pub mod error;
pub mod msg;
pub mod ordered;
mod pixels;
mod pointcloud2;
pub mod read;
mod records;
mod registry;
pub mod schema;
pub mod summary;
mod wire;
mod wire_writer;
pub mod write;

pub use codec::{decode, decode_kind, encode, encode_into};
pub use encoding::Encoding;
pub use error::{Location, LogError};
pub use msg::{
    CameraInfo, CompressedImage, Header, Image, LivoxCustomMsg, LivoxPoint, MessageKind, Point,
    PointCloud, PointStamped, Pose, PoseStamped, RegionOfInterest, RosMessage,
};
pub use ordered::{DEFAULT_REORDER_DEPTH, StampOrdered, StampedMessage};
pub use read::{DEFAULT_MAX_RECORD_BYTES, LogMessage, LogReader};
pub use summary::{ChannelInfo, ChannelList, list_channels};
pub use write::{Compression, LogWriter};
