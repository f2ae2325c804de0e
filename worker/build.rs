//! Records the git hash given at build time (`UAVCAST_GIT_HASH`) in the code version.
fn main() {
    println!("cargo:rerun-if-env-changed=UAVCAST_GIT_HASH");
}
