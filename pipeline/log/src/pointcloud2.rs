//! `sensor_msgs/PointCloud2` of any field layout, to and from
//! [`PointCloud`]. What layouts are accepted and how per-point times are read
//! is documented on [`PointCloud`]; the field resolution itself is in
//! `cloud_layout.rs`.

use crate::cloud_layout::{FLOAT32, LayoutContext, RawField, UINT32, time_offset_ns};
use crate::error::LogError;
use crate::msg::{Header, Point, PointCloud};
use crate::wire::WireReader;
use crate::wire_writer::WireWriter;

/// Smallest wire size of one `PointField` (empty name, packed).
const MIN_FIELD_BYTES: usize = 4 + 4 + 1 + 4;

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
        fields.push(RawField {
            name,
            offset,
            datatype,
        });
    }
    let big_endian = r.bool("is_bigendian")?;
    let point_step_at = r.position();
    let point_step = r.u32("point_step")?;
    let row_step = r.u32("row_step")?;
    let data_at = r.position();
    let data = r.byte_seq("data")?;
    let _is_dense = r.bool("is_dense")?;

    let layout = LayoutContext {
        reader: r,
        fields: &fields,
        fields_at,
        point_step,
    }
    .layout()?;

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
    let mut points =
        Vec::with_capacity(u64::from(height).saturating_mul(u64::from(width)) as usize);
    // With no columns there is nothing to visit (and `height` alone may be
    // four billion).
    let rows = if width == 0 { 0 } else { height as usize };
    for row in 0..rows {
        let row_start = row.saturating_mul(row_step as usize);
        for col in 0..width as usize {
            let start = row_start.saturating_add(col.saturating_mul(step));
            let bytes = data.get(start..start.saturating_add(step)).ok_or_else(|| {
                r.invalid(
                    "data",
                    data_at,
                    format!("point at byte {start} lies outside the data"),
                )
            })?;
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
                    match accessor
                        .read(bytes, big_endian)
                        .and_then(|v| time_offset_ns(v, unit, stamp_ns))
                    {
                        Some(offset) => offset,
                        None => continue,
                    }
                }
                None => 0,
            };
            points.push(Point {
                x,
                y,
                z,
                intensity,
                time_offset_ns,
            });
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
    let mut fields: Vec<(&str, u32, u8)> =
        vec![("x", 0, FLOAT32), ("y", 4, FLOAT32), ("z", 8, FLOAT32)];
    let mut point_step = 12u32;
    if cloud.has_intensity {
        fields.push(("intensity", point_step, FLOAT32));
        point_step += 4;
    }
    if cloud.has_time {
        fields.push(("t", point_step, UINT32));
        point_step += 4;
    }
    let width = u32::try_from(cloud.points.len()).map_err(|_| {
        encode_error(
            "width",
            format!("{} points do not fit a uint32 width", cloud.points.len()),
        )
    })?;
    let row_step = width.checked_mul(point_step).ok_or_else(|| {
        encode_error(
            "row_step",
            format!("{width} points × {point_step} bytes overflow uint32"),
        )
    })?;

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
    LogError::Encode {
        message: "PointCloud2",
        field,
        problem,
    }
}
