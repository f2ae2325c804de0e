//! **Test double** for the estimator seam: [`BrightestBlobEstimator`] and
//! its factory and loader. It is *not* a drone estimator and is never the
//! service's default (the default loader is
//! [`NoModelLoader`](crate::estimator::NoModelLoader), which serves nothing).
//! It exists so the end-to-end tests, the load generator and the fuzzing
//! server exercise the whole service with an honest, simple, fast
//! computation whose answer is known:
//!
//! it finds the brightest pixel of the gray image; if it stands out from the
//! frame's mean by at least [`BrightestBlobEstimator::MIN_CONTRAST`] grey
//! levels, it reports the box of the pixels brighter than halfway between
//! the mean and the maximum within 32 px of it (centre = intensity-weighted
//! centroid, score = contrast / 255), and `detected = true`; otherwise
//! `detected = false`. It never reports a 3-D position, a velocity or a
//! forecast.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use crate::estimator::{
    CameraRecord, DecodedFrame, EstimateOut, EstimatorError, EstimatorFactory, EventFrameInput, FrameEstimator,
    ModelLoadError, ModelLoader, PixelBox,
};

/// Test double: reports the brightest blob's pixel box. See the module docs.
#[derive(Debug, Clone)]
pub struct BrightestBlobEstimator {
    delay: Duration,
}

impl BrightestBlobEstimator {
    /// Grey levels the maximum must exceed the mean by to count as a blob.
    pub const MIN_CONTRAST: f64 = 40.0;
    const WINDOW_PX: i64 = 32;

    /// The blob of one gray image (`width * height` bytes).
    pub fn find(gray: &[u8], width: u32, height: u32) -> Option<PixelBox> {
        let (w, h) = (i64::from(width), i64::from(height));
        if gray.is_empty() || gray.len() as i64 != w * h {
            return None;
        }
        let (mut best, mut best_i) = (0u8, 0usize);
        let mut sum = 0u64;
        for (i, &g) in gray.iter().enumerate() {
            sum += u64::from(g);
            if g > best {
                (best, best_i) = (g, i);
            }
        }
        let mean = sum as f64 / gray.len() as f64;
        let contrast = f64::from(best) - mean;
        if contrast < Self::MIN_CONTRAST {
            return None;
        }
        let threshold = mean + contrast / 2.0;
        let (bx, by) = (best_i as i64 % w, best_i as i64 / w);
        let (mut x0, mut y0, mut x1, mut y1) = (bx, by, bx, by);
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for y in (by - Self::WINDOW_PX).max(0)..=(by + Self::WINDOW_PX).min(h - 1) {
            for x in (bx - Self::WINDOW_PX).max(0)..=(bx + Self::WINDOW_PX).min(w - 1) {
                let g = f64::from(gray[(y * w + x) as usize]);
                if g >= threshold {
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                    let wgt = g - mean;
                    (sw, sx, sy) = (sw + wgt, sx + wgt * x as f64, sy + wgt * y as f64);
                }
            }
        }
        Some(PixelBox {
            cx: sx / sw,
            cy: sy / sw,
            w: (x1 - x0 + 1) as f64,
            h: (y1 - y0 + 1) as f64,
            score: (contrast / 255.0).clamp(0.0, 1.0),
        })
    }
}

impl FrameEstimator for BrightestBlobEstimator {
    fn estimate(&mut self, frame: &DecodedFrame, _events: Option<&EventFrameInput>) -> Result<EstimateOut, EstimatorError> {
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
        let pixel_box = Self::find(&frame.gray, frame.width, frame.height);
        Ok(EstimateOut { detected: pixel_box.is_some(), pixel_box, ..EstimateOut::default() })
    }
}

/// Test double factory: makes [`BrightestBlobEstimator`]s, reporting a
/// chosen version string.
#[derive(Debug, Clone)]
pub struct BrightestBlobFactory {
    version: String,
    delay: Duration,
}

impl BrightestBlobFactory {
    pub fn new(version: impl Into<String>) -> Self {
        Self { version: version.into(), delay: Duration::ZERO }
    }

    /// Sleeps this long per frame (to test overload and shutdown).
    pub fn with_delay(mut self, delay: Duration) -> Self {
        self.delay = delay;
        self
    }
}

impl EstimatorFactory for BrightestBlobFactory {
    fn model_version(&self) -> String {
        self.version.clone()
    }
    fn new_stream(&self, _camera: &CameraRecord) -> Result<Box<dyn FrameEstimator>, EstimatorError> {
        Ok(Box::new(BrightestBlobEstimator { delay: self.delay }))
    }
}

/// Test double loader: any existing directory "loads" as a
/// [`BrightestBlobFactory`] whose version is the directory's name. Nothing
/// in the directory is read.
#[derive(Debug, Clone, Default)]
pub struct BrightestBlobLoader {
    delay: Duration,
}

impl BrightestBlobLoader {
    pub fn with_delay(delay: Duration) -> Self {
        Self { delay }
    }
}

impl ModelLoader for BrightestBlobLoader {
    fn load(&self, model_dir: &Path) -> Result<Arc<dyn EstimatorFactory>, ModelLoadError> {
        if !model_dir.is_dir() {
            return Err(ModelLoadError::Missing { path: model_dir.to_path_buf() });
        }
        let version = model_dir.file_name().map(|n| n.to_string_lossy().into_owned()).ok_or_else(|| {
            ModelLoadError::Invalid { path: model_dir.to_path_buf(), problem: "the directory has no name".into() }
        })?;
        Ok(Arc::new(BrightestBlobFactory::new(version).with_delay(self.delay)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_bright_square_and_nothing_in_a_flat_frame() {
        let (w, h) = (64u32, 48u32);
        let mut gray = vec![20u8; (w * h) as usize];
        for y in 10..14 {
            for x in 30..36 {
                gray[(y * w + x) as usize] = 250;
            }
        }
        let b = BrightestBlobEstimator::find(&gray, w, h).unwrap();
        assert_eq!((b.w, b.h), (6.0, 4.0));
        assert!((b.cx - 32.5).abs() < 1e-9 && (b.cy - 11.5).abs() < 1e-9, "{b:?}");
        assert!(BrightestBlobEstimator::find(&vec![20u8; (w * h) as usize], w, h).is_none());
    }
}
