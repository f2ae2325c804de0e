//! `estimates.csv`: one row per evaluated camera frame, exactly the
//! contract's header; every field but `timestamp_ns,detected` is empty when
//! `detected` is 0. `sK` is the forecast's σ as the estimator reports it
//! (see [`crate::online`]).

use std::io::Write;

use crate::error::{EstimatorError, Result};
use crate::online::Estimate;

/// The contract's header line.
pub const ESTIMATES_HEADER: &str = "timestamp_ns,detected,u,v,x,y,z,vx,vy,vz,x1,y1,z1,s1,x2,y2,z2,s2,x3,y3,z3,s3,x4,y4,z4,s4,x5,y5,z5,s5";

/// Horizons of the `xK..sK` columns, seconds.
pub const CSV_HORIZONS_S: [f64; 5] = [1.0, 2.0, 3.0, 4.0, 5.0];

fn io(e: std::io::Error) -> EstimatorError {
    EstimatorError::Io { what: "estimates.csv", source: e }
}

/// One CSV line (no newline) for `e`.
pub fn estimate_line(e: &Estimate) -> String {
    let fields = 30;
    let mut cols: Vec<String> = Vec::with_capacity(fields);
    cols.push(e.timestamp_ns.to_string());
    let (Some(b), Some(p), Some(v)) = (e.pixel_box.filter(|_| e.detected), e.position_m, e.velocity_mps) else {
        cols.push("0".into());
        cols.resize(fields, String::new());
        return cols.join(",");
    };
    cols.push("1".into());
    cols.extend([b.cx, b.cy].iter().chain(&p).chain(&v).map(|x| x.to_string()));
    for h in CSV_HORIZONS_S {
        match e.forecasts.iter().find(|f| (f.horizon_s - h).abs() < 1e-6) {
            Some(f) => cols.extend(f.position_m.iter().chain(std::iter::once(&f.sigma_m)).map(|x| x.to_string())),
            None => cols.extend(std::iter::repeat_n(String::new(), 4)),
        }
    }
    cols.join(",")
}

/// Writes the header and one row per estimate.
pub fn write_estimates_csv<W: Write>(estimates: &[Estimate], mut out: W) -> Result<()> {
    writeln!(out, "{ESTIMATES_HEADER}").map_err(io)?;
    for e in estimates {
        writeln!(out, "{}", estimate_line(e)).map_err(io)?;
    }
    out.flush().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::online::{DetectedBox, ForecastOut, WindowSource};

    #[test]
    fn rows_have_thirty_fields_and_are_empty_when_not_detected() {
        let detected = Estimate {
            timestamp_ns: 5,
            detected: true,
            pixel_box: Some(DetectedBox { cx: 1.5, cy: 2.0, w: 3.0, h: 3.0, score: 0.9 }),
            position_m: Some([1.0, 2.0, 3.0]),
            velocity_mps: Some([0.0, -1.0, 0.5]),
            forecasts: (1..=5)
                .map(|k| ForecastOut { horizon_s: k as f64, position_m: [k as f64, 0.0, 0.0], sigma_m: 0.25 * k as f64, head_sigma_m: 0.1, ..Default::default() })
                .collect(),
            source: Some(WindowSource::Track),
            windows: 1,
        };
        let missed = Estimate { detected: false, pixel_box: None, position_m: None, velocity_mps: None, forecasts: vec![], ..detected.clone() };
        let mut buf = Vec::new();
        write_estimates_csv(&[detected, missed], &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], ESTIMATES_HEADER);
        assert_eq!(lines[0].split(',').count(), 30);
        assert_eq!(lines[1], "5,1,1.5,2,1,2,3,0,-1,0.5,1,0,0,0.25,2,0,0,0.5,3,0,0,0.75,4,0,0,1,5,0,0,1.25");
        assert_eq!(lines[2], format!("5,0{}", ",".repeat(28)));
    }
}
