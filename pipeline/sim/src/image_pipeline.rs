//! From radiance to JPEG bytes: exposure, sensor noise, the ISP's noise
//! reduction, gamma and compression.
//!
//! * Exposure: signal = (scene radiance · vignetting + lens glare) · k,
//!   with k = 1 by day (3 ms) and 176 at night (33 ms, ×16 analog gain).
//! * Noise, per pixel and channel: shot noise (Poisson, as a Gaussian of
//!   variance signal · gain / full-well) plus read noise (1.5 e⁻), full
//!   well 6000 e⁻ at unity gain (a small-pixel CMOS sensor).
//! * The ISP's noise reduction is modelled as edge- and motion-preserving:
//!   it acts on the noise, not on the signal. Spatially the noise field is
//!   low-passed by a binomial kernel (3 × 3 by day, 5 × 5 at night), which
//!   leaves the correlated, blotchy grain of processed video; at night a
//!   recursive temporal filter (3DNR, `n ← α n_prev + (1 − α) n`, α = 0.5)
//!   further cuts it to √((1 − α)/(1 + α)) of that.
//! * sRGB transfer curve, 8 bits, baseline JPEG (4:2:0).

use jpeg_encoder::{ColorType, Encoder};

use crate::SimError;
use crate::camera_render::Background;
use crate::drone_render::Patch;
use crate::rng::mix64;

const LUT_SIZE: usize = 16_384;

/// Camera exposure and sensor settings.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Exposure {
    pub exposure_s: f64,
    /// Sensor signal (1 = full scale) per unit radiance.
    pub signal_per_radiance: f32,
    pub analog_gain: f32,
    pub full_well_e: f32,
    pub read_noise_e: f32,
    /// Radius of the ISP's binomial noise-reduction kernel.
    pub nr_radius: usize,
    /// Weight of the previous frame's noise in the temporal filter (0: off).
    pub temporal_nr: f32,
}

impl Exposure {
    pub fn for_lighting(night: bool) -> Self {
        if night {
            Self {
                exposure_s: 0.033,
                signal_per_radiance: 176.0,
                analog_gain: 16.0,
                full_well_e: 6000.0,
                read_noise_e: 1.5,
                nr_radius: 2,
                temporal_nr: 0.5,
            }
        } else {
            Self {
                exposure_s: 0.003,
                signal_per_radiance: 1.0,
                analog_gain: 1.0,
                full_well_e: 6000.0,
                read_noise_e: 1.5,
                nr_radius: 1,
                temporal_nr: 0.0,
            }
        }
    }
}

fn srgb(x: f64) -> f64 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Per-frame developing state: look-up tables and scratch buffers.
pub(crate) struct Develop {
    exposure: Exposure,
    width: usize,
    height: usize,
    /// Noise σ (signal units) by quantised signal.
    sigma_lut: Vec<f32>,
    gamma_lut: Vec<u8>,
    /// Background signal and its noise σ, interleaved RGB per pixel.
    base: Vec<f32>,
    base_sigma: Vec<f32>,
    noise: Vec<f32>,
    scratch: Vec<f32>,
    /// The temporal filter's state: last frame's noise field.
    previous: Option<Vec<f32>>,
    rgb: Vec<u8>,
    jpeg_quality: u8,
}

#[inline]
fn lut_index(s: f32) -> usize {
    ((s * (LUT_SIZE - 1) as f32 + 0.5) as usize).min(LUT_SIZE - 1)
}

/// Binomial low-pass along each row of interleaved RGB (neighbours 3
/// floats apart); edges clamp.
fn filter_rows(src: &[f32], dst: &mut [f32], kernel: &[f32], width: usize) {
    let r = kernel.len() / 2;
    for (row_in, row_out) in src
        .chunks_exact(3 * width)
        .zip(dst.chunks_exact_mut(3 * width))
    {
        // Interior: shifted slices, which vectorise.
        let interior = 3 * (width - 2 * r);
        let out = &mut row_out[3 * r..3 * r + interior];
        out.iter_mut().for_each(|x| *x = 0.0);
        for (k, wt) in kernel.iter().enumerate() {
            for (x, y) in out.iter_mut().zip(&row_in[3 * k..3 * k + interior]) {
                *x += wt * y;
            }
        }
        for x in (0..r).chain(width - r..width) {
            for c in 0..3 {
                row_out[3 * x + c] = kernel
                    .iter()
                    .enumerate()
                    .map(|(k, wt)| wt * row_in[3 * (x + k).saturating_sub(r).min(width - 1) + c])
                    .sum();
            }
        }
    }
}

/// Binomial low-pass across rows for the band of rows starting at `y0`,
/// reading the whole image; edges clamp.
fn filter_columns(
    src: &[f32],
    dst_band: &mut [f32],
    kernel: &[f32],
    width: usize,
    height: usize,
    y0: usize,
) {
    let (r, row) = (kernel.len() / 2, 3 * width);
    for (y, out) in dst_band.chunks_exact_mut(row).enumerate() {
        out.iter_mut().for_each(|x| *x = 0.0);
        for (k, wt) in kernel.iter().enumerate() {
            let yy = (y0 + y + k).saturating_sub(r).min(height - 1);
            for (x, v) in out.iter_mut().zip(&src[yy * row..(yy + 1) * row]) {
                *x += wt * v;
            }
        }
    }
}

/// Unit-variance noise (before filtering) for the pixels from `first`.
fn fill_noise(band: &mut [f32], frame_key: u64, first: usize) {
    const SCALE: f32 = 1.0 / 418.04; // 1/σ of a sum of two 10-bit uniforms
    for (i, n) in band.chunks_exact_mut(3).enumerate() {
        let x = mix64(frame_key ^ ((first + i) as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let draw = |s: u32| (((x >> s) & 0x3FF) + ((x >> (s + 10)) & 0x3FF)) as f32 - 1023.0;
        n[0] = draw(0) * SCALE;
        n[1] = draw(20) * SCALE;
        n[2] = draw(40) * SCALE;
    }
}

impl Develop {
    pub fn new(
        exposure: Exposure,
        bg: &Background,
        width: usize,
        height: usize,
        jpeg_quality: u8,
    ) -> Self {
        let e_per_signal = exposure.full_well_e / exposure.analog_gain;
        let sigma_lut: Vec<f32> = (0..LUT_SIZE)
            .map(|i| {
                let s = i as f32 / (LUT_SIZE - 1) as f32;
                let read = exposure.read_noise_e / e_per_signal;
                (s / e_per_signal + read * read).sqrt()
            })
            .collect();
        let gamma_lut = (0..LUT_SIZE)
            .map(|i| (255.0 * srgb(i as f64 / (LUT_SIZE - 1) as f64)).round() as u8)
            .collect();
        let k = exposure.signal_per_radiance;
        let base: Vec<f32> = (0..width * height)
            .flat_map(|i| Self::signal(bg, i, bg.radiance[i], k))
            .collect();
        let base_sigma = base
            .iter()
            .map(|&s| sigma_lut[lut_index(s.clamp(0.0, 1.0))])
            .collect();
        let n = width * height * 3;
        Self {
            exposure,
            width,
            height,
            sigma_lut,
            gamma_lut,
            base,
            base_sigma,
            noise: vec![0.0; n],
            scratch: vec![0.0; n],
            previous: None,
            rgb: vec![0; n],
            jpeg_quality,
        }
    }

    #[inline]
    fn signal(bg: &Background, i: usize, radiance: [f32; 3], k: f32) -> [f32; 3] {
        let (vig, glare) = (bg.vignetting[i], bg.glare[i]);
        [0, 1, 2].map(|c| ((radiance[c] * vig + glare[c]) * k).clamp(0.0, 1.0))
    }

    /// Develops one frame: background plus the drone patch, noise, gamma.
    /// Returns 8-bit RGB. Bands of rows run on a few threads; every pixel's
    /// value depends only on the frame key, so the result does not depend
    /// on how many.
    pub fn develop(&mut self, bg: &Background, patch: Option<&Patch>, frame_key: u64) -> &[u8] {
        let kernel: &[f32] = if self.exposure.nr_radius >= 2 {
            &[1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0]
        } else {
            &[0.25, 0.5, 0.25]
        };
        let (w, h) = (self.width, self.height);
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, 4);
        let band_rows = h.div_ceil(threads);
        let band = band_rows * 3 * w;
        // Fresh noise, low-passed along rows...
        std::thread::scope(|scope| {
            for (b, (noise, scratch)) in self
                .noise
                .chunks_mut(band)
                .zip(self.scratch.chunks_mut(band))
                .enumerate()
            {
                scope.spawn(move || {
                    fill_noise(noise, frame_key, b * band_rows * w);
                    filter_rows(noise, scratch, kernel, w);
                });
            }
        });
        // ... then across rows, ...
        let scratch = &self.scratch;
        std::thread::scope(|scope| {
            for (b, noise) in self.noise.chunks_mut(band).enumerate() {
                scope.spawn(move || filter_columns(scratch, noise, kernel, w, h, b * band_rows));
            }
        });
        // ... then in time (3DNR), started in its steady state ...
        let alpha = self.exposure.temporal_nr;
        if alpha > 0.0 {
            match &mut self.previous {
                Some(previous) => {
                    for (n, p) in self.noise.iter_mut().zip(previous.iter_mut()) {
                        *n = alpha * *p + (1.0 - alpha) * *n;
                        *p = *n;
                    }
                }
                None => {
                    let steady = ((1.0 - alpha) / (1.0 + alpha)).sqrt();
                    self.noise.iter_mut().for_each(|n| *n *= steady);
                    self.previous = Some(self.noise.clone());
                }
            }
        }
        // ... and added to the background signal, through the gamma curve.
        let gamma = &self.gamma_lut;
        std::thread::scope(|scope| {
            let bands = self
                .noise
                .chunks(band)
                .zip(self.rgb.chunks_mut(band))
                .zip(self.base.chunks(band).zip(self.base_sigma.chunks(band)));
            for (noise, rgb) in bands.map(|((n, r), bs)| ((n, bs), r)) {
                let ((noise, (base, sigma)), rgb) = (noise, rgb);
                scope.spawn(move || {
                    for ((out, (&s, &sd)), &n) in
                        rgb.iter_mut().zip(base.iter().zip(sigma)).zip(noise.iter())
                    {
                        *out = gamma[lut_index((s + sd * n).clamp(0.0, 1.0))];
                    }
                });
            }
        });
        let gamma = &self.gamma_lut;
        if let Some(p) = patch {
            let k = self.exposure.signal_per_radiance;
            for pv in 0..p.height {
                for pu in 0..p.width {
                    let i = (p.v0 + pv) * self.width + p.u0 + pu;
                    let s = Self::signal(bg, i, p.radiance[pv * p.width + pu], k);
                    for (c, &sc) in s.iter().enumerate() {
                        let noisy = sc + self.sigma_lut[lut_index(sc)] * self.noise[3 * i + c];
                        self.rgb[3 * i + c] = gamma[lut_index(noisy.clamp(0.0, 1.0))];
                    }
                }
            }
        }
        &self.rgb
    }

    /// JPEG bytes of the last developed frame.
    pub fn encode_jpeg(&self, frame: usize) -> Result<Vec<u8>, SimError> {
        let mut out = Vec::with_capacity(96 * 1024);
        // Standard Huffman tables: jpeg-encoder 0.6.1's optimised tables
        // produced files that `image` (zune-jpeg) decodes wrongly.
        let encoder = Encoder::new(&mut out, self.jpeg_quality);
        encoder
            .encode(
                &self.rgb,
                self.width as u16,
                self.height as u16,
                ColorType::Rgb,
            )
            .map_err(|e| SimError::Jpeg {
                frame,
                message: e.to_string(),
            })?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(radiance: f32, n: usize) -> Background {
        Background {
            radiance: vec![[radiance; 3]; n],
            depth_m: vec![f32::INFINITY; n],
            vignetting: vec![1.0; n],
            glare: vec![[0.0; 3]; n],
        }
    }

    fn stats(rgb: &[u8]) -> (f64, f64) {
        let n = rgb.len() as f64;
        let mean = rgb.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        (
            mean,
            (rgb.iter()
                .map(|&x| (f64::from(x) - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt(),
        )
    }

    #[test]
    fn developed_noise_matches_the_sensor_model() {
        let (w, h) = (200, 120);
        // Night: full scale is 6000 e⁻ / 16 = 375 e⁻, so signal 0.02 is
        // 7.5 e⁻: σ = √(0.02/375 + (1.5/375)²) = 0.00833; the 5 × 5 binomial
        // NR keeps √(Σw²) = 70/256 of it and the temporal filter √(1/3):
        // 0.00131; the sRGB slope at 0.02 is 1.055/2.4 · 0.02^(1/2.4 − 1) =
        // 4.30, so σ ≈ 0.00131 · 4.30 · 255 = 1.44 DN (1.47 with rounding).
        let e = Exposure::for_lighting(true);
        let bg = flat(0.02 / e.signal_per_radiance, w * h);
        let mut d = Develop::new(e, &bg, w, h, 85);
        let (mean, sd) = stats(d.develop(&bg, None, 7));
        assert!((mean - 255.0 * srgb(0.02)).abs() < 1.0, "{mean}");
        assert!((sd - 1.47).abs() < 0.25, "night σ {sd} DN");
        // The temporal filter keeps that level frame after frame.
        for k in 0..5 {
            d.develop(&bg, None, 100 + k);
        }
        let (_, sd) = stats(d.develop(&bg, None, 200));
        assert!((sd - 1.47).abs() < 0.25, "night σ after 6 frames {sd} DN");
        // Day at half scale: far cleaner.
        let e = Exposure::for_lighting(false);
        let bg = flat(0.5, w * h);
        let mut d = Develop::new(e, &bg, w, h, 85);
        let (mean, sd) = stats(d.develop(&bg, None, 7));
        // σ = √(0.5/6000) · 3/8 (3 × 3 NR) · sRGB slope 0.659 · 255 = 0.58 DN
        assert!(
            (mean - 255.0 * srgb(0.5)).abs() < 1.0 && (0.4..0.9).contains(&sd),
            "{mean} {sd}"
        );
        // A new frame key gives new noise; the same key the same noise.
        let a = d.develop(&bg, None, 1).to_vec();
        assert_ne!(a, d.develop(&bg, None, 2));
        assert_eq!(a, d.develop(&bg, None, 1));
        // The JPEG decodes (with `image`) back to the developed pixels.
        let bg = flat(0.2, w * h);
        let mut d = Develop::new(e, &bg, w, h, 82);
        let rgb = d.develop(&bg, None, 3).to_vec();
        let decoded = image::load_from_memory(&d.encode_jpeg(0).unwrap())
            .unwrap()
            .to_rgb8()
            .into_raw();
        let err = decoded
            .iter()
            .zip(&rgb)
            .map(|(a, b)| f64::from(a.abs_diff(*b)))
            .sum::<f64>()
            / rgb.len() as f64;
        assert!(err < 1.5, "JPEG round trip error {err} DN");
    }
}
