//! Pixels out of camera messages: [`Image`] (`rgb8`, `bgr8`, `mono8`) and
//! [`CompressedImage`] (JPEG, PNG) to [`image::DynamicImage`].
//!
//! Callers that need a faster JPEG decoder can take `CompressedImage::data`
//! directly; these helpers are the checked, dependency-light default.

use image::{DynamicImage, GrayImage, ImageFormat, RgbImage};

use crate::error::LogError;
use crate::msg::{CompressedImage, Image};

impl Image {
    /// The pixels as an `image` buffer: `rgb8` and `bgr8` become RGB8,
    /// `mono8` becomes Luma8. Other encodings, a `step` shorter than a row,
    /// or `data` shorter than `step * height` are errors.
    pub fn to_dynamic_image(&self) -> Result<DynamicImage, LogError> {
        let channels: u64 = match self.encoding.as_str() {
            "rgb8" | "bgr8" => 3,
            "mono8" | "8UC1" => 1,
            other => {
                return Err(unsupported(format!(
                    "encoding `{other}` is not supported (supported: rgb8, bgr8, mono8)"
                )));
            }
        };
        let row = u64::from(self.width) * channels;
        if u64::from(self.step) < row {
            return Err(unsupported(format!(
                "step {} is less than width {} × {channels} bytes",
                self.step, self.width
            )));
        }
        let needed = u64::from(self.step) * u64::from(self.height);
        if (self.data.len() as u64) < needed {
            return Err(unsupported(format!(
                "data holds {} bytes, expected step {} × height {} = {needed}",
                self.data.len(),
                self.step,
                self.height
            )));
        }
        let row = row as usize;
        let mut packed = Vec::with_capacity(row.saturating_mul(self.height as usize));
        // Zero-width images have no rows to copy (and `height` may be huge).
        let rows = if row == 0 { 0 } else { self.height as usize };
        for r in 0..rows {
            let start = r * self.step as usize;
            let line = self
                .data
                .get(start..start + row)
                .ok_or_else(|| unsupported(format!("row {r} lies outside the data")))?;
            if self.encoding == "bgr8" {
                for bgr in line.chunks_exact(3) {
                    if let [b, g, r] = bgr {
                        packed.extend_from_slice(&[*r, *g, *b]);
                    }
                }
            } else {
                packed.extend_from_slice(line);
            }
        }
        let too_small = || unsupported("pixel buffer does not match width × height".to_owned());
        if channels == 3 {
            RgbImage::from_raw(self.width, self.height, packed)
                .map(DynamicImage::ImageRgb8)
                .ok_or_else(too_small)
        } else {
            GrayImage::from_raw(self.width, self.height, packed)
                .map(DynamicImage::ImageLuma8)
                .ok_or_else(too_small)
        }
    }
}

fn unsupported(problem: String) -> LogError {
    LogError::Unsupported {
        message: "Image",
        problem,
    }
}

impl CompressedImage {
    /// Decodes the JPEG or PNG bytes. The format is taken from the `format`
    /// field when it names one, else guessed from the data's magic bytes.
    pub fn to_dynamic_image(&self) -> Result<DynamicImage, LogError> {
        let lower = self.format.to_ascii_lowercase();
        let format = if lower.contains("jpeg") || lower.contains("jpg") {
            Some(ImageFormat::Jpeg)
        } else if lower.contains("png") {
            Some(ImageFormat::Png)
        } else {
            None
        };
        let result = match format {
            Some(format) => image::load_from_memory_with_format(&self.data, format),
            None => image::load_from_memory(&self.data),
        };
        result.map_err(|source| LogError::ImageDecode {
            format: self.format.clone(),
            source,
        })
    }
}
