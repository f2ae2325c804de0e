//! `labels.csv`: one row per labelled camera frame, with the contract's
//! header exactly (`timestamp_ns,u,v,x,y,z,vx,vy,vz,ax,ay,az,score`).

use std::io::Write;

use crate::{LabelError, LabelRow};

/// The contract's header line (without the newline).
pub const CSV_HEADER: &str = "timestamp_ns,u,v,x,y,z,vx,vy,vz,ax,ay,az,score";

/// Writes the header and one line per row: the stamp as an integer, pixels
/// to 1/1000 px, metres to 0.1 mm, the score to 4 decimals.
pub fn write_labels_csv<W: Write>(rows: &[LabelRow], mut out: W) -> Result<(), LabelError> {
    writeln!(out, "{CSV_HEADER}")?;
    for r in rows {
        writeln!(
            out,
            "{},{:.3},{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
            r.timestamp_ns,
            r.pixel[0],
            r.pixel[1],
            r.position_in_rig_m[0],
            r.position_in_rig_m[1],
            r.position_in_rig_m[2],
            r.velocity_in_rig_mps[0],
            r.velocity_in_rig_mps[1],
            r.velocity_in_rig_mps[2],
            r.acceleration_in_rig_mps2[0],
            r.acceleration_in_rig_mps2[1],
            r.acceleration_in_rig_mps2[2],
            r.score
        )?;
    }
    out.flush()?;
    Ok(())
}
