//! ORB features (oriented FAST + rotated BRIEF, Rublee et al. 2011) built to
//! reproduce OpenCV's `cv::ORB` with `HARRIS_SCORE`, `WTA_K = 2`, patch 31,
//! and the matching and ORB-flow states the label alignment uses.
//!
//! Pipeline of [`Orb::detect_and_compute`], per pyramid level:
//! 1. the level, resized from the previous one (`pyramid`);
//! 2. FAST-9 corners with non-maximum suppression at least
//!    `edge_threshold` pixels from the level's edges (`fast`);
//! 3. the best `2 * quota` by FAST score, then the best `quota` by Harris
//!    response (`harris`); quotas fall geometrically with the level as in
//!    OpenCV (`quotas`), ties at the cut are kept as OpenCV keeps them;
//! 4. orientation by intensity centroid (`orientation`);
//! 5. 7x7 Gaussian smoothing and rotated BRIEF (`blur`, `brief`).
//!
//! Keypoints are in input-image pixels (level coordinates times the level
//! scale). [`Orb::detect_and_compute_roi`] runs the same on a crop, which is
//! what OpenCV gives for the cropped image, and reports the keypoints in the
//! full image's coordinates.

mod blur;
mod brief;
mod fast;
mod fast_scan;
mod flow;
mod harris;
mod matcher;
mod orientation;
mod pattern;
mod pyramid;
mod quotas;

pub use brief::Descriptor;
pub use fast::{FastCorner, fast_corners};
pub use flow::{
    FlowConfig, FlowVector, OrbMotionState, OrbTracker, StampedFeatures, flow_vectors,
    motion_states,
};
pub use matcher::{Match, MatchConfig, match_descriptors, match_descriptors_where};

use crate::error::VisionError;
use crate::image::{GrayView, Rect};
use orientation::HALF_PATCH;
use quotas::{level_quotas, retain_best};

/// Diameter of the BRIEF patch the learned pattern was made for.
pub const PATCH_SIZE: usize = 31;
/// Smallest accepted `edge_threshold`: rotated pattern points reach 18
/// pixels from the centre once rounded.
pub const MIN_EDGE_THRESHOLD: usize = 19;

/// How corners are ranked before the per-level cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScoreType {
    /// Harris response over a 7x7 block (OpenCV's default).
    Harris,
    /// The FAST score itself.
    Fast,
}

/// ORB parameters (defaults are OpenCV's `ORB_create()` defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct OrbConfig {
    /// Keypoints to keep over all levels (a level-wise quota, so fewer when
    /// some level has fewer corners).
    pub n_features: usize,
    /// Scale ratio between consecutive pyramid levels (> 1).
    pub scale_factor: f32,
    /// Number of pyramid levels.
    pub n_levels: usize,
    /// Keypoints keep this many pixels from every level edge (>= 19).
    pub edge_threshold: usize,
    /// FAST intensity threshold.
    pub fast_threshold: u8,
    /// Ranking used to cut each level to its quota.
    pub score: ScoreType,
}

impl Default for OrbConfig {
    fn default() -> Self {
        Self {
            n_features: 500,
            scale_factor: 1.2,
            n_levels: 8,
            edge_threshold: 31,
            fast_threshold: 20,
            score: ScoreType::Harris,
        }
    }
}

impl OrbConfig {
    fn validate(&self) -> Result<(), VisionError> {
        if self.n_features == 0 || self.n_features > 1_000_000 {
            let reason = format!("must lie in [1, 1000000], found {}", self.n_features);
            return Err(VisionError::invalid("n_features", reason));
        }
        let s = self.scale_factor;
        if !(s > 1.0 && s <= 4.0) {
            return Err(VisionError::invalid(
                "scale_factor",
                format!("must lie in (1, 4], found {s}"),
            ));
        }
        if !(1..=32).contains(&self.n_levels) {
            let reason = format!("must lie in [1, 32], found {}", self.n_levels);
            return Err(VisionError::invalid("n_levels", reason));
        }
        if !(MIN_EDGE_THRESHOLD..=4096).contains(&self.edge_threshold) {
            let reason = format!(
                "must lie in [{MIN_EDGE_THRESHOLD}, 4096], found {}",
                self.edge_threshold
            );
            return Err(VisionError::invalid("edge_threshold", reason));
        }
        Ok(())
    }
}

/// An oriented keypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Column in input-image pixels.
    pub x: f32,
    /// Row in input-image pixels.
    pub y: f32,
    /// Diameter of the described patch in input pixels (31 x level scale).
    pub size: f32,
    /// Orientation in degrees, `[0, 360)`, image axes (x right, y down).
    pub angle_deg: f32,
    /// Ranking score (Harris response or FAST score).
    pub response: f32,
    /// Pyramid level the keypoint was found on.
    pub octave: u8,
}

/// Keypoints with their descriptors (equal lengths).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Features {
    keypoints: Vec<Keypoint>,
    descriptors: Vec<Descriptor>,
}

impl Features {
    /// Pairs keypoints with descriptors; fails when the lengths differ.
    pub fn new(
        keypoints: Vec<Keypoint>,
        descriptors: Vec<Descriptor>,
    ) -> Result<Self, VisionError> {
        if keypoints.len() != descriptors.len() {
            return Err(VisionError::FeatureLengthMismatch {
                keypoints: keypoints.len(),
                descriptors: descriptors.len(),
            });
        }
        Ok(Self {
            keypoints,
            descriptors,
        })
    }

    /// The keypoints.
    pub fn keypoints(&self) -> &[Keypoint] {
        &self.keypoints
    }

    /// The descriptors, `descriptors()[i]` belonging to `keypoints()[i]`.
    pub fn descriptors(&self) -> &[Descriptor] {
        &self.descriptors
    }

    /// Number of features.
    pub fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// True without features.
    pub fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }

    /// The two vectors.
    pub fn into_parts(self) -> (Vec<Keypoint>, Vec<Descriptor>) {
        (self.keypoints, self.descriptors)
    }
}

/// A corner on its level, in level coordinates.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    x: usize,
    y: usize,
    fast_score: u8,
    response: f32,
    angle_deg: f32,
}

#[derive(Debug, Default, Clone)]
struct Scratch {
    /// Levels 1.. (index l - 1), packed.
    levels: Vec<Vec<u8>>,
    fast: fast::FastScratch,
    resize: pyramid::ResizeScratch,
    blur: blur::BlurScratch,
    smoothed: Vec<u8>,
    corners: Vec<FastCorner>,
}

/// The ORB extractor; holds buffers reused across calls.
#[derive(Debug, Clone)]
pub struct Orb {
    config: OrbConfig,
    quotas: Vec<usize>,
    umax: [usize; HALF_PATCH + 1],
    scratch: Scratch,
}

impl Orb {
    /// An extractor with validated parameters.
    pub fn new(config: OrbConfig) -> Result<Self, VisionError> {
        config.validate()?;
        Ok(Self {
            quotas: level_quotas(config.n_features, config.scale_factor, config.n_levels),
            umax: orientation::disc_half_widths(),
            scratch: Scratch::default(),
            config,
        })
    }

    /// The parameters.
    pub fn config(&self) -> &OrbConfig {
        &self.config
    }

    /// How many keypoints each level may keep.
    pub fn level_quotas(&self) -> &[usize] {
        &self.quotas
    }

    /// Keypoints and descriptors of the whole image.
    pub fn detect_and_compute(&mut self, image: GrayView<'_>) -> Result<Features, VisionError> {
        image.validate()?;
        Ok(self.run(&image, 0, 0))
    }

    /// Keypoints and descriptors of the crop `roi` of `image` (as if the crop
    /// were the image: keypoints keep `edge_threshold` from the crop's edges),
    /// reported in `image` coordinates. Fails when `roi` is empty or not
    /// inside the image.
    pub fn detect_and_compute_roi(
        &mut self,
        image: GrayView<'_>,
        roi: Rect,
    ) -> Result<Features, VisionError> {
        image.validate()?;
        let crop = image.crop(roi)?;
        Ok(self.run(&crop, roi.x, roi.y))
    }

    fn run(&mut self, img: &GrayView<'_>, ox: usize, oy: usize) -> Features {
        let cfg = &self.config;
        let edge = cfg.edge_threshold;
        let geometry =
            pyramid::level_geometry(img.width(), img.height(), cfg.scale_factor, cfg.n_levels);
        let s = &mut self.scratch;
        if s.levels.len() < geometry.len() {
            s.levels.resize(geometry.len(), Vec::new());
        }
        let mut per_level: Vec<Vec<Candidate>> = Vec::with_capacity(geometry.len());
        for (l, g) in geometry.iter().enumerate() {
            // Sizes only shrink: once a level cannot hold a keypoint, no later one can.
            if g.width <= 2 * edge || g.height <= 2 * edge {
                break;
            }
            if l > 0 {
                let (done, rest) = s.levels.split_at_mut(l - 1);
                let src = match l {
                    1 => *img,
                    _ => packed_view(&done[l - 2], geometry[l - 1].width, geometry[l - 1].height),
                };
                pyramid::resize_linear_exact(&src, g.width, g.height, &mut rest[0], &mut s.resize);
            }
            let view = if l == 0 {
                *img
            } else {
                packed_view(&s.levels[l - 1], g.width, g.height)
            };
            fast::detect(&view, cfg.fast_threshold, edge, &mut s.corners, &mut s.fast);
            let mut cands: Vec<Candidate> = s
                .corners
                .iter()
                .map(|c| Candidate {
                    x: c.x as usize,
                    y: c.y as usize,
                    fast_score: c.score,
                    response: f32::from(c.score),
                    angle_deg: 0.0,
                })
                .collect();
            let quota = self.quotas[l];
            match cfg.score {
                ScoreType::Harris => {
                    retain_best(&mut cands, 2 * quota, |c| f32::from(c.fast_score));
                    for c in &mut cands {
                        c.response = harris::harris_response(&view, c.x, c.y);
                    }
                    retain_best(&mut cands, quota, |c| c.response);
                }
                ScoreType::Fast => retain_best(&mut cands, quota, |c| c.response),
            }
            for c in &mut cands {
                c.angle_deg = orientation::intensity_centroid_angle(&view, c.x, c.y, &self.umax);
            }
            cands.sort_by(|a, b| {
                b.response
                    .total_cmp(&a.response)
                    .then(a.y.cmp(&b.y))
                    .then(a.x.cmp(&b.x))
            });
            per_level.push(cands);
        }

        let mut keypoints = Vec::new();
        let mut descriptors = Vec::new();
        for (l, cands) in per_level.iter().enumerate() {
            let Some(region) = sampling_region(cands, geometry[l].width, geometry[l].height) else {
                continue;
            };
            let g = geometry[l];
            let view = if l == 0 {
                *img
            } else {
                packed_view(&s.levels[l - 1], g.width, g.height)
            };
            blur::gaussian7(&view, region, &mut s.smoothed, &mut s.blur);
            for c in cands {
                let centre = (c.y - region.y) * region.width + (c.x - region.x);
                descriptors.push(brief::describe(
                    &s.smoothed,
                    region.width,
                    centre,
                    c.angle_deg,
                ));
                keypoints.push(Keypoint {
                    x: c.x as f32 * g.scale + ox as f32,
                    y: c.y as f32 * g.scale + oy as f32,
                    size: PATCH_SIZE as f32 * g.scale,
                    angle_deg: c.angle_deg,
                    response: c.response,
                    octave: l as u8,
                });
            }
        }
        Features {
            keypoints,
            descriptors,
        }
    }
}

/// The pixels a level's descriptors sample: the keypoints' bounding box
/// grown by the pattern's reach, clipped to the level.
fn sampling_region(cands: &[Candidate], width: usize, height: usize) -> Option<Rect> {
    const REACH: usize = MIN_EDGE_THRESHOLD - 1;
    let x0 = cands.iter().map(|c| c.x).min()?;
    let y0 = cands.iter().map(|c| c.y).min()?;
    let x1 = cands.iter().map(|c| c.x).max()?;
    let y1 = cands.iter().map(|c| c.y).max()?;
    Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1).expanded(REACH, width, height)
}

/// A packed level buffer (always `w * h` bytes, written by the resize) as a view.
fn packed_view(data: &[u8], w: usize, h: usize) -> GrayView<'_> {
    GrayView::from_trusted_packed(w, h, data)
}
