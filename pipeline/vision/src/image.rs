//! Borrowed 8-bit grayscale images ([`GrayView`]) and pixel rectangles ([`Rect`]).
//!
//! A `GrayView` is validated once, when it is made, so the kernels of this
//! crate can index it without further checks failing; cropping is free (it
//! narrows the view over the same buffer).

use std::fmt;

use crate::error::VisionError;

/// An axis-aligned pixel rectangle: columns `x..x + width`, rows `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Rect {
    /// First column.
    pub x: usize,
    /// First row.
    pub y: usize,
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
}

impl Rect {
    /// A rectangle from its top-left corner and size.
    pub const fn new(x: usize, y: usize, width: usize, height: usize) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }

    /// One past the last column (saturating).
    pub const fn right(&self) -> usize {
        self.x.saturating_add(self.width)
    }

    /// One past the last row (saturating).
    pub const fn bottom(&self) -> usize {
        self.y.saturating_add(self.height)
    }

    /// Number of pixels (saturating).
    pub const fn area(&self) -> usize {
        self.width.saturating_mul(self.height)
    }

    /// True when the rectangle holds no pixel.
    pub const fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// True when pixel `(x, y)` lies inside.
    pub const fn contains(&self, x: usize, y: usize) -> bool {
        x >= self.x && x < self.right() && y >= self.y && y < self.bottom()
    }

    /// True when the whole rectangle lies inside a `width`x`height` image
    /// and is not empty.
    pub const fn fits_in(&self, width: usize, height: usize) -> bool {
        !self.is_empty()
            && self.x.checked_add(self.width).is_some()
            && self.y.checked_add(self.height).is_some()
            && self.right() <= width
            && self.bottom() <= height
    }

    /// The overlap of two rectangles, `None` when they do not overlap.
    pub fn intersection(&self, other: &Rect) -> Option<Rect> {
        let x0 = self.x.max(other.x);
        let y0 = self.y.max(other.y);
        let x1 = self.right().min(other.right());
        let y1 = self.bottom().min(other.bottom());
        (x1 > x0 && y1 > y0).then(|| Rect::new(x0, y0, x1 - x0, y1 - y0))
    }

    /// The rectangle grown by `margin` pixels on every side and clipped to a
    /// `width`x`height` image; `None` when nothing of it is left inside.
    pub fn expanded(&self, margin: usize, width: usize, height: usize) -> Option<Rect> {
        let x0 = self.x.saturating_sub(margin);
        let y0 = self.y.saturating_sub(margin);
        let x1 = self.right().saturating_add(margin).min(width);
        let y1 = self.bottom().saturating_add(margin).min(height);
        (x1 > x0 && y1 > y0).then(|| Rect::new(x0, y0, x1 - x0, y1 - y0))
    }

    /// A `window_width`x`window_height` window centred as closely as possible
    /// on the point `(cx, cy)` and shifted to lie inside a `width`x`height`
    /// image (shrunk when the image is smaller than the window). `None` when
    /// the image or the window is empty or the centre is not finite.
    ///
    /// This is the helper for placing a detection or ORB crop around a
    /// predicted track or an event blob.
    pub fn centered_window(
        cx: f32,
        cy: f32,
        window_width: usize,
        window_height: usize,
        width: usize,
        height: usize,
    ) -> Option<Rect> {
        if !cx.is_finite() || !cy.is_finite() || width == 0 || height == 0 {
            return None;
        }
        let w = window_width.min(width);
        let h = window_height.min(height);
        if w == 0 || h == 0 {
            return None;
        }
        let place = |c: f32, size: usize, limit: usize| -> usize {
            let start = (c - size as f32 / 2.0).round();
            let max_start = (limit - size) as f32;
            start.clamp(0.0, max_start) as usize
        };
        Some(Rect::new(place(cx, w, width), place(cy, h, height), w, h))
    }
}

impl fmt::Display for Rect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "[x {}..{}, y {}..{}]",
            self.x,
            self.right(),
            self.y,
            self.bottom()
        )
    }
}

/// A borrowed, validated 8-bit grayscale image with an arbitrary row stride.
///
/// Pixel `(x, y)` is `data[y * stride + x]`. Construction checks that the
/// buffer holds every row, so no accessor of the crate can read past it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GrayView<'a> {
    width: usize,
    height: usize,
    stride: usize,
    data: &'a [u8],
}

impl<'a> GrayView<'a> {
    /// A view of `height` rows of `width` pixels, each row starting `stride`
    /// bytes after the previous one.
    pub fn new(
        width: usize,
        height: usize,
        stride: usize,
        data: &'a [u8],
    ) -> Result<Self, VisionError> {
        if width == 0 || height == 0 {
            return Err(VisionError::EmptyImage { width, height });
        }
        if stride < width {
            return Err(VisionError::StrideTooSmall { stride, width });
        }
        let required = (height - 1)
            .checked_mul(stride)
            .and_then(|n| n.checked_add(width))
            .ok_or(VisionError::ImageTooLarge { width, height })?;
        if data.len() < required {
            return Err(VisionError::BufferTooSmall {
                required,
                actual: data.len(),
                width,
                height,
                stride,
            });
        }
        Ok(Self {
            width,
            height,
            stride,
            data,
        })
    }

    /// A view of a tightly packed buffer (`stride == width`).
    pub fn from_packed(width: usize, height: usize, data: &'a [u8]) -> Result<Self, VisionError> {
        Self::new(width, height, width, data)
    }

    /// Width in pixels.
    pub const fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub const fn height(&self) -> usize {
        self.height
    }

    /// Bytes between the starts of consecutive rows.
    pub const fn stride(&self) -> usize {
        self.stride
    }

    /// The underlying buffer, starting at pixel `(0, 0)`.
    pub const fn data(&self) -> &'a [u8] {
        self.data
    }

    /// The image's own rectangle, `[0, width) x [0, height)`.
    pub const fn rect(&self) -> Rect {
        Rect::new(0, 0, self.width, self.height)
    }

    /// Row `y` (exactly `width` pixels), `None` when `y` is out of range.
    pub fn row(&self, y: usize) -> Option<&'a [u8]> {
        (y < self.height).then(|| self.row_unchecked(y))
    }

    /// Pixel `(x, y)`, `None` when out of range.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        (x < self.width && y < self.height).then(|| self.data[y * self.stride + x])
    }

    /// A view of the pixels inside `roi` (no copy). Fails when `roi` is empty
    /// or reaches outside the image.
    pub fn crop(&self, roi: Rect) -> Result<GrayView<'a>, VisionError> {
        if !roi.fits_in(self.width, self.height) {
            return Err(VisionError::RoiOutOfBounds {
                roi,
                width: self.width,
                height: self.height,
            });
        }
        let start = roi.y * self.stride + roi.x;
        Ok(GrayView {
            width: roi.width,
            height: roi.height,
            stride: self.stride,
            data: &self.data[start..],
        })
    }

    /// The pixels as a tightly packed `width * height` vector.
    pub fn to_packed(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.width * self.height);
        for y in 0..self.height {
            out.extend_from_slice(self.row_unchecked(y));
        }
        out
    }

    /// A packed view of a buffer this crate sized itself (`data.len() >=
    /// width * height`, both sides non-zero). Accessors still slice with
    /// bounds checks, so a broken invariant cannot read out of bounds.
    pub(crate) fn from_trusted_packed(width: usize, height: usize, data: &'a [u8]) -> Self {
        debug_assert!(width > 0 && height > 0 && data.len() >= width * height);
        GrayView {
            width,
            height,
            stride: width,
            data,
        }
    }

    /// Row `y`; callers guarantee `y < height` (validated geometry makes the
    /// slice in range).
    pub(crate) fn row_unchecked(&self, y: usize) -> &'a [u8] {
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }
}

impl<'a> From<&'a image::GrayImage> for GrayView<'a> {
    /// A view of an `image` crate buffer. An empty `GrayImage` gives a view
    /// whose use fails with [`VisionError::EmptyImage`]: prefer
    /// [`GrayView::try_from_image`] when the image may be empty.
    fn from(img: &'a image::GrayImage) -> Self {
        let width = img.width() as usize;
        let height = img.height() as usize;
        GrayView {
            width,
            height,
            stride: width,
            data: img.as_raw(),
        }
    }
}

impl<'a> GrayView<'a> {
    /// A view of an `image` crate buffer, failing on an empty image.
    pub fn try_from_image(img: &'a image::GrayImage) -> Result<Self, VisionError> {
        Self::from_packed(img.width() as usize, img.height() as usize, img.as_raw())
    }

    /// Re-checks the geometry; used by entry points so that a view built
    /// through `From<&GrayImage>` from an empty image is rejected.
    pub(crate) fn validate(&self) -> Result<(), VisionError> {
        Self::new(self.width, self.height, self.stride, self.data).map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_geometry() {
        let buf = [0u8; 12];
        assert!(matches!(
            GrayView::new(0, 3, 4, &buf),
            Err(VisionError::EmptyImage { .. })
        ));
        assert!(matches!(
            GrayView::new(5, 2, 4, &buf),
            Err(VisionError::StrideTooSmall { .. })
        ));
        assert!(matches!(
            GrayView::new(4, 4, 4, &buf),
            Err(VisionError::BufferTooSmall { required: 16, .. })
        ));
        assert!(matches!(
            GrayView::new(2, usize::MAX, usize::MAX, &buf),
            Err(VisionError::ImageTooLarge { .. })
        ));
        // The last row may be shorter than the stride.
        let buf13 = [0u8; 13];
        assert!(GrayView::new(3, 3, 5, &buf13).is_ok());
    }

    #[test]
    fn crop_reads_the_right_pixels_and_rejects_outside_regions() {
        let buf: Vec<u8> = (0..30).collect();
        let img = GrayView::new(5, 5, 6, &buf).unwrap();
        let c = img.crop(Rect::new(1, 2, 3, 2)).unwrap();
        assert_eq!(c.to_packed(), vec![13, 14, 15, 19, 20, 21]);
        assert_eq!(c.get(2, 1), Some(21));
        assert_eq!(c.get(3, 0), None);
        for bad in [
            Rect::new(3, 0, 3, 1),
            Rect::new(0, 4, 1, 2),
            Rect::new(0, 0, 0, 1),
            Rect::new(usize::MAX, 0, 2, 1),
        ] {
            assert!(matches!(
                img.crop(bad),
                Err(VisionError::RoiOutOfBounds { .. })
            ));
        }
    }

    #[test]
    fn empty_gray_image_is_caught() {
        let empty = image::GrayImage::new(0, 0);
        assert!(GrayView::try_from_image(&empty).is_err());
        assert!(GrayView::from(&empty).validate().is_err());
        let img = image::GrayImage::from_pixel(4, 3, image::Luma([9]));
        let v = GrayView::from(&img);
        assert_eq!((v.width(), v.height(), v.get(3, 2)), (4, 3, Some(9)));
    }

    #[test]
    fn centered_window_stays_inside() {
        let r = Rect::centered_window(5.0, 5.0, 64, 32, 100, 50).unwrap();
        assert_eq!(r, Rect::new(0, 0, 64, 32));
        let r = Rect::centered_window(99.0, 49.0, 64, 32, 100, 50).unwrap();
        assert_eq!(r, Rect::new(36, 18, 64, 32));
        let r = Rect::centered_window(50.0, 25.0, 200, 10, 100, 50).unwrap();
        assert_eq!(r, Rect::new(0, 20, 100, 10));
        assert!(Rect::centered_window(f32::NAN, 1.0, 4, 4, 10, 10).is_none());
        assert!(r.fits_in(100, 50));
    }

    #[test]
    fn rect_algebra() {
        let a = Rect::new(2, 2, 4, 4);
        assert_eq!(
            a.intersection(&Rect::new(4, 0, 10, 3)),
            Some(Rect::new(4, 2, 2, 1))
        );
        assert_eq!(a.intersection(&Rect::new(6, 0, 1, 10)), None);
        assert_eq!(a.expanded(3, 7, 100), Some(Rect::new(0, 0, 7, 9)));
        assert!(a.contains(5, 5) && !a.contains(6, 5));
    }
}
