//! The lens and sensor point-spread function: a Gaussian of σ = 0.75 px
//! (optics plus the sensor's optical low-pass), applied to everything the
//! camera images — the static background once, each frame's drone, and the
//! LEDs as point sources — so that a tiny drone spreads over neighbouring
//! pixels as on a real camera.

/// Standard deviation of the PSF, px.
pub(crate) const PSF_SIGMA_PX: f64 = 0.75;
const RADIUS: usize = 3;

/// Normalised 1-D taps of the PSF at integer offsets `−3..=3`.
fn taps() -> [f32; 2 * RADIUS + 1] {
    let mut t = [0.0f32; 2 * RADIUS + 1];
    for (i, w) in t.iter_mut().enumerate() {
        let d = i as f64 - RADIUS as f64;
        *w = (-d * d / (2.0 * PSF_SIGMA_PX * PSF_SIGMA_PX)).exp() as f32;
    }
    let sum: f32 = t.iter().sum();
    t.map(|w| w / sum)
}

/// Blurs a row-major RGB image in place (edges clamp); the total of each
/// channel is preserved away from the edges.
pub(crate) fn blur(image: &mut [[f32; 3]], width: usize, height: usize) {
    let taps = taps();
    let mut tmp = vec![[0.0f32; 3]; image.len()];
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    for y in 0..height {
        for x in 0..width {
            let mut acc = [0.0f32; 3];
            for (k, w) in taps.iter().enumerate() {
                let s = image[y * width + clamp(x as isize + k as isize - RADIUS as isize, width)];
                for c in 0..3 {
                    acc[c] += w * s[c];
                }
            }
            tmp[y * width + x] = acc;
        }
    }
    for y in 0..height {
        for x in 0..width {
            let mut acc = [0.0f32; 3];
            for (k, w) in taps.iter().enumerate() {
                let s = tmp[clamp(y as isize + k as isize - RADIUS as isize, height) * width + x];
                for c in 0..3 {
                    acc[c] += w * s[c];
                }
            }
            image[y * width + x] = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_spreads_with_the_psf_variance_and_keeps_its_energy() {
        let (w, h) = (21, 21);
        let mut img = vec![[0.0f32; 3]; w * h];
        img[10 * w + 10] = [1.0, 2.0, 3.0];
        blur(&mut img, w, h);
        let total: f32 = img.iter().map(|p| p[1]).sum();
        assert!((total - 2.0).abs() < 1e-5);
        let var: f64 = img
            .iter()
            .enumerate()
            .map(|(i, p)| f64::from(p[0]) * ((i % w) as f64 - 10.0).powi(2))
            .sum();
        // the discrete Gaussian's variance is σ² to within 1 %
        assert!(
            (var - PSF_SIGMA_PX * PSF_SIGMA_PX).abs() < 0.01 * PSF_SIGMA_PX * PSF_SIGMA_PX,
            "{var}"
        );
    }
}
