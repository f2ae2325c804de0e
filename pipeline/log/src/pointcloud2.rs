//! `sensor_msgs/PointCloud2` of any field layout, to and from [`PointCloud`].
//!
//! Reading accepts every layout that has `x`, `y`, `z` as float32 (or
//! float64), honouring `point_step`, `row_step`, `height` and
//! `is_bigendian`, and skips points whose coordinates are not finite.
//!
//! * Intensity: the field `intensity`, of any numeric type (float32, uint8,
//!   uint16, ...), converted to f32.
//! * Per-point time: the first of `t`, `offset_time`, `time`, `timestamp`
//!   present, interpreted by type:
//!   - uint32 / int32: nanoseconds after the header stamp (Ouster `t`,
//!     Livox `offset_time`);
//!   - float32: seconds after the header stamp (Velodyne `time`);
//!   - float64: by magnitude, since drivers disagree: |v| ≥ 1e15 is an
//!     absolute time in nanoseconds (livox_ros_driver2 `timestamp`),
//!     1e6 ≤ |v| < 1e15 an absolute time in seconds (Hesai, Robosense
//!     `timestamp`), smaller a seconds offset after the stamp. No scan lasts
//!     1e6 s (11 days), and absolute epoch times are ≥ 1e9 s.
//!
//!   Absolute times become offsets from the header stamp. A point whose time
//!   is not finite is skipped like a NaN point. Other time types are an error.
//!
//! Writing produces float32 `x, y, z` (+ float32 `intensity`) (+ uint32 `t`,
//! nanoseconds after the stamp, which must then be in `0..=u32::MAX`),
//! little endian, `height` 1.

use crate::error::LogError;
use crate::msg::{Header, Point, PointCloud};
use crate::wire::{WireReader, WireWriter};

const INT8: u8 = 1;
const UINT8: u8 = 2;
const INT16: u8 = 3;
const UINT16: u8 = 4;
const INT32: u8 = 5;
const UINT32: u8 = 6;
const FLOAT32: u8 = 7;
const FLOAT64: u8 = 8;

/// Smallest wire size of one `PointField` (empty name, packed).
const MIN_FIELD_BYTES: usize = 4 + 4 + 1 + 4;
const TIME_FIELDS: [&str; 4] = ["t", "offset_time", "time", "timestamp"];
const NANOS_PER_SEC: i64 = 1_000_000_000;

fn datatype_size(datatype: u8) -> Option<usize> {
    match datatype {
        INT8 | UINT8 => Some(1),
        INT16 | UINT16 => Some(2),
        INT32 | UINT32 | FLOAT32 => Some(4),
        FLOAT64 => Some(8),
        _ => None,
    }
}

fn datatype_name(datatype: u8) -> &'static str {
    match datatype {
        INT8 => "int8",
        UINT8 => "uint8",
        INT16 => "int16",
        UINT16 => "uint16",
        INT32 => "int32",
        UINT32 => "uint32",
        FLOAT32 => "float32",
        FLOAT64 => "float64",
        _ => "unknown",
    }
}

struct RawField {
    name: String,
    offset: u32,
    datatype: u8,
}

/// Reads one numeric field of a point.
#[derive(Clone, Copy)]
struct Accessor {
    offset: usize,
    datatype: u8,
}

macro_rules! num {
    ($t:ty, $bytes:expr, $be:expr) => {{
        let array: [u8; std::mem::size_of::<$t>()] = $bytes.try_into().ok()?;
        (if $be { <$t>::from_be_bytes(array) } else { <$t>::from_le_bytes(array) }) as f64
    }};
}

impl Accessor {
    fn read(self, point: &[u8], big_endian: bool) -> Option<f64> {
        let size = datatype_size(self.datatype)?;
        let bytes = point.get(self.offset..self.offset.checked_add(size)?)?;
        Some(match self.datatype {
            INT8 => num!(i8, bytes, big_endian),
            UINT8 => num!(u8, bytes, big_endian),
            INT16 => num!(i16, bytes, big_endian),
            UINT16 => num!(u16, bytes, big_endian),
            INT32 => num!(i32, bytes, big_endian),
            UINT32 => num!(u32, bytes, big_endian),
            FLOAT32 => num!(f32, bytes, big_endian),
            FLOAT64 => num!(f64, bytes, big_endian),
            _ => return None,
        })
    }
}

#[derive(Clone, Copy)]
enum TimeUnit {
    OffsetNs,
    OffsetSeconds,
    ByMagnitude,
}

struct Layout {
    x: Accessor,
    y: Accessor,
    z: Accessor,
    intensity: Option<Accessor>,
    time: Option<(Accessor, TimeUnit)>,
}

struct LayoutContext<'r, 'a> {
    reader: &'r WireReader<'a>,
    fields: &'r [RawField],
    fields_at: usize,
    point_step: u32,
}

impl LayoutContext<'_, '_> {
    fn error(&self, problem: String) -> LogError {
        self.reader.invalid("fields", self.fields_at, problem)
    }

    fn find(&self, name: &str) -> Option<&RawField> {
        self.fields.iter().find(|field| field.name == name)
    }

    fn accessor(&self, field: &RawField, allowed: &[u8], role: &str) -> Result<Accessor, LogError> {
        let size = match datatype_size(field.datatype) {
            Some(size) if allowed.contains(&field.datatype) => size,
            _ => {
                let names: Vec<&str> = allowed.iter().map(|&d| datatype_name(d)).collect();
                return Err(self.error(format!(
                    "{role} field `{}` has datatype {} ({}), expected {}",
                    field.name,
                    datatype_name(field.datatype),
                    field.datatype,
                    names.join(" or ")
                )));
            }
        };
        if u64::from(field.offset) + size as u64 > u64::from(self.point_step) {
            return Err(self.error(format!(
                "field `{}` ({}, at byte {}) does not fit in point_step {}",
                field.name,
                datatype_name(field.datatype),
                field.offset,
                self.point_step
            )));
        }
        Ok(Accessor {
            offset: field.offset as usize,
            datatype: field.datatype,
        })
    }

    fn coordinate(&self, name: &str) -> Result<Accessor, LogError> {
        match self.find(name) {
            Some(field) => self.accessor(field, &[FLOAT32, FLOAT64], "coordinate"),
            None => {
                let names: Vec<&str> = self.fields.iter().map(|f| f.name.as_str()).collect();
                Err(self.error(format!("no `{name}` field; the cloud has [{}]", names.join(", "))))
            }
        }
    }

    fn layout(&self) -> Result<Layout, LogError> {
        let any = [INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64];
        let intensity = match self.find("intensity") {
            Some(field) => Some(self.accessor(field, &any, "intensity")?),
            None => None,
        };
        let time = match TIME_FIELDS.iter().find_map(|name| self.find(name)) {
            Some(field) => {
                let accessor = self.accessor(field, &[UINT32, INT32, FLOAT32, FLOAT64], "time")?;
                let unit = match field.datatype {
                    FLOAT32 => TimeUnit::OffsetSeconds,
                    FLOAT64 => TimeUnit::ByMagnitude,
                    _ => TimeUnit::OffsetNs,
                };
                Some((accessor, unit))
            }
            None => None,
        };
        Ok(Layout {
            x: self.coordinate("x")?,
            y: self.coordinate("y")?,
            z: self.coordinate("z")?,
            intensity,
            time,
        })
    }
}

/// A point's time as nanoseconds after the stamp; `None` if not finite.
fn time_offset_ns(value: f64, unit: TimeUnit, stamp_ns: i64) -> Option<i64> {
    let sec = stamp_ns.div_euclid(NANOS_PER_SEC) as f64;
    let nsec = stamp_ns.rem_euclid(NANOS_PER_SEC) as f64;
    let offset = match unit {
        TimeUnit::OffsetNs => value,
        TimeUnit::OffsetSeconds => value * 1e9,
        TimeUnit::ByMagnitude if value.abs() >= 1e15 => value - stamp_ns as f64,
        TimeUnit::ByMagnitude if value.abs() >= 1e6 => (value - sec) * 1e9 - nsec,
        TimeUnit::ByMagnitude => value * 1e9,
    };
    // `as` saturates for finite values out of range.
    offset.is_finite().then(|| offset.round() as i64)
}

/// Decodes a `PointCloud2` payload (after its encoding's preamble).
pub(crate) fn decode(r: &mut WireReader<'_>) -> Result<PointCloud, LogError> {
    let header: Header = r.header()?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let fields_at = r.position();
    let count = r.seq_len("fields", MIN_FIELD_BYTES)?;
    let mut fields = Vec::with_capacity(count);
    for _ in 0..count {
        let name = r.string("fields.name")?;
        let offset = r.u32("fields.offset")?;
        let datatype = r.u8("fields.datatype")?;
        let _count = r.u32("fields.count")?;
        fields.push(RawField { name, offset, datatype });
    }
    let big_endian = r.bool("is_bigendian")?;
    let point_step_at = r.position();
    let point_step = r.u32("point_step")?;
    let row_step = r.u32("row_step")?;
    let data_at = r.position();
    let data = r.byte_seq("data")?;
    let _is_dense = r.bool("is_dense")?;

    let layout = LayoutContext { reader: r, fields: &fields, fields_at, point_step }.layout()?;

    let row_bytes = u64::from(width) * u64::from(point_step);
    if height > 1 && u64::from(row_step) < row_bytes {
        return Err(r.invalid(
            "row_step",
            point_step_at + 4,
            format!("row_step {row_step} is less than width {width} × point_step {point_step}"),
        ));
    }
    let needed = if height == 0 || width == 0 {
        0
    } else {
        u64::from(height - 1) * u64::from(row_step) + row_bytes
    };
    if (data.len() as u64) < needed {
        return Err(r.invalid(
            "data",
            data_at,
            format!(
                "expected at least {needed} bytes for {height} rows of {width} points \
                 (point_step {point_step}, row_step {row_step}), found {}",
                data.len()
            ),
        ));
    }

    let stamp_ns = header.stamp_ns;
    let step = point_step as usize;
    let mut points = Vec::with_capacity(u64::from(height).saturating_mul(u64::from(width)) as usize);
    for row in 0..height as usize {
        let row_start = row.saturating_mul(row_step as usize);
        for col in 0..width as usize {
            let start = row_start.saturating_add(col.saturating_mul(step));
            let bytes = data
                .get(start..start.saturating_add(step))
                .ok_or_else(|| r.invalid("data", data_at, format!("point at byte {start} lies outside the data")))?;
            // The layout check guarantees each accessor fits in `bytes`.
            let (Some(x), Some(y), Some(z)) = (
                layout.x.read(bytes, big_endian),
                layout.y.read(bytes, big_endian),
                layout.z.read(bytes, big_endian),
            ) else {
                continue;
            };
            let (x, y, z) = (x as f32, y as f32, z as f32);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                continue;
            }
            let intensity = match layout.intensity {
                Some(accessor) => accessor.read(bytes, big_endian).unwrap_or(0.0) as f32,
                None => 0.0,
            };
            let time_offset_ns = match layout.time {
                Some((accessor, unit)) => {
                    match accessor.read(bytes, big_endian).and_then(|v| time_offset_ns(v, unit, stamp_ns)) {
                        Some(offset) => offset,
                        None => continue,
                    }
                }
                None => 0,
            };
            points.push(Point { x, y, z, intensity, time_offset_ns });
        }
    }
    Ok(PointCloud {
        header,
        points,
        has_intensity: layout.intensity.is_some(),
        has_time: layout.time.is_some(),
    })
}

/// Encodes a [`PointCloud`] as a dense little-endian `PointCloud2`.
pub(crate) fn encode(w: &mut WireWriter<'_>, cloud: &PointCloud) -> Result<(), LogError> {
    let mut fields: Vec<(&str, u32, u8)> = vec![("x", 0, FLOAT32), ("y", 4, FLOAT32), ("z", 8, FLOAT32)];
    let mut point_step = 12u32;
    if cloud.has_intensity {
        fields.push(("intensity", point_step, FLOAT32));
        point_step += 4;
    }
    if cloud.has_time {
        fields.push(("t", point_step, UINT32));
        point_step += 4;
    }
    let width = u32::try_from(cloud.points.len())
        .map_err(|_| encode_error("width", format!("{} points do not fit a uint32 width", cloud.points.len())))?;
    let row_step = width
        .checked_mul(point_step)
        .ok_or_else(|| encode_error("row_step", format!("{width} points × {point_step} bytes overflow uint32")))?;

    w.header(&cloud.header)?;
    w.u32(1);
    w.u32(width);
    w.seq_len("fields", fields.len())?;
    for (name, offset, datatype) in &fields {
        w.string("fields.name", name)?;
        w.u32(*offset);
        w.u8(*datatype);
        w.u32(1);
    }
    w.bool(false);
    w.u32(point_step);
    w.u32(row_step);
    w.seq_len("data", row_step as usize)?;
    let mut dense = true;
    for (index, p) in cloud.points.iter().enumerate() {
        dense &= p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
        w.raw(&p.x.to_le_bytes());
        w.raw(&p.y.to_le_bytes());
        w.raw(&p.z.to_le_bytes());
        if cloud.has_intensity {
            w.raw(&p.intensity.to_le_bytes());
        }
        if cloud.has_time {
            let t = u32::try_from(p.time_offset_ns).map_err(|_| {
                encode_error(
                    "data",
                    format!(
                        "point {index} has time_offset_ns {}, outside the 0..=4294967295 ns of uint32 `t`",
                        p.time_offset_ns
                    ),
                )
            })?;
            w.raw(&t.to_le_bytes());
        }
    }
    w.bool(dense);
    Ok(())
}

fn encode_error(field: &'static str, problem: String) -> LogError {
    LogError::Encode { message: "PointCloud2", field, problem }
}
