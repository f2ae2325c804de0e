//! Airframe model tests: published sizes and ray hits.

use super::*;

#[test]
fn dimensions_match_the_published_sizes() {
    for (d, diag) in [
        (DroneType::Mavic2, 0.354),
        (DroneType::Mavic3, 0.38),
        (DroneType::Phantom4, 0.35),
        (DroneType::M300, 0.895),
    ] {
        let m = DroneModel::new(d);
        assert!((m.dims.diagonal_m - diag).abs() < 0.005);
        // every part lies inside the bounding sphere, and the span is the
        // motor diagonal plus one prop
        assert!(
            m.bounding_radius_m >= m.dims.span_m / 2.0 - 1e-9
                && m.bounding_radius_m < m.dims.span_m
        );
        assert!(
            m.dims.height_m > 0.08 && m.dims.height_m < 0.6,
            "{d}: height {}",
            m.dims.height_m
        );
    }
}

#[test]
fn rays_hit_the_body_and_see_rotors_first_from_above() {
    let m = DroneModel::new(DroneType::Mavic2);
    let down = m.trace(&Ray::new(Vector3::new(0.0, 0.0, 5.0), -Vector3::z()));
    let (t, n, kind) = down.opaque.unwrap();
    assert!((t - (5.0 - 0.042)).abs() < 1e-9 && n.z > 0.99 && kind == PartKind::Body);
    let motor = 0.354 / (2.0 * std::f64::consts::SQRT_2);
    let over_rotor = m.trace(&Ray::new(
        Vector3::new(motor + 0.07, motor, 5.0),
        -Vector3::z(),
    ));
    assert!(over_rotor.opaque.is_none() && over_rotor.rotor_count == 1);
    // seen from below, a Mavic 2 shows a few hundred cm² of solid parts
    let area = m.opaque_cross_section_m2(&Vector3::z(), 0.004);
    assert!((0.015..0.05).contains(&area), "{area}");
    let big = DroneModel::new(DroneType::M300).opaque_cross_section_m2(&Vector3::z(), 0.004);
    assert!(big > 3.0 * area, "{big} vs {area}");
}
