//! Camera frames: decoded pixels ([`Frame`], borrowed as [`FrameRef`]),
//! decoding from ROS image messages, a stamp-ordered camera stream over a
//! log with a time range, and full-resolution crops for the model.

use std::io::Read;

use uavcast_log::{DEFAULT_REORDER_DEPTH, LogReader, RosMessage, StampOrdered};
use uavcast_vision::{GrayView, Rect};

use crate::error::{EstimatorError, Result};

/// One decoded camera frame at full resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// The camera's stamp of the frame, ns.
    pub timestamp_ns: i64,
    pub width: usize,
    pub height: usize,
    /// 8-bit luma (BT.601), `width · height` bytes, row-major.
    pub gray: Vec<u8>,
    /// 8-bit RGB, `3 · width · height` bytes, row-major.
    pub rgb: Vec<u8>,
}

/// A borrowed frame (what the online estimator consumes, so a service can
/// hand its own buffers without copying).
#[derive(Clone, Copy, Debug)]
pub struct FrameRef<'a> {
    pub timestamp_ns: i64,
    pub width: usize,
    pub height: usize,
    pub gray: &'a [u8],
    pub rgb: &'a [u8],
}

impl<'a> FrameRef<'a> {
    /// Checks the buffer lengths against the size.
    pub fn new(timestamp_ns: i64, width: usize, height: usize, gray: &'a [u8], rgb: &'a [u8]) -> Result<Self> {
        let n = width.checked_mul(height).filter(|&n| n > 0).ok_or_else(|| {
            EstimatorError::Frame(format!("frame size {width}×{height} is empty or too large"))
        })?;
        if gray.len() != n || rgb.len() != 3 * n {
            return Err(EstimatorError::Frame(format!(
                "{width}×{height} frame needs {n} gray and {} RGB bytes, got {} and {}",
                3 * n,
                gray.len(),
                rgb.len()
            )));
        }
        Ok(Self { timestamp_ns, width, height, gray, rgb })
    }

    /// The luma plane as the vision crate's view.
    pub fn gray_view(&self) -> Result<GrayView<'a>> {
        Ok(GrayView::from_packed(self.width, self.height, self.gray)?)
    }

    /// Interleaved RGB of `r` (which must lie inside the frame), row-major.
    pub fn rgb_crop(&self, r: Rect) -> Vec<u8> {
        let mut out = Vec::with_capacity(3 * r.width * r.height);
        for y in r.y..r.y + r.height {
            let row = 3 * (y * self.width + r.x);
            out.extend_from_slice(&self.rgb[row..row + 3 * r.width]);
        }
        out
    }
}

impl Frame {
    /// A frame from interleaved RGB; the luma is computed with BT.601 weights.
    pub fn from_rgb(timestamp_ns: i64, width: usize, height: usize, rgb: Vec<u8>) -> Result<Self> {
        // Whole pixels as arrays: no bounds check per channel, so it vectorises.
        let gray = rgb
            .as_chunks::<3>()
            .0
            .iter()
            .map(|&[r, g, b]| ((77 * u32::from(r) + 150 * u32::from(g) + 29 * u32::from(b) + 128) >> 8) as u8)
            .collect();
        let f = Self { timestamp_ns, width, height, gray, rgb };
        f.as_ref()?;
        Ok(f)
    }

    /// Decodes a `CompressedImage` or `Image`; `Ok(None)` for other messages.
    pub fn from_message(message: &RosMessage) -> Result<Option<Self>> {
        let (stamp, decoded) = if let RosMessage::CompressedImage(m) = message {
            (m.header.stamp_ns, m.to_dynamic_image())
        } else if let RosMessage::Image(m) = message {
            (m.header.stamp_ns, m.to_dynamic_image())
        } else {
            return Ok(None);
        };
        let image = decoded.map_err(|e| EstimatorError::Image { timestamp_ns: stamp, problem: e.to_string() })?;
        let (w, h) = (image.width() as usize, image.height() as usize);
        let frame = if let image::DynamicImage::ImageLuma8(g) = image {
            let gray = g.into_raw();
            let rgb = gray.iter().flat_map(|&v| [v, v, v]).collect();
            Self { timestamp_ns: stamp, width: w, height: h, gray, rgb }
        } else {
            Self::from_rgb(stamp, w, h, image.into_rgb8().into_raw())?
        };
        Ok(Some(frame))
    }

    /// Borrows the frame.
    pub fn as_ref(&self) -> Result<FrameRef<'_>> {
        FrameRef::new(self.timestamp_ns, self.width, self.height, &self.gray, &self.rgb)
    }
}

/// Signed event counts of `r` inside a `width`-wide event frame, row-major.
pub fn event_crop(counts: &[i8], width: usize, r: Rect) -> Vec<i8> {
    let mut out = Vec::with_capacity(r.width * r.height);
    for y in r.y..r.y + r.height {
        let row = y * width + r.x;
        out.extend_from_slice(&counts[row..row + r.width]);
    }
    out
}

/// The `side × side` window whose centre is nearest `(cx, cy)` inside the
/// frame; `None` when the frame is smaller than the window.
pub fn window(cx: f64, cy: f64, side: usize, width: usize, height: usize) -> Option<Rect> {
    if side > width || side > height {
        return None;
    }
    Rect::centered_window(cx as f32, cy as f32, side, side, width, height)
}

/// Decoded camera frames of a log in stamp order, restricted to
/// `from_ns <= stamp < until_ns`. Frames that fail to decode are yielded as
/// [`EstimatorError::Image`] (callers skip and count them); undecodable or
/// late messages are skipped; a damaged log ends the stream with its error.
pub struct CameraStream<R: Read> {
    inner: StampOrdered<LogReader<R>>,
    from_ns: i64,
    until_ns: i64,
}

impl<R: Read> CameraStream<R> {
    /// Streams `topic` of the log in `reader`.
    pub fn new(reader: R, topic: &str, from_ns: Option<i64>, until_ns: Option<i64>) -> Self {
        Self {
            inner: LogReader::new(reader).with_topics([topic.to_string()]).stamp_ordered(DEFAULT_REORDER_DEPTH),
            from_ns: from_ns.unwrap_or(i64::MIN),
            until_ns: until_ns.unwrap_or(i64::MAX),
        }
    }
}

impl<R: Read> Iterator for CameraStream<R> {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let m = match self.inner.next()? {
                Ok(m) => m,
                // One bad or late message is skipped; damage ends the stream.
                Err(e) if !e.is_fatal() => continue,
                Err(e) => return Some(Err(e.into())),
            };
            let stamp = m.message.stamp_ns();
            if stamp < self.from_ns {
                continue;
            }
            if stamp >= self.until_ns {
                // Stamp order per topic: nothing later can be in range.
                return None;
            }
            match Frame::from_message(&m.message) {
                Ok(Some(f)) => return Some(Ok(f)),
                Ok(None) => continue,
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crops_and_windows_stay_inside_the_frame() {
        let rgb: Vec<u8> = (0..3 * 8 * 6).map(|i| i as u8).collect();
        let f = Frame::from_rgb(1, 8, 6, rgb).unwrap();
        let r = window(7.5, 0.0, 4, 8, 6).unwrap();
        assert_eq!((r.x, r.y, r.width, r.height), (4, 0, 4, 4));
        let c = f.as_ref().unwrap().rgb_crop(r);
        assert_eq!(c.len(), 48);
        assert_eq!(&c[..3], &f.rgb[3 * 4..3 * 4 + 3]);
        assert!(window(1.0, 1.0, 7, 8, 6).is_none());
        let counts: Vec<i8> = (0..48).map(|i| (i % 5) as i8).collect();
        assert_eq!(event_crop(&counts, 8, r)[4], counts[8 + 4]);
        assert!(FrameRef::new(0, 8, 6, &f.gray[1..], &f.rgb).is_err());
    }
}
