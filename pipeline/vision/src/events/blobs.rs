//! Event blobs: connected groups of pixels with events, with their boxes,
//! sizes and centroids.
//!
//! Pixels are linked when their Chebyshev distance is at most
//! `link_radius` (1 = ordinary 8-connectivity; larger values bridge the
//! gaps of a small, fragmented target). Labelling works on horizontal runs of
//! active pixels with a union-find, so its cost follows the number of runs,
//! not the frame size.

use crate::error::VisionError;
use crate::events::frame::EventFrame;
use crate::image::Rect;

/// How [`EventFrame::blobs`] groups pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlobConfig {
    /// Largest Chebyshev distance between linked pixels (at least 1).
    pub link_radius: usize,
    /// Blobs with fewer active pixels are dropped.
    pub min_pixels: usize,
}

impl Default for BlobConfig {
    fn default() -> Self {
        Self {
            link_radius: 1,
            min_pixels: 1,
        }
    }
}

/// One connected group of active pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct EventBlob {
    /// Smallest rectangle holding the blob.
    pub bbox: Rect,
    /// Active pixels in the blob.
    pub pixels: usize,
    /// Events in the blob (sum of |count|).
    pub events: u64,
    /// ON events in the blob.
    pub positive_events: u64,
    /// OFF events in the blob.
    pub negative_events: u64,
    /// Event-weighted centroid `[x, y]` (pixel centres at integer coordinates).
    pub centroid: [f32; 2],
    /// Centroid of the ON events, `None` without any. With the OFF centroid
    /// it gives the blob's polarity dipole: across a moving edge, one
    /// polarity leads and the other trails.
    pub positive_centroid: Option<[f32; 2]>,
    /// Centroid of the OFF events, `None` without any.
    pub negative_centroid: Option<[f32; 2]>,
}

#[derive(Debug, Clone, Copy)]
struct Run {
    x0: usize,
    /// Inclusive.
    x1: usize,
}

#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
    pixels: usize,
    pos: u64,
    neg: u64,
    pos_sx: f64,
    pos_sy: f64,
    neg_sx: f64,
    neg_sy: f64,
}

impl Acc {
    fn merge(&mut self, o: &Acc) {
        self.x0 = self.x0.min(o.x0);
        self.y0 = self.y0.min(o.y0);
        self.x1 = self.x1.max(o.x1);
        self.y1 = self.y1.max(o.y1);
        self.pixels += o.pixels;
        self.pos += o.pos;
        self.neg += o.neg;
        self.pos_sx += o.pos_sx;
        self.pos_sy += o.pos_sy;
        self.neg_sx += o.neg_sx;
        self.neg_sy += o.neg_sy;
    }

    fn blob(&self) -> EventBlob {
        let mean = |sx: f64, sy: f64, n: u64| -> Option<[f32; 2]> {
            (n > 0).then(|| [(sx / n as f64) as f32, (sy / n as f64) as f32])
        };
        let n = self.pos + self.neg;
        EventBlob {
            bbox: Rect::new(
                self.x0,
                self.y0,
                self.x1 - self.x0 + 1,
                self.y1 - self.y0 + 1,
            ),
            pixels: self.pixels,
            events: n,
            positive_events: self.pos,
            negative_events: self.neg,
            centroid: mean(self.pos_sx + self.neg_sx, self.pos_sy + self.neg_sy, n)
                .unwrap_or([self.x0 as f32, self.y0 as f32]),
            positive_centroid: mean(self.pos_sx, self.pos_sy, self.pos),
            negative_centroid: mean(self.neg_sx, self.neg_sy, self.neg),
        }
    }
}

/// The first index from `from` on whose count is not 0 (`row.len()` if
/// none), 16 pixels at a time across empty stretches.
fn next_active(row: &[i8], from: usize) -> usize {
    let rest = row.get(from..).unwrap_or_default();
    let mut skipped = 0;
    for chunk in rest.chunks_exact(16) {
        if chunk.iter().fold(0u8, |a, &c| a | c as u8) != 0 {
            break;
        }
        skipped += 16;
    }
    from + skipped + rest[skipped..].iter().position(|&c| c != 0).unwrap_or(rest.len() - skipped)
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi] = lo;
    }
}

impl EventFrame {
    /// The frame's blobs, largest event count first (ties: top-left first).
    pub fn blobs(&self, config: &BlobConfig) -> Result<Vec<EventBlob>, VisionError> {
        let r = config.link_radius;
        if r == 0 {
            return Err(VisionError::invalid(
                "link_radius",
                "must be at least 1, found 0",
            ));
        }
        let mut runs: Vec<Run> = Vec::new();
        let mut accs: Vec<Acc> = Vec::new();
        let mut parent: Vec<usize> = Vec::new();
        // Index into `runs` of the first run of each of the rows kept.
        let mut row_start: Vec<usize> = Vec::with_capacity(self.height() + 1);
        // Per row that a run of this row can reach (the r above and this
        // one): the first of its runs that may reach the next run. Runs come
        // in x order, so each only moves forward.
        let mut cursors: Vec<usize> = Vec::with_capacity(r + 1);
        for y in 0..self.height() {
            row_start.push(runs.len());
            cursors.clear();
            cursors.extend((y.saturating_sub(r)..=y).map(|yy| row_start[yy]));
            let row = self.row(y);
            let mut x = 0;
            loop {
                x = next_active(row, x);
                if x >= row.len() {
                    break;
                }
                let mut acc = Acc {
                    x0: x,
                    y0: y,
                    y1: y,
                    ..Acc::default()
                };
                while x < row.len() && row[x] != 0 {
                    let c = row[x];
                    let n = u64::from(c.unsigned_abs());
                    let (sx, sy) = (n as f64 * x as f64, n as f64 * y as f64);
                    if c > 0 {
                        acc.pos += n;
                        acc.pos_sx += sx;
                        acc.pos_sy += sy;
                    } else {
                        acc.neg += n;
                        acc.neg_sx += sx;
                        acc.neg_sy += sy;
                    }
                    acc.pixels += 1;
                    x += 1;
                }
                acc.x1 = x - 1;
                let id = runs.len();
                let run = Run {
                    x0: acc.x0,
                    x1: acc.x1,
                };
                runs.push(run);
                accs.push(acc);
                parent.push(id);
                // Link with earlier runs of this row and of the r rows above;
                // runs of a row are sorted by x, so move the row's cursor past
                // the runs that end too far left and stop at the first run
                // beyond this one.
                for (cursor, yy) in cursors.iter_mut().zip(y.saturating_sub(r)..=y) {
                    let end = if yy == y { id } else { row_start[yy + 1] };
                    while *cursor < end && runs[*cursor].x1 + r < run.x0 {
                        *cursor += 1;
                    }
                    for j in *cursor..end {
                        if runs[j].x0 > run.x1 + r {
                            break;
                        }
                        union(&mut parent, id, j);
                    }
                }
            }
        }
        let mut roots: Vec<Option<Acc>> = vec![None; runs.len()];
        for (i, acc) in accs.iter().enumerate() {
            let root = find(&mut parent, i);
            match &mut roots[root] {
                Some(total) => total.merge(acc),
                slot @ None => *slot = Some(*acc),
            }
        }
        let mut blobs: Vec<EventBlob> = roots
            .into_iter()
            .flatten()
            .filter(|a| a.pixels >= config.min_pixels)
            .map(|a| a.blob())
            .collect();
        blobs.sort_by(|a, b| {
            b.events
                .cmp(&a.events)
                .then(a.bbox.y.cmp(&b.bbox.y))
                .then(a.bbox.x.cmp(&b.bbox.x))
        });
        Ok(blobs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn frame(w: usize, h: usize, cells: &[(usize, usize, i8)]) -> EventFrame {
        let mut c = vec![0i8; w * h];
        for &(x, y, v) in cells {
            c[y * w + x] = v;
        }
        EventFrame::from_counts(w, h, c).unwrap()
    }

    #[test]
    fn components_boxes_and_centroids() {
        // An L of ON events, a diagonal neighbour (8-connected), and an
        // isolated OFF pair two columns away.
        let f = frame(
            10,
            6,
            &[
                (1, 1, 2),
                (2, 1, 2),
                (1, 2, 2),
                (3, 2, 1),
                (6, 2, -1),
                (6, 3, -3),
            ],
        );
        let blobs = f.blobs(&BlobConfig::default()).unwrap();
        assert_eq!(blobs.len(), 2);
        let a = &blobs[0];
        assert_eq!((a.bbox, a.pixels, a.events), (Rect::new(1, 1, 3, 2), 4, 7));
        let cx = (2.0 * 1.0 + 2.0 * 2.0 + 2.0 * 1.0 + 3.0) / 7.0;
        let cy = (2.0 + 2.0 + 4.0 + 2.0) / 7.0;
        assert!((a.centroid[0] - cx).abs() < 1e-6 && (a.centroid[1] - cy).abs() < 1e-6);
        assert_eq!(a.negative_centroid, None);
        let b = &blobs[1];
        assert_eq!((b.bbox, b.negative_events), (Rect::new(6, 2, 1, 2), 4));
        assert_eq!(b.negative_centroid, Some([6.0, 2.75]));
        // Radius 3 bridges the gap (column 3 to 6) and joins them.
        let cfg = BlobConfig {
            link_radius: 3,
            min_pixels: 1,
        };
        let joined = f.blobs(&cfg).unwrap();
        assert_eq!(joined.len(), 1);
        assert_eq!(joined[0].bbox, Rect::new(1, 1, 6, 3));
        // min_pixels drops the pair.
        let cfg = BlobConfig {
            link_radius: 1,
            min_pixels: 3,
        };
        assert_eq!(f.blobs(&cfg).unwrap().len(), 1);
        assert!(
            f.blobs(&BlobConfig {
                link_radius: 0,
                min_pixels: 1
            })
            .is_err()
        );
    }

    /// Flood fill over the pixel grid as an independent oracle.
    fn oracle(f: &EventFrame, r: usize) -> Vec<(Rect, usize)> {
        let (w, h) = (f.width(), f.height());
        let mut seen = vec![false; w * h];
        let mut out = Vec::new();
        for start in 0..w * h {
            if seen[start] || f.counts()[start] == 0 {
                continue;
            }
            seen[start] = true;
            let mut stack = vec![start];
            let (mut x0, mut y0, mut x1, mut y1, mut n) = (w, h, 0, 0, 0);
            while let Some(i) = stack.pop() {
                let (x, y) = (i % w, i / w);
                (x0, y0, x1, y1, n) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y), n + 1);
                for ny in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    for nx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                        let j = ny * w + nx;
                        if !seen[j] && f.counts()[j] != 0 {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
            out.push((Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1), n));
        }
        out.sort_by_key(|(r, n)| (r.y, r.x, r.width, r.height, *n));
        out
    }

    #[test]
    fn run_labelling_agrees_with_flood_fill() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for trial in 0..40 {
            let (w, h) = (rng.gen_range(1..40), rng.gen_range(1..30));
            let density = rng.gen_range(0.02..0.5);
            let counts: Vec<i8> = (0..w * h)
                .map(|_| {
                    if rng.gen_bool(density) {
                        rng.gen_range(-3..=3)
                    } else {
                        0
                    }
                })
                .collect();
            let f = EventFrame::from_counts(w, h, counts).unwrap();
            for r in 1..=3 {
                let mut got: Vec<(Rect, usize)> = f
                    .blobs(&BlobConfig {
                        link_radius: r,
                        min_pixels: 1,
                    })
                    .unwrap()
                    .iter()
                    .map(|b| (b.bbox, b.pixels))
                    .collect();
                got.sort_by_key(|(r, n)| (r.y, r.x, r.width, r.height, *n));
                assert_eq!(got, oracle(&f, r), "trial {trial} radius {r}");
            }
        }
    }
}
