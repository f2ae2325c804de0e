//! Encoding and decoding [`RosMessage`]s in `ros1` and `cdr`, and dispatch by
//! (message encoding, schema name).
//!
//! Decoders are hand-written over a bounds-checked reader (`wire.rs`) that checks every
//! read; they never panic on malformed input and return errors naming the
//! field and byte offset. Bytes after the last field are ignored (CDR
//! writers may pad). `sensor_msgs/PointCloud2` has its own module,
//! `pointcloud2.rs`; the layouts it accepts are described on [`crate::PointCloud`].

use nalgebra::{Point3, Quaternion};

use crate::encoding::Encoding;
use crate::error::LogError;
use crate::msg::{
    CameraInfo, CompressedImage, Image, LivoxCustomMsg, LivoxPoint, MessageKind, PointStamped,
    Pose, PoseStamped, RegionOfInterest, RosMessage,
};
use crate::pointcloud2;
use crate::wire::WireReader;
use crate::wire_writer::WireWriter;

/// Decodes a payload given its channel's MCAP `message_encoding` (`cdr` or
/// `ros1`) and schema name (either `pkg/Type` or `pkg/msg/Type`).
pub fn decode(
    message_encoding: &str,
    schema_name: &str,
    data: &[u8],
) -> Result<RosMessage, LogError> {
    match (
        Encoding::from_message_encoding(message_encoding),
        MessageKind::from_schema_name(schema_name),
    ) {
        (Some(encoding), Some(kind)) => decode_kind(encoding, kind, data),
        (encoding, _) => Err(LogError::UnknownSchema {
            message_encoding: message_encoding.to_owned(),
            schema_name: schema_name.to_owned(),
            supported: supported_list(encoding),
        }),
    }
}

fn supported_list(encoding: Option<Encoding>) -> String {
    match encoding {
        Some(encoding) => MessageKind::ALL
            .iter()
            .map(|kind| kind.schema_name(encoding))
            .collect::<Vec<_>>()
            .join(", "),
        None => "message encodings `cdr` and `ros1` only".to_owned(),
    }
}

/// Decodes a payload of a known type and encoding.
pub fn decode_kind(
    encoding: Encoding,
    kind: MessageKind,
    data: &[u8],
) -> Result<RosMessage, LogError> {
    let mut r = WireReader::new(encoding, kind.short_name(), data)?;
    Ok(match kind {
        MessageKind::PointCloud2 => RosMessage::PointCloud2(pointcloud2::decode(&mut r)?),
        MessageKind::LivoxCustomMsg => RosMessage::LivoxCustomMsg(decode_livox(&mut r)?),
        MessageKind::CompressedImage => RosMessage::CompressedImage(CompressedImage {
            header: r.header()?,
            format: r.string("format")?,
            data: r.byte_seq("data")?.to_vec(),
        }),
        MessageKind::Image => RosMessage::Image(Image {
            header: r.header()?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.u8("is_bigendian")?,
            step: r.u32("step")?,
            data: r.byte_seq("data")?.to_vec(),
        }),
        MessageKind::CameraInfo => RosMessage::CameraInfo(Box::new(decode_camera_info(&mut r)?)),
        MessageKind::PointStamped => RosMessage::PointStamped(PointStamped {
            header: r.header()?,
            point: read_point(&mut r, ["point.x", "point.y", "point.z"])?,
        }),
        MessageKind::PoseStamped => RosMessage::PoseStamped(PoseStamped {
            header: r.header()?,
            pose: Pose {
                position: read_point(
                    &mut r,
                    ["pose.position.x", "pose.position.y", "pose.position.z"],
                )?,
                orientation: {
                    let x = r.f64("pose.orientation.x")?;
                    let y = r.f64("pose.orientation.y")?;
                    let z = r.f64("pose.orientation.z")?;
                    let w = r.f64("pose.orientation.w")?;
                    Quaternion::new(w, x, y, z)
                },
            },
        }),
    })
}

/// Encodes a message; the result is the MCAP message payload.
pub fn encode(encoding: Encoding, message: &RosMessage) -> Result<Vec<u8>, LogError> {
    let mut buf = Vec::new();
    encode_into(encoding, message, &mut buf)?;
    Ok(buf)
}

/// Encodes a message into `buf` (cleared first), reusing its allocation.
pub fn encode_into(
    encoding: Encoding,
    message: &RosMessage,
    buf: &mut Vec<u8>,
) -> Result<(), LogError> {
    let mut w = WireWriter::new(encoding, message.kind().short_name(), buf);
    match message {
        RosMessage::PointCloud2(cloud) => pointcloud2::encode(&mut w, cloud),
        RosMessage::LivoxCustomMsg(livox) => encode_livox(&mut w, livox),
        RosMessage::CompressedImage(image) => {
            w.header(&image.header)?;
            w.string("format", &image.format)?;
            w.byte_seq("data", &image.data)
        }
        RosMessage::Image(image) => {
            w.header(&image.header)?;
            w.u32(image.height);
            w.u32(image.width);
            w.string("encoding", &image.encoding)?;
            w.u8(image.is_bigendian);
            w.u32(image.step);
            w.byte_seq("data", &image.data)
        }
        RosMessage::CameraInfo(info) => encode_camera_info(&mut w, info),
        RosMessage::PointStamped(point) => {
            w.header(&point.header)?;
            write_point(&mut w, &point.point);
            Ok(())
        }
        RosMessage::PoseStamped(pose) => {
            w.header(&pose.header)?;
            write_point(&mut w, &pose.pose.position);
            let q = &pose.pose.orientation;
            w.f64(q.i);
            w.f64(q.j);
            w.f64(q.k);
            w.f64(q.w);
            Ok(())
        }
    }
}

fn read_point(
    r: &mut WireReader<'_>,
    [fx, fy, fz]: [&'static str; 3],
) -> Result<Point3<f64>, LogError> {
    let x = r.f64(fx)?;
    let y = r.f64(fy)?;
    let z = r.f64(fz)?;
    Ok(Point3::new(x, y, z))
}

fn write_point(w: &mut WireWriter<'_>, point: &Point3<f64>) {
    w.f64(point.x);
    w.f64(point.y);
    w.f64(point.z);
}

/// Wire bytes of one packed `CustomPoint` (CDR adds one byte of padding
/// between points, which only makes the bound looser).
const LIVOX_POINT_BYTES: usize = 4 + 3 * 4 + 3;

fn decode_livox(r: &mut WireReader<'_>) -> Result<LivoxCustomMsg, LogError> {
    let header = r.header()?;
    let timebase_ns = r.u64("timebase")?;
    let point_num_at = r.position();
    let point_num = r.u32("point_num")?;
    let lidar_id = r.u8("lidar_id")?;
    let mut rsvd = [0u8; 3];
    rsvd.copy_from_slice(r.take(3, "rsvd")?);
    let len = r.seq_len("points", LIVOX_POINT_BYTES)?;
    if u64::from(point_num) != len as u64 {
        return Err(r.invalid(
            "point_num",
            point_num_at,
            format!("says {point_num} points, but the points sequence holds {len}"),
        ));
    }
    let mut points = Vec::with_capacity(len);
    for _ in 0..len {
        points.push(LivoxPoint {
            offset_time_ns: r.u32("points.offset_time")?,
            x: r.f32("points.x")?,
            y: r.f32("points.y")?,
            z: r.f32("points.z")?,
            reflectivity: r.u8("points.reflectivity")?,
            tag: r.u8("points.tag")?,
            line: r.u8("points.line")?,
        });
    }
    Ok(LivoxCustomMsg {
        header,
        timebase_ns,
        lidar_id,
        rsvd,
        points,
    })
}

fn encode_livox(w: &mut WireWriter<'_>, livox: &LivoxCustomMsg) -> Result<(), LogError> {
    w.header(&livox.header)?;
    w.u64(livox.timebase_ns);
    // point_num and the sequence length are the same number.
    w.seq_len("point_num", livox.points.len())?;
    w.u8(livox.lidar_id);
    w.raw(&livox.rsvd);
    w.seq_len("points", livox.points.len())?;
    for p in &livox.points {
        w.u32(p.offset_time_ns);
        w.f32(p.x);
        w.f32(p.y);
        w.f32(p.z);
        w.u8(p.reflectivity);
        w.u8(p.tag);
        w.u8(p.line);
    }
    Ok(())
}

fn decode_camera_info(r: &mut WireReader<'_>) -> Result<CameraInfo, LogError> {
    Ok(CameraInfo {
        header: r.header()?,
        height: r.u32("height")?,
        width: r.u32("width")?,
        distortion_model: r.string("distortion_model")?,
        d: r.f64_seq("d")?,
        k: r.f64_array("k")?,
        r: r.f64_array("r")?,
        p: r.f64_array("p")?,
        binning_x: r.u32("binning_x")?,
        binning_y: r.u32("binning_y")?,
        roi: RegionOfInterest {
            x_offset: r.u32("roi.x_offset")?,
            y_offset: r.u32("roi.y_offset")?,
            height: r.u32("roi.height")?,
            width: r.u32("roi.width")?,
            do_rectify: r.bool("roi.do_rectify")?,
        },
    })
}

fn encode_camera_info(w: &mut WireWriter<'_>, info: &CameraInfo) -> Result<(), LogError> {
    w.header(&info.header)?;
    w.u32(info.height);
    w.u32(info.width);
    w.string("distortion_model", &info.distortion_model)?;
    w.f64_seq("d", &info.d)?;
    w.f64_array(&info.k);
    w.f64_array(&info.r);
    w.f64_array(&info.p);
    w.u32(info.binning_x);
    w.u32(info.binning_y);
    w.u32(info.roi.x_offset);
    w.u32(info.roi.y_offset);
    w.u32(info.roi.height);
    w.u32(info.roi.width);
    w.bool(info.roi.do_rectify);
    Ok(())
}
