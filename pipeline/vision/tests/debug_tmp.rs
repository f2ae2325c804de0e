use uavcast_vision::GrayView;
use uavcast_vision::orb::{Descriptor, Orb, OrbConfig};
#[test]
fn dbg() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference");
    let img = image::open(dir.join("textured_320x240.png")).unwrap().to_luma8();
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("opencv_orb_reference.json")).unwrap()).unwrap();
    let cv = doc["base"].as_array().unwrap();
    let f = Orb::new(OrbConfig::default()).unwrap().detect_and_compute(GrayView::from(&img)).unwrap();
    let mut bits = [0usize; 256];
    let mut per_oct = [[0usize;2];8];
    for (k, d) in f.keypoints().iter().zip(f.descriptors()) {
        let c = cv.iter().find(|c| (c[0].as_f64().unwrap() as f32 - k.x).abs() < 1e-3 && (c[1].as_f64().unwrap() as f32 - k.y).abs() < 1e-3 && c[5].as_u64().unwrap() as u8 == k.octave).unwrap();
        let hex = c[6].as_str().unwrap();
        let mut b = [0u8;32];
        for i in 0..32 { b[i] = u8::from_str_radix(&hex[2*i..2*i+2],16).unwrap(); }
        let cd = Descriptor::from_bytes(b);
        let dist = d.distance(&cd);
        per_oct[k.octave as usize][0] += dist as usize; per_oct[k.octave as usize][1] += 1;
        for i in 0..256 { if d.bit(i) != cd.bit(i) { bits[i] += 1; } }
    }
    let mut v: Vec<(usize,usize)> = bits.iter().copied().enumerate().filter(|x| x.1>0).collect();
    v.sort_by_key(|x| std::cmp::Reverse(x.1));
    println!("bits {:?}", &v[..v.len().min(40)]);
    println!("per octave {:?}", per_oct);
}
