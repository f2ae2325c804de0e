//! [`EventFrame`]: events accumulated over one frame interval, as a signed
//! count per pixel, from the simulator or from a real event camera.

use crate::error::VisionError;
use crate::image::Rect;

/// Polarity of one event: brightening (ON) or darkening (OFF).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Polarity {
    /// Log intensity rose by a threshold.
    Positive,
    /// Log intensity fell by a threshold.
    Negative,
}

/// One event of a real event camera (its time stamp is the caller's concern:
/// pass the events of one frame interval).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Event {
    /// Column on the sensor.
    pub x: u32,
    /// Row on the sensor.
    pub y: u32,
    /// Brightening or darkening.
    pub polarity: Polarity,
}

/// Per-pixel signed event counts over one interval: `+n` for `n` ON events,
/// `-n` for `n` OFF events (saturating at ±127).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EventFrame {
    width: usize,
    height: usize,
    counts: Vec<i8>,
}

impl EventFrame {
    /// A frame without events.
    pub fn empty(width: usize, height: usize) -> Result<Self, VisionError> {
        let n = pixel_count(width, height)?;
        Ok(Self {
            width,
            height,
            counts: vec![0; n],
        })
    }

    /// A frame from a row-major buffer of `width * height` signed counts
    /// (for instance a real camera's events already binned per pixel).
    pub fn from_counts(width: usize, height: usize, counts: Vec<i8>) -> Result<Self, VisionError> {
        let expected = pixel_count(width, height)?;
        if counts.len() != expected {
            return Err(VisionError::EventBufferLength {
                expected,
                actual: counts.len(),
                width,
                height,
            });
        }
        Ok(Self {
            width,
            height,
            counts,
        })
    }

    /// A frame binned from a real camera's events (counts saturate at ±127;
    /// an ON and an OFF event at one pixel cancel). Fails on the first event
    /// outside the sensor.
    pub fn from_events<I>(width: usize, height: usize, events: I) -> Result<Self, VisionError>
    where
        I: IntoIterator<Item = Event>,
    {
        let mut frame = Self::empty(width, height)?;
        for e in events {
            let (x, y) = (e.x as usize, e.y as usize);
            if x >= width || y >= height {
                return Err(VisionError::EventOutOfBounds {
                    x: e.x,
                    y: e.y,
                    width,
                    height,
                });
            }
            let c = &mut frame.counts[y * width + x];
            *c = match e.polarity {
                Polarity::Positive => c.saturating_add(1),
                Polarity::Negative => c.saturating_sub(1).max(-127),
            };
        }
        Ok(frame)
    }

    /// Makes this an empty `width`x`height` frame, reusing the buffer.
    pub(crate) fn reset(&mut self, width: usize, height: usize) -> Result<(), VisionError> {
        let n = pixel_count(width, height)?;
        self.counts.clear();
        self.counts.resize(n, 0);
        (self.width, self.height) = (width, height);
        Ok(())
    }

    /// Gives this frame the size `width`x`height` and returns its counts for
    /// the caller to overwrite entirely (their values are left as they were).
    pub(crate) fn resize_for_overwrite(
        &mut self,
        width: usize,
        height: usize,
    ) -> Result<&mut [i8], VisionError> {
        let n = pixel_count(width, height)?;
        self.counts.resize(n, 0);
        (self.width, self.height) = (width, height);
        Ok(&mut self.counts)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The row-major counts.
    pub fn counts(&self) -> &[i8] {
        &self.counts
    }

    /// The frame's buffer, for callers that build model inputs from it.
    pub fn into_counts(self) -> Vec<i8> {
        self.counts
    }

    /// Count at `(x, y)`, `None` outside the frame.
    pub fn get(&self, x: usize, y: usize) -> Option<i8> {
        (x < self.width && y < self.height).then(|| self.counts[y * self.width + x])
    }

    /// Row `y` of counts (`width` entries); callers keep `y < height`.
    pub(crate) fn row(&self, y: usize) -> &[i8] {
        &self.counts[y * self.width..(y + 1) * self.width]
    }

    /// Number of pixels with at least one event.
    pub fn active_pixels(&self) -> usize {
        self.counts.iter().filter(|&&c| c != 0).count()
    }

    /// Number of events, both polarities.
    pub fn total_events(&self) -> u64 {
        self.counts
            .iter()
            .map(|&c| u64::from(c.unsigned_abs()))
            .sum()
    }

    /// Number of ON events.
    pub fn positive_events(&self) -> u64 {
        self.counts
            .iter()
            .filter(|&&c| c > 0)
            .map(|&c| c as u64)
            .sum()
    }

    /// Number of OFF events.
    pub fn negative_events(&self) -> u64 {
        self.counts
            .iter()
            .filter(|&&c| c < 0)
            .map(|&c| u64::from(c.unsigned_abs()))
            .sum()
    }

    /// The smallest rectangle holding every event, `None` without events.
    pub fn bounding_box(&self) -> Option<Rect> {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for y in 0..self.height {
            let row = self.row(y);
            let Some(first) = row.iter().position(|&c| c != 0) else {
                continue;
            };
            let last = row.iter().rposition(|&c| c != 0).unwrap_or(first);
            x0 = x0.min(first);
            x1 = x1.max(last + 1);
            y0 = y0.min(y);
            y1 = y + 1;
        }
        (x0 != usize::MAX).then(|| Rect::new(x0, y0, x1 - x0, y1 - y0))
    }

    /// The events inside `roi` as a frame of their own.
    pub fn crop(&self, roi: Rect) -> Result<EventFrame, VisionError> {
        if !roi.fits_in(self.width, self.height) {
            return Err(VisionError::RoiOutOfBounds {
                roi,
                width: self.width,
                height: self.height,
            });
        }
        let mut counts = Vec::with_capacity(roi.area());
        for y in roi.y..roi.bottom() {
            counts.extend_from_slice(&self.row(y)[roi.x..roi.right()]);
        }
        Self::from_counts(roi.width, roi.height, counts)
    }
}

fn pixel_count(width: usize, height: usize) -> Result<usize, VisionError> {
    if width == 0 || height == 0 {
        return Err(VisionError::EmptyImage { width, height });
    }
    width
        .checked_mul(height)
        .ok_or(VisionError::ImageTooLarge { width, height })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_are_validated() {
        assert!(matches!(
            EventFrame::from_counts(3, 2, vec![0; 5]),
            Err(VisionError::EventBufferLength {
                expected: 6,
                actual: 5,
                ..
            })
        ));
        assert!(matches!(
            EventFrame::from_counts(0, 2, vec![]),
            Err(VisionError::EmptyImage { .. })
        ));
        assert!(matches!(
            EventFrame::empty(usize::MAX, 2),
            Err(VisionError::ImageTooLarge { .. })
        ));
        let e = Event {
            x: 3,
            y: 0,
            polarity: Polarity::Positive,
        };
        assert!(matches!(
            EventFrame::from_events(3, 2, [e]),
            Err(VisionError::EventOutOfBounds { x: 3, .. })
        ));
    }

    #[test]
    fn binning_real_events_counts_and_saturates() {
        let on = |x, y| Event {
            x,
            y,
            polarity: Polarity::Positive,
        };
        let off = |x, y| Event {
            x,
            y,
            polarity: Polarity::Negative,
        };
        let mut events = vec![on(1, 1), on(1, 1), off(2, 0), off(1, 1)];
        events.extend(std::iter::repeat_n(on(0, 0), 300));
        let f = EventFrame::from_events(3, 2, events).unwrap();
        assert_eq!(f.counts(), &[127, 0, -1, 0, 1, 0]);
        assert_eq!(f.total_events(), 129);
        assert_eq!((f.positive_events(), f.negative_events()), (128, 1));
        assert_eq!(f.bounding_box(), Some(Rect::new(0, 0, 3, 2)));
        assert_eq!(f.crop(Rect::new(1, 1, 2, 1)).unwrap().counts(), &[1, 0]);
        assert!(f.crop(Rect::new(1, 1, 3, 1)).is_err());
        assert_eq!(EventFrame::empty(4, 4).unwrap().bounding_box(), None);
    }
}
