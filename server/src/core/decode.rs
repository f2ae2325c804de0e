//! Frame bytes into pixels: JPEG and PNG through the `image` crate, raw
//! `rgb8`/`bgr8`/`mono8` by layout.
//!
//! [`precheck`] runs first, on the async side and without decoding: the
//! declared and the encoded (header) dimensions must equal the camera's
//! resolution, raw byte counts must match, and the event frame (if any) must
//! have the image's size. Only then does [`decode`] allocate, with the
//! decoder's limits set to the camera's resolution, so an absurd image is
//! rejected before any pixel is decoded.

use std::io::Cursor;

use axum::body::Bytes;
use image::{ImageFormat, ImageReader, Limits};

use super::types::PixelFormat;
use crate::error::ServiceError;
use crate::estimator::{DecodedFrame, EventFrameInput};

/// One frame as a transport received it.
#[derive(Clone, Debug)]
pub struct FrameInput {
    pub timestamp_ns: i64,
    pub format: PixelFormat,
    /// Required for raw formats; checked against the header when given for
    /// encoded ones.
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub data: Bytes,
    pub events: Option<EventFrameInput>,
}

fn encoded_format(format: PixelFormat) -> Option<ImageFormat> {
    match format {
        PixelFormat::Jpeg => Some(ImageFormat::Jpeg),
        PixelFormat::Png => Some(ImageFormat::Png),
        PixelFormat::Rgb8 | PixelFormat::Bgr8 | PixelFormat::Mono8 => None,
    }
}

fn mismatch(what: &str, got: (u32, u32), camera: (u32, u32)) -> ServiceError {
    ServiceError::FrameSizeMismatch(format!(
        "{what} is {}×{} but the camera's resolution is {}×{}",
        got.0, got.1, camera.0, camera.1
    ))
}

/// Checks sizes without decoding (cheap; runs before admission to a worker).
pub(crate) fn precheck(frame: &FrameInput, camera: (u32, u32)) -> Result<(), ServiceError> {
    if frame.timestamp_ns < 0 {
        return Err(ServiceError::InvalidRequest(format!(
            "timestamp_ns: expected a non-negative stamp, got {}",
            frame.timestamp_ns
        )));
    }
    if frame.data.is_empty() {
        return Err(ServiceError::UndecodableImage("the frame has no bytes".into()));
    }
    let declared = match (frame.width, frame.height) {
        (Some(w), Some(h)) => Some((w, h)),
        (None, None) => None,
        (Some(_), None) | (None, Some(_)) => {
            return Err(ServiceError::InvalidRequest("width and height: give both or neither".into()));
        }
    };
    if let Some(size) = declared
        && size != camera
    {
        return Err(mismatch("the declared frame size", size, camera));
    }
    match (encoded_format(frame.format), frame.format.raw_channels()) {
        (Some(format), _) => {
            let reader = ImageReader::with_format(Cursor::new(&frame.data[..]), format);
            let header = reader.into_dimensions().map_err(|e| {
                ServiceError::UndecodableImage(format!("cannot read the {} header: {e}", frame.format.as_str()))
            })?;
            if header != camera {
                return Err(mismatch(&format!("the {} image", frame.format.as_str()), header, camera));
            }
            // The JPEG decoder fills a truncated scan with grey rather than
            // failing: require the end-of-image marker (trailing padding allowed).
            let end = frame.data.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
            if format == ImageFormat::Jpeg && !frame.data[..end].ends_with(&[0xFF, 0xD9]) {
                return Err(ServiceError::UndecodableImage("the JPEG is truncated (no end-of-image marker)".into()));
            }
        }
        (None, Some(channels)) => {
            if declared.is_none() {
                return Err(ServiceError::InvalidRequest(format!(
                    "width and height are required for raw format `{}`",
                    frame.format.as_str()
                )));
            }
            let expected = camera.0 as usize * camera.1 as usize * channels;
            if frame.data.len() != expected {
                return Err(ServiceError::FrameSizeMismatch(format!(
                    "{} at {}×{} needs {expected} bytes, got {}",
                    frame.format.as_str(),
                    camera.0,
                    camera.1,
                    frame.data.len()
                )));
            }
        }
        (None, None) => {
            return Err(ServiceError::Internal(format!("format {:?} is neither raw nor encoded", frame.format)));
        }
    }
    if let Some(events) = &frame.events {
        if (events.width, events.height) != camera {
            return Err(ServiceError::InvalidEvents(format!(
                "the event frame is {}×{} but the camera's resolution is {}×{}",
                events.width, events.height, camera.0, camera.1
            )));
        }
        let expected = camera.0 as usize * camera.1 as usize;
        if events.counts.len() != expected {
            return Err(ServiceError::InvalidEvents(format!(
                "expected {expected} counts (one i8 per pixel), got {}",
                events.counts.len()
            )));
        }
    }
    Ok(())
}

/// BT.601 luma with integer weights (77, 150, 29) / 256.
fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((77 * u32::from(r) + 150 * u32::from(g) + 29 * u32::from(b) + 128) >> 8) as u8
}

fn from_rgb(timestamp_ns: i64, (width, height): (u32, u32), rgb: Vec<u8>) -> DecodedFrame {
    let gray = rgb.chunks_exact(3).map(|p| luma(p[0], p[1], p[2])).collect();
    DecodedFrame { timestamp_ns, width, height, gray, rgb }
}

fn from_gray(timestamp_ns: i64, (width, height): (u32, u32), gray: Vec<u8>) -> DecodedFrame {
    let rgb = gray.iter().flat_map(|&g| [g, g, g]).collect();
    DecodedFrame { timestamp_ns, width, height, gray, rgb }
}

/// Decodes a prechecked frame at the camera's resolution (blocking work).
pub(crate) fn decode(frame: &FrameInput, camera: (u32, u32)) -> Result<DecodedFrame, ServiceError> {
    let ts = frame.timestamp_ns;
    match frame.format {
        PixelFormat::Rgb8 => Ok(from_rgb(ts, camera, frame.data.to_vec())),
        PixelFormat::Bgr8 => {
            let rgb = frame.data.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
            Ok(from_rgb(ts, camera, rgb))
        }
        PixelFormat::Mono8 => Ok(from_gray(ts, camera, frame.data.to_vec())),
        PixelFormat::Jpeg | PixelFormat::Png => {
            let format = encoded_format(frame.format).unwrap_or(ImageFormat::Jpeg);
            let mut reader = ImageReader::with_format(Cursor::new(&frame.data[..]), format);
            let mut limits = Limits::default();
            limits.max_image_width = Some(camera.0);
            limits.max_image_height = Some(camera.1);
            limits.max_alloc = Some(16 * u64::from(camera.0) * u64::from(camera.1) + (1 << 20));
            reader.limits(limits);
            let image = reader
                .decode()
                .map_err(|e| ServiceError::UndecodableImage(format!("{}: {e}", frame.format.as_str())))?;
            if (image.width(), image.height()) != camera {
                return Err(mismatch("the decoded image", (image.width(), image.height()), camera));
            }
            // `DynamicImage` is non-exhaustive: gray stays gray, all else becomes RGB.
            if let image::DynamicImage::ImageLuma8(gray) = image {
                return Ok(from_gray(ts, camera, gray.into_raw()));
            }
            Ok(from_rgb(ts, camera, image.into_rgb8().into_raw()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(format: PixelFormat, data: Vec<u8>) -> FrameInput {
        FrameInput { timestamp_ns: 1, format, width: Some(4), height: Some(2), data: data.into(), events: None }
    }

    #[test]
    fn raw_formats_check_sizes_and_convert() {
        let bgr = raw(PixelFormat::Bgr8, [10u8, 20, 30].repeat(8));
        precheck(&bgr, (4, 2)).unwrap();
        let frame = decode(&bgr, (4, 2)).unwrap();
        assert_eq!(&frame.rgb[..3], &[30, 20, 10]);
        assert_eq!(frame.gray[0], luma(30, 20, 10));
        let short = raw(PixelFormat::Mono8, vec![0; 7]);
        assert!(matches!(precheck(&short, (4, 2)), Err(ServiceError::FrameSizeMismatch(_))));
        assert!(matches!(precheck(&bgr, (8, 2)), Err(ServiceError::FrameSizeMismatch(_))));
        let no_size = FrameInput { width: None, height: None, ..raw(PixelFormat::Mono8, vec![0; 8]) };
        assert!(matches!(precheck(&no_size, (4, 2)), Err(ServiceError::InvalidRequest(_))));
    }

    #[test]
    fn encoded_images_are_checked_from_their_header() {
        let img = image::GrayImage::from_pixel(4, 2, image::Luma([200]));
        let mut png = Vec::new();
        img.write_to(&mut Cursor::new(&mut png), ImageFormat::Png).unwrap();
        let frame = FrameInput { width: None, height: None, ..raw(PixelFormat::Png, png) };
        precheck(&frame, (4, 2)).unwrap();
        let decoded = decode(&frame, (4, 2)).unwrap();
        assert_eq!((decoded.gray[0], decoded.rgb.len()), (200, 24));
        assert!(matches!(precheck(&frame, (5, 2)), Err(ServiceError::FrameSizeMismatch(_))));
        let garbage = FrameInput { width: None, height: None, ..raw(PixelFormat::Jpeg, vec![1, 2, 3]) };
        assert!(matches!(precheck(&garbage, (4, 2)), Err(ServiceError::UndecodableImage(_))));
    }
}
