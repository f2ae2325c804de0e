//! Compiles `uavcast/v1/uavcast.proto` with tonic-prost-build (needs `protoc`,
//! Debian `protobuf-compiler`) and writes the file descriptor set used by
//! gRPC reflection.
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("uavcast_descriptor.bin"))
        .compile_protos(&["uavcast/v1/uavcast.proto"], &["."])?;
    Ok(())
}
