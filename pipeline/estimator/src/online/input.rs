//! The batched serving-graph input of a frame's windows, in the model's
//! canonical camera (`crate::optics`).

use uavcast_model::ModelConfig;
use uavcast_model::samples::{events_to_input, rgb_to_input};
use uavcast_model::serving::ServingInput;

use super::{Window, WindowSource};
use crate::error::Result;
use crate::frame::{FrameRef, event_crop};
use crate::optics::{Optics, resample_events, resample_rgb};

/// What the track's window feeds a shape head: the last detection's crop
/// and the track's size-class probabilities (each `None` when there is none).
#[derive(Clone, Copy)]
pub(super) struct TrackShape<'a> {
    pub crop: Option<&'a [f32]>,
    pub prior: Option<&'a [f32]>,
}

/// The batched model input of `windows` in the model's canonical camera
/// (`optics`: each window resampled to `crop_px`, pixel quantities scaled);
/// with a shape head, the track's window carries `track_shape`, every other
/// window none.
pub(super) fn serving_input(
    cfg: &ModelConfig,
    optics: Optics,
    counts: &[i8],
    frame: &FrameRef<'_>,
    windows: &[Window],
    track_shape: TrackShape<'_>,
) -> Result<ServingInput> {
    let mut input = ServingInput::default();
    if let Some(h) = &cfg.shape_head {
        let (p2, s) = (h.crop_px * h.crop_px, h.size_classes);
        for w in windows {
            let track = w.source == WindowSource::Track;
            match track_shape.crop.filter(|c| track && c.len() == p2) {
                Some(c) => input.shape_crop.extend_from_slice(c),
                None => input.shape_crop.extend(std::iter::repeat_n(0.0, p2)),
            }
            match track_shape.prior.filter(|p| track && p.len() == s) {
                Some(p) => {
                    input.size_prior.extend_from_slice(p);
                    input.size_prior_weight.push(1.0);
                }
                None => {
                    input.size_prior.extend(std::iter::repeat_n(1.0 / s as f32, s));
                    input.size_prior_weight.push(0.0);
                }
            }
        }
    }
    let s = cfg.crop_px;
    for w in windows {
        let rgb = resample_rgb(&frame.rgb_crop(w.rect), w.rect.width, s);
        input.rgb.extend(rgb_to_input(cfg, &rgb)?);
        let events = resample_events(&event_crop(counts, frame.width, w.rect), w.rect.width, s);
        input.event.extend(events_to_input(cfg, &events)?);
        input.crop_origin_px.push([w.rect.x as f32, w.rect.y as f32].map(|c| optics.to_canonical(c)));
        input.x2_orb.push(w.x2_orb.map(|c| optics.to_canonical(c)));
        input.track_time_s.push(w.track_time_s);
        input.pixel_ray.push(optics.ray_row(w.pixel_ray));
    }
    Ok(input)
}

