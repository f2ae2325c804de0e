//! The airframe catalogue: DJI spec-sheet dimensions (motor diagonal, prop
//! size, body size, gear), flight limits (horizontal speed capped at the
//! 15 m/s of the flight envelope, ascent, descent, tilt-limited
//! acceleration), body albedo, 905 nm reflectivity and 77 GHz radar
//! cross-section.

use crate::DroneType;

/// Numbers describing one airframe.
pub(crate) struct Airframe {
    pub diagonal: f64,
    pub prop_d: f64,
    pub body: [f64; 3],
    pub gear: Gear,
    pub limits: [f64; 4],
    pub body_albedo: [f32; 3],
    pub nir: f64,
    pub rcs: f64,
}

pub(crate) enum Gear {
    /// Folding arms, no gear (Mavic): the arms sit at mid body height.
    None,
    /// Two skids under the body (Phantom 4): depth below the body centre.
    Skids(f64),
    /// Two tall legs (M300): depth below the body centre.
    Legs(f64),
}

/// The published numbers of an airframe.
pub(crate) fn airframe(drone: DroneType) -> Airframe {
    // Sources: DJI spec sheets (diagonal, prop size, unfolded size, max
    // horizontal speed, ascent/descent speed). Accelerations: tilt-limited,
    // ~5 m/s² for the small airframes, less for the 6.3 kg M300.
    match drone {
        DroneType::Mavic2 => Airframe {
            diagonal: 0.354,
            prop_d: 0.22,
            body: [0.214, 0.091, 0.084],
            gear: Gear::None,
            limits: [15.0, 5.0, 3.0, 5.0],
            body_albedo: [0.10, 0.10, 0.11],
            nir: 0.14,
            rcs: 0.012,
        },
        DroneType::Mavic3 => Airframe {
            diagonal: 0.380,
            prop_d: 0.239,
            body: [0.221, 0.097, 0.095],
            gear: Gear::None,
            limits: [15.0, 8.0, 6.0, 5.0],
            body_albedo: [0.08, 0.08, 0.085],
            nir: 0.12,
            rcs: 0.015,
        },
        DroneType::Phantom4 => Airframe {
            diagonal: 0.350,
            prop_d: 0.24,
            body: [0.25, 0.19, 0.11],
            gear: Gear::Skids(0.13),
            limits: [15.0, 6.0, 4.0, 4.5],
            body_albedo: [0.70, 0.70, 0.70],
            nir: 0.55,
            rcs: 0.02,
        },
        DroneType::M300 => Airframe {
            diagonal: 0.895,
            prop_d: 0.533,
            body: [0.36, 0.30, 0.16],
            gear: Gear::Legs(0.30),
            limits: [15.0, 6.0, 5.0, 4.0],
            body_albedo: [0.06, 0.06, 0.065],
            nir: 0.10,
            rcs: 0.15,
        },
    }
}
