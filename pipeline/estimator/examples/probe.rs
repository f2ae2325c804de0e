use std::time::Instant;
fn main() {
    let secs: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(4.0);
    let seed: u64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let cfg = uavcast_sim::SimConfig { seed, duration_s: secs, ..Default::default() };
    let t = Instant::now();
    let mut log = std::io::Cursor::new(Vec::new());
    let out = uavcast_sim::simulate(&cfg, &mut log).unwrap();
    println!("sim {secs}s: {:.1}s, {} bytes", t.elapsed().as_secs_f64(), log.get_ref().len());
    let vis = out.truth.frames.iter().filter(|f| f.visible).count();
    let near = out.truth.frames.iter().filter(|f| f.visible && f.range_m < 50.0).count();
    println!("frames {} visible {} within50 {}", out.truth.frames.len(), vis, near);
    for f in out.truth.frames.iter().step_by(30) { println!("  t {} range {:.1} px {:?} size {:?}", f.timestamp_ns, f.range_m, f.pixel, f.size_px); }
    let rig = uavcast_geometry::Rig::from_yaml(&out.rig_yaml).unwrap();
    let cam = uavcast_geometry::camchain::parse(&out.camchain_yaml).unwrap().camera;
    let t = Instant::now();
    let lab = uavcast_label::label_log_bytes(log.get_ref(), &rig, &cam, &uavcast_label::LabelConfig::default(), &mut |_| {}).unwrap();
    println!("label: {:.1}s, {} rows of {} frames\n{:?}", t.elapsed().as_secs_f64(), lab.rows.len(), lab.summary.frames, lab.summary);
    let mut errs = Vec::new();
    for r in &lab.rows {
        if let Some(f) = out.truth.frames.iter().find(|f| f.timestamp_ns == r.timestamp_ns) {
            if let Some(p) = f.pixel { errs.push(((r.pixel[0]-p[0]).hypot(r.pixel[1]-p[1]), r.projected_size_px, f.size_px.unwrap_or(0.0))); }
        }
    }
    errs.sort_by(|a, b| a.0.total_cmp(&b.0));
    if !errs.is_empty() { println!("label px err p50 {:.2} p90 {:.2}; sizes label/true {:?}", errs[errs.len()/2].0, errs[errs.len()*9/10].0, &errs[errs.len()/2]); }
}
