//! `uavcast project --camchain FILE`: stdin `{"points":[[x,y,z],...]}` in the
//! camera frame; stdout `{"pixels":[[u,v] or null,...],"jacobians":[[[du/dx,
//! du/dy,du/dz],[dv/dx,dv/dy,dv/dz]] or null,...]}`. A pixel (and its
//! Jacobian) is null when the point is not projectable or lands outside the
//! image.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::Context;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use uavcast_geometry::camchain;

#[derive(clap::Args, Debug)]
pub struct ProjectArgs {
    /// Kalibr camchain.yaml (omni + radtan).
    #[arg(long)]
    camchain: PathBuf,
}

#[derive(Deserialize)]
struct Request {
    points: Vec<[f64; 3]>,
}

#[derive(Serialize)]
struct Response {
    pixels: Vec<Option<[f64; 2]>>,
    jacobians: Vec<Option<[[f64; 3]; 2]>>,
}

pub fn run(args: &ProjectArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.camchain)
        .with_context(|| format!("reading camchain {}", args.camchain.display()))?;
    let camera = camchain::parse(&text).with_context(|| format!("camchain {}", args.camchain.display()))?.camera;
    let mut input = String::new();
    std::io::stdin().read_to_string(&mut input).context("reading stdin")?;
    let request: Request =
        serde_json::from_str(&input).context(r#"stdin: expected {"points":[[x,y,z],...]} (numbers, metres)"#)?;
    let mut response = Response { pixels: Vec::with_capacity(request.points.len()), jacobians: Vec::new() };
    for [x, y, z] in request.points {
        let p = Vector3::new(x, y, z);
        match camera.project(&p).zip(camera.jacobian(&p)) {
            Some((px, j)) => {
                response.pixels.push(Some([px.x, px.y]));
                response.jacobians.push(Some([[j[(0, 0)], j[(0, 1)], j[(0, 2)]], [j[(1, 0)], j[(1, 1)], j[(1, 2)]]]));
            }
            None => {
                response.pixels.push(None);
                response.jacobians.push(None);
            }
        }
    }
    let mut out = std::io::stdout().lock();
    serde_json::to_writer(&mut out, &response)?;
    writeln!(out)?;
    Ok(())
}
