//! Exploration run (ignored): prints what the labeller sees on one log.
mod common;

use uavcast_label::LabelConfig;
use uavcast_sim::DroneType;

#[test]
#[ignore]
fn explore() {
    let seed: u64 = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let secs: f64 = std::env::var("SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(6.0);
    let night = std::env::var("NIGHT").is_ok();
    let t0 = std::time::Instant::now();
    let log = common::sim_cached(std::path::Path::new("/tmp/uavcast_label_explore"), seed, secs, DroneType::Mavic2, night, false);
    eprintln!("sim {:?}, {} bytes", t0.elapsed(), log.bytes.len());
    let t0 = std::time::Instant::now();
    let out = common::label(&log, &LabelConfig { diagnostics: true, ..LabelConfig::default() });
    eprintln!("label {:?}", t0.elapsed());
    eprintln!("{:#?}", out.summary);
    let by: std::collections::HashMap<i64, &uavcast_sim::FrameTruth> = log.truth.frames.iter().map(|f| (f.timestamp_ns, f)).collect();
    for (i, r) in out.rows.iter().enumerate() {
        let t = by[&r.timestamp_ns];
        let e = t.pixel.map(|p| ((r.pixel[0] - p[0]).powi(2) + (r.pixel[1] - p[1]).powi(2)).sqrt()).unwrap_or(f64::NAN);
        let d = ((r.position_in_rig_m[0] - t.position_m[0]).powi(2) + (r.position_in_rig_m[1] - t.position_m[1]).powi(2) + (r.position_in_rig_m[2] - t.position_m[2]).powi(2)).sqrt();
        if i % 10 == 0 || e > 5.0 {
            eprintln!("{:.3}s px_err {e:.2} pos_err {d:.2} range {:.1} truth {:?} label {:?} ev {:?} sz {:.1}/{:?}", (r.timestamp_ns - log.truth.log_start_ns) as f64 * 1e-9, t.range_m, t.position_m.map(|x| (x * 10.0).round() / 10.0), r.position_in_rig_m.map(|x| (x * 10.0).round() / 10.0), r.evidence.map(|e| (e.source, e.offset_px)), r.projected_size_px, t.size_px);
        }
    }
    if let Some(d) = &out.diagnostics {
        for (dl, l, w) in &d.offset_profile {
            if (dl * 1000.0).round() as i64 % 20 == 0 || *l < d.offset_profile.iter().map(|x| x.1).fold(f64::INFINITY, f64::min) + 3.0 {
                eprintln!("delta {:.3} loss {l:.2} w_deg {:.2} {:.2} {:.2}", dl, w[0].to_degrees(), w[1].to_degrees(), w[2].to_degrees());
            }
        }
        eprintln!("cues {:?}", d.cues_per_frame);
        let by: std::collections::HashMap<i64, &uavcast_sim::FrameTruth> = log.truth.frames.iter().map(|f| (f.timestamp_ns, f)).collect();
        for (stamp, why) in &d.rejects {
            let t = by[stamp];
            eprintln!("reject {:.2} {why} truth visible {} unoccluded {:?}", (stamp - log.truth.log_start_ns) as f64 * 1e-9, t.visible, t.unoccluded_fraction.map(|x| (x * 100.0).round() / 100.0));
        }
    }
    {
        use nalgebra::{UnitQuaternion, Vector2, Vector3};
        let axis = Vector3::from(log.truth.camera.extrinsic_error_axis_in_camera);
        let e_true = UnitQuaternion::from_scaled_axis(axis * log.truth.camera.extrinsic_error_deg.to_radians());
        if let Some(r) = &out.summary.rotation_correction {
            let e_est = UnitQuaternion::from_scaled_axis(Vector3::from(r.axis_angle_rad));
            let d = (e_est * e_true.inverse()).scaled_axis();
            let mut ray = Vector3::zeros();
            for row in &out.rows {
                if let Some(l) = log.camera.lift(&Vector2::new(row.pixel[0], row.pixel[1])) {
                    ray += l.into_inner();
                }
            }
            let ray = ray.normalize();
            eprintln!("rotation residual {:?} deg, along the mean drone ray {:.3} deg, across {:.3} deg (sigma {:.3})", (d * 57.2958).as_slice(), d.dot(&ray).to_degrees(), (d - ray * d.dot(&ray)).norm().to_degrees(), r.sigma_deg);
        }
    }
    if let (Some(d), Some(r)) = (&out.diagnostics, &out.summary.rotation_correction) {
        use nalgebra::{UnitQuaternion, Vector3};
        use uavcast_label::align::{AlignParams, AlignProblem};
        let c = LabelConfig::default();
        let rot = c.max_rotation_error_deg.to_radians();
        let params = AlignParams {
            max_offset_s: c.max_clock_offset_s,
            grid_step_s: c.clock_grid_step_s.max(0.005),
            max_rotation_rad: rot,
            prior_rotation_rad: out.summary.edge_rotation.as_ref().map_or(Vector3::zeros(), |e| Vector3::from(e.axis_angle_rad)),
            prior_rotation_sigma_rad: if out.summary.edge_rotation.is_some() { c.edge_prior_sigma_deg.to_radians() } else { rot / 2.0 },
            correlated_frames: 1.0,
            prior_sigma_per_correlated_frame: false,
            grid_at_prior_rotation: out.summary.edge_rotation.is_some(),
            lambda: c.align_lambda,
            scale: c.x2_scale,
            loss_cap: c.align_loss_cap,
            profile_delta_loss: c.align_profile_delta_loss,
            min_profile_depth: c.align_min_profile_depth,
            min_frames: c.align_min_frames,
            min_motion_px: c.min_image_motion_px,
            light_offset_sigma_m: 0.0,
            size_fraction: 0.0,
        };
        let camera_from_rig = log.rig.camera.rig_from_camera.inverse();
        let problem = AlignProblem::new(&log.camera, camera_from_rig, &d.camera_times_s, &d.cues, &d.track, params);
        let axis = Vector3::from(log.truth.camera.extrinsic_error_axis_in_camera);
        let w_true = axis * log.truth.camera.extrinsic_error_deg.to_radians();
        let reference = out.summary.sensor_clocks.iter().find(|c| c.reference).unwrap();
        let st = log.truth.sensors.iter().find(|s| s.topic == reference.topic).unwrap();
        // sensor = camera + offset, and the reference clock is that sensor's.
        let delta_true = st.clock.offset_ns as f64 * 1e-9;
        let w_est = Vector3::from(r.axis_angle_rad);
        let delta_est = out.summary.camera_to_reference_ns as f64 * 1e-9;
        eprintln!("probe truth  w {:?} d {delta_true:.4}: {:?}", (w_true * 57.3).as_slice(), problem.total_loss(&w_true, delta_true));
        eprintln!("probe estim. w {:?} d {delta_est:.4}: {:?}", (w_est * 57.3).as_slice(), problem.total_loss(&w_est, delta_est));
        let _ = UnitQuaternion::<f64>::identity();
        for (name, w, dl) in [("truth", w_true, delta_true), ("estimate", w_est, delta_est)] {
            let m = problem.matches(&w, dl);
            let mut by: std::collections::BTreeMap<String, (usize, f64, f64)> = Default::default();
            for (_, src, loss, r) in &m {
                let e = by.entry(format!("{src:?}")).or_default();
                e.0 += 1;
                e.1 += loss;
                e.2 += r.norm();
            }
            eprintln!("matches at {name}: {:?}", by.iter().map(|(k, v)| (k.clone(), v.0, v.1 / v.0 as f64, v.2 / v.0 as f64)).collect::<Vec<_>>());
            if std::env::var("MATCHES").is_ok() {
                for (t, src, loss, r) in m.iter().step_by(5) {
                    eprintln!("  {name} t {t:.2} {src:?} loss {loss:.2} res {:.1},{:.1}", r.x, r.y);
                }
            }
        }
    }
    let f = common::figures(&log, &out);
    if let Some(e) = &out.summary.edge_rotation {
        use nalgebra::{UnitQuaternion, Vector3};
        let axis = Vector3::from(log.truth.camera.extrinsic_error_axis_in_camera);
        let e_true = UnitQuaternion::from_scaled_axis(axis * log.truth.camera.extrinsic_error_deg.to_radians());
        let e_edge = UnitQuaternion::from_scaled_axis(Vector3::from(e.axis_angle_rad));
        eprintln!("edge rotation error {:.3} deg (points {}, gain {:.2})", (e_edge * e_true.inverse()).angle().to_degrees(), out.summary.edge_points, out.summary.edge_score_gain);
    } else {
        eprintln!("edge rotation: none");
    }
    eprintln!("{f:#?}");
    let naive = common::label(&log, &LabelConfig { align: false, ..LabelConfig::default() });
    eprintln!("no-align {:#?}", common::figures(&log, &naive));
}
