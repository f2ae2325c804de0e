//! Resolving a `PointCloud2` field layout: which bytes of a point hold x, y,
//! z, intensity and time, checked against `point_step`, and how a time value
//! becomes nanoseconds after the stamp. The rules are documented on
//! [`crate::PointCloud`].

use crate::error::LogError;
use crate::wire::{NANOS_PER_SEC, WireReader};

pub(crate) const INT8: u8 = 1;
pub(crate) const UINT8: u8 = 2;
pub(crate) const INT16: u8 = 3;
pub(crate) const UINT16: u8 = 4;
pub(crate) const INT32: u8 = 5;
pub(crate) const UINT32: u8 = 6;
pub(crate) const FLOAT32: u8 = 7;
pub(crate) const FLOAT64: u8 = 8;

const TIME_FIELDS: [&str; 4] = ["t", "offset_time", "time", "timestamp"];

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

pub(crate) struct RawField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
}

/// Reads one numeric field of a point.
#[derive(Clone, Copy)]
pub(crate) struct Accessor {
    offset: usize,
    datatype: u8,
}

macro_rules! num {
    ($t:ty, $bytes:expr, $be:expr) => {{
        let array: [u8; std::mem::size_of::<$t>()] = $bytes.try_into().ok()?;
        (if $be {
            <$t>::from_be_bytes(array)
        } else {
            <$t>::from_le_bytes(array)
        }) as f64
    }};
}

impl Accessor {
    pub fn read(self, point: &[u8], big_endian: bool) -> Option<f64> {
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
pub(crate) enum TimeUnit {
    OffsetNs,
    OffsetSeconds,
    ByMagnitude,
}

pub(crate) struct Layout {
    pub x: Accessor,
    pub y: Accessor,
    pub z: Accessor,
    pub intensity: Option<Accessor>,
    pub time: Option<(Accessor, TimeUnit)>,
}

pub(crate) struct LayoutContext<'r, 'a> {
    pub reader: &'r WireReader<'a>,
    pub fields: &'r [RawField],
    pub fields_at: usize,
    pub point_step: u32,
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
                Err(self.error(format!(
                    "no `{name}` field; the cloud has [{}]",
                    names.join(", ")
                )))
            }
        }
    }

    pub fn layout(&self) -> Result<Layout, LogError> {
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
pub(crate) fn time_offset_ns(value: f64, unit: TimeUnit, stamp_ns: i64) -> Option<i64> {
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
