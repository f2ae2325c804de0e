//! Contrast-threshold arithmetic of the event simulator: the lin-log
//! intensity table (Q12 fixed point), thresholds in table units, and the
//! per-row kernels that count events and move the reference state by whole
//! thresholds. Everything is 16-bit integer arithmetic but for one float
//! multiply per pixel, so the kernels vectorise.

/// Fixed-point scale of the log-intensity table: 1 unit = 1/4096 log units.
pub(crate) const LOG_SCALE: f32 = 4096.0;
/// Smallest and largest contrast threshold accepted, in log units. The upper
/// bound keeps the i16 reference state in range (`ln 255 + 2 < 32767/4096`).
pub(crate) const MIN_THRESHOLD: f32 = 0.01;
pub(crate) const MAX_THRESHOLD: f32 = 2.0;

/// A contrast threshold in table units with the reciprocal used to count
/// events without a division.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Threshold {
    pub(crate) units: i16,
    pub(crate) inv: f32,
}

impl Threshold {
    pub(crate) fn from_log(c: f32) -> Self {
        let units = (c.clamp(MIN_THRESHOLD, MAX_THRESHOLD) * LOG_SCALE).round() as i16;
        // A reciprocal enlarged by 2^-20 puts every exact multiple of the
        // threshold strictly above its quotient and keeps every other value
        // more than 1/units below the next one, for all |d| <= 32767; the
        // count is then the nearest integer to `d * inv - 0.5` (tested
        // exhaustively).
        let inv = ((1.0 + 1.0 / 1_048_576.0) / f64::from(units)) as f32;
        Self { units, inv }
    }

    /// `floor(d / units)` for `d >= 0`, 0 for `d < 0`.
    #[inline(always)]
    pub(crate) fn count(&self, d: i16) -> i16 {
        count_events(d, self.inv)
    }
}

/// `floor(d / C)` for `d >= 0` (0 for `d < 0`) given `inv` from
/// [`Threshold::from_log`]. The rounding uses the 1.5 * 2^23 trick (the
/// rounded value lands in the low mantissa bits), which keeps the loop in
/// vector registers where a saturating float-to-int cast would not.
#[inline(always)]
fn count_events(d: i16, inv: f32) -> i16 {
    const MAGIC: f32 = 12_582_912.0;
    let x = f32::from(d.max(0)) * inv - 0.5;
    ((x + MAGIC).to_bits() as i32 - MAGIC.to_bits() as i32) as i16
}

/// Per-pixel thresholds, present when threshold mismatch is enabled.
#[derive(Debug, Clone)]
pub(crate) struct PixelThresholds {
    pub(crate) positive_units: Vec<i16>,
    pub(crate) positive_inv: Vec<f32>,
    pub(crate) negative_units: Vec<i16>,
    pub(crate) negative_inv: Vec<f32>,
}

/// One row with the nominal thresholds. All arithmetic is 16-bit integer
/// (exact: with the table below `ln 255` (22697 units) and thresholds of
/// at most 8192 units, `|d| <= 30889`, and `n * C <= |d|`) but for one float
/// multiply, so the loop vectorises.
#[inline(never)]
pub(crate) fn fire_uniform(
    log: &[i16],
    reference: &mut [i16],
    out: &mut [i8],
    pos: Threshold,
    neg: Threshold,
) {
    for ((&l, r), o) in log.iter().zip(reference.iter_mut()).zip(out.iter_mut()) {
        let d = l.wrapping_sub(*r);
        let on = pos.count(d);
        let off = neg.count(d.wrapping_neg());
        *r = r
            .wrapping_add(on.wrapping_mul(pos.units))
            .wrapping_sub(off.wrapping_mul(neg.units));
        *o = on.wrapping_sub(off).clamp(-127, 127) as i8;
    }
}

/// One row with per-pixel (mismatched) thresholds; as [`fire_uniform`].
pub(crate) fn fire_per_pixel(
    log: &[i16],
    reference: &mut [i16],
    out: &mut [i8],
    t: &PixelThresholds,
    span: std::ops::Range<usize>,
) {
    let pu = &t.positive_units[span.clone()];
    let pi = &t.positive_inv[span.clone()];
    let nu = &t.negative_units[span.clone()];
    let ni = &t.negative_inv[span];
    let n = log
        .len()
        .min(reference.len())
        .min(out.len())
        .min(pu.len())
        .min(pi.len())
        .min(nu.len())
        .min(ni.len());
    let (log, reference, out) = (&log[..n], &mut reference[..n], &mut out[..n]);
    for i in 0..n {
        let d = log[i].wrapping_sub(reference[i]);
        let on = count_events(d, pi[i]);
        let off = count_events(d.wrapping_neg(), ni[i]);
        reference[i] = reference[i]
            .wrapping_add(on.wrapping_mul(pu[i]))
            .wrapping_sub(off.wrapping_mul(nu[i]));
        out[i] = on.wrapping_sub(off).clamp(-127, 127) as i8;
    }
}

/// The lin-log intensity table in Q12: `ln(I)` for `I >= knee`, the line
/// through the origin and `(knee, ln knee)` below it.
pub(crate) fn log_table(knee: u8) -> [i16; 256] {
    let mut lut = [0i16; 256];
    let k = f64::from(knee.max(1));
    for (i, v) in lut.iter_mut().enumerate() {
        let x = i as f64;
        let l = if x >= k { x.ln() } else { x * k.ln() / k };
        *v = (l * f64::from(LOG_SCALE)).round() as i16;
    }
    lut
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reciprocal_counting_is_exact_floor_division() {
        for c in [
            0.01f32, 0.0123, 0.1, 0.15, 0.2, 0.25, 0.3, 0.333, 0.5, 0.77, 1.0, 1.3, 2.0,
        ] {
            let t = Threshold::from_log(c);
            for d in i16::MIN..=i16::MAX {
                let expect = if d >= 0 { d / t.units } else { 0 };
                assert_eq!(t.count(d), expect, "c={c} d={d}");
            }
        }
    }

    #[test]
    fn log_table_is_monotonic_and_continuous_at_the_knee() {
        let lut = log_table(20);
        let log = |g: u8| f32::from(lut[usize::from(g)]) / LOG_SCALE;
        for g in 1..=255u8 {
            assert!(log(g) > log(g - 1));
        }
        assert!((log(20) - 20f32.ln()).abs() < 1e-3);
        assert!((log(19) - 19.0 * 20f32.ln() / 20.0).abs() < 1e-3);
        assert!((log(255) - 255f32.ln()).abs() < 1e-3);
    }
}
