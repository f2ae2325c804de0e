//! Pixels out of camera messages: `Image` (rgb8, bgr8, mono8 and the
//! errors for anything else) and `CompressedImage` (PNG, JPEG).

use uavcast_log::{CompressedImage, Header, Image};

fn image(encoding: &str, width: u32, height: u32, step: u32, data: Vec<u8>) -> Image {
    Image {
        header: Header::default(),
        height,
        width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step,
        data,
    }
}

#[test]
fn image_pixels_for_rgb8_bgr8_mono8() {
    // 2x2 bgr8 with 2 bytes of row padding.
    let bgr = image(
        "bgr8",
        2,
        2,
        8,
        vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0],
    );
    let rgb = bgr.to_dynamic_image().unwrap().into_rgb8();
    assert_eq!(rgb.into_raw(), [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
    let mono = image("mono8", 3, 1, 3, vec![10, 20, 30])
        .to_dynamic_image()
        .unwrap();
    assert_eq!(mono.as_luma8().unwrap().as_raw(), &[10, 20, 30]);
    let rgb = image("rgb8", 1, 1, 3, vec![1, 2, 3])
        .to_dynamic_image()
        .unwrap();
    assert_eq!(rgb.as_rgb8().unwrap().as_raw(), &[1, 2, 3]);

    let err = image("bayer_rggb8", 2, 2, 2, vec![0; 4])
        .to_dynamic_image()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "Image: encoding `bayer_rggb8` is not supported (supported: rgb8, bgr8, mono8)"
    );
    let err = image("rgb8", 2, 2, 6, vec![0; 11])
        .to_dynamic_image()
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("data holds 11 bytes, expected step 6 × height 2 = 12"),
        "{err}"
    );
    let err = image("rgb8", 2, 2, 5, vec![0; 12])
        .to_dynamic_image()
        .unwrap_err();
    assert!(
        err.to_string().contains("step 5 is less than width 2"),
        "{err}"
    );
}

#[test]
fn compressed_png_and_jpeg_decode() {
    let source = image::RgbImage::from_fn(16, 8, |x, y| {
        image::Rgb([(x * 16) as u8, (y * 32) as u8, 128])
    });
    for (format, image_format) in [
        ("png", image::ImageFormat::Png),
        ("rgb8; jpeg compressed bgr8", image::ImageFormat::Jpeg),
    ] {
        let mut data = std::io::Cursor::new(Vec::new());
        source.write_to(&mut data, image_format).unwrap();
        let compressed = CompressedImage {
            header: Header::default(),
            format: format.into(),
            data: data.into_inner(),
        };
        let decoded = compressed.to_dynamic_image().unwrap().into_rgb8();
        assert_eq!(decoded.dimensions(), (16, 8));
        if image_format == image::ImageFormat::Png {
            assert_eq!(decoded, source);
        }
    }
    let broken = CompressedImage {
        header: Header::default(),
        format: "jpeg".into(),
        data: vec![0xFF, 0xD8, 0xFF],
    };
    assert!(
        broken
            .to_dynamic_image()
            .unwrap_err()
            .to_string()
            .starts_with("CompressedImage (jpeg): ")
    );
}

#[test]
fn zero_width_images_with_absurd_heights_are_cheap() {
    let start = std::time::Instant::now();
    let empty = image("mono8", 0, u32::MAX, 0, Vec::new())
        .to_dynamic_image()
        .unwrap();
    assert_eq!(empty.width(), 0);
    assert!(
        start.elapsed() < std::time::Duration::from_millis(500),
        "{:?}",
        start.elapsed()
    );
}
