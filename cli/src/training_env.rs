//! The process environment of the commands that train (`train`, `worker`):
//! one CPU thread for candle's kernels, and glibc's allocator told to keep
//! the memory a training step frees for the next one.
//!
//! - **`RAYON_NUM_THREADS=1`** unless set: candle otherwise sizes its gemm
//!   splits by the host's cores, and on the 2-core machine shared with
//!   other jobs a detector step took 4–5× longer (measured: batch 8, 1.24 s
//!   vs 0.27 s with one thread; `UAVCAST_BENCH_BATCHES=1 cargo bench -p
//!   uavcast-model`).
//! - **`GLIBC_TUNABLES`** (unless set) with a fixed 32 MiB mmap threshold
//!   and a 64 MiB trim threshold. A candle forward allocates and frees its
//!   intermediates op by op; with glibc's sliding thresholds the freed
//!   memory went back to the kernel and was faulted in again (`perf` on the
//!   stage-2 probes: page faults and unmapping about a quarter of the
//!   samples). Measured on model A's command (pipeline/estimator/RESULTS.md,
//!   session 30), with the inference graph of `uavcast-model`: system time
//!   376 → 19 s, the stage-2 probes on two model copies 125 → 53 s, wall
//!   26:04 → 25:41; stage 1's step is unchanged (360 ms; 336–400 from run to
//!   run), and `model.onnx` is byte-identical (the arithmetic is the same).
//!   The model bench's short runs gain more (a detector step at batch 8
//!   265 → 172–185 ms over its first four steps).
//!
//! candle and glibc read these from the environment only (glibc at
//! start-up), and setting the environment in-process is `unsafe`, so the
//! process replaces itself (`exec`: same PID, so signals, exit status and
//! `kill -9` behave as before) with the variables set. If that is
//! impossible it says so and goes on as it is.

const CANDLE_THREADS: &str = "1";
const MALLOC_TUNABLES: &str = "glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=67108864";

/// What to add to the environment: none when both are set already (by the
/// user, or by the re-exec).
fn missing(rayon: Option<&std::ffi::OsStr>, tunables: Option<&std::ffi::OsStr>) -> Vec<(&'static str, &'static str)> {
    let mut out = Vec::new();
    if rayon.is_none() {
        out.push(("RAYON_NUM_THREADS", CANDLE_THREADS));
    }
    if tunables.is_none() {
        out.push(("GLIBC_TUNABLES", MALLOC_TUNABLES));
    }
    out
}

/// Returns only when both variables are already set or the re-exec failed.
pub fn exec_with_training_env(command: &str) {
    let add = missing(std::env::var_os("RAYON_NUM_THREADS").as_deref(), std::env::var_os("GLIBC_TUNABLES").as_deref());
    if add.is_empty() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let names = add.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
        let exe = match std::env::current_exe() {
            Ok(exe) => exe,
            Err(e) => {
                eprintln!("{command}: cannot locate the executable to set {names} ({e}); training goes on without");
                return;
            }
        };
        let err = std::process::Command::new(&exe).args(std::env::args_os().skip(1)).envs(add.iter().copied()).exec();
        eprintln!("{command}: re-executing {} with {names} failed ({err}); training goes on without", exe.display());
    }
    #[cfg(not(unix))]
    let _ = command;
}

#[cfg(test)]
mod tests {
    use std::ffi::OsStr;

    use super::missing;

    /// The user's values are kept, and once both are set nothing is added,
    /// so the re-exec cannot repeat.
    #[test]
    fn only_unset_variables_are_added() {
        let all: Vec<&str> = missing(None, None).iter().map(|(k, _)| *k).collect();
        assert_eq!(all, ["RAYON_NUM_THREADS", "GLIBC_TUNABLES"]);
        let user = Some(OsStr::new("2"));
        assert_eq!(missing(user, None).iter().map(|(k, _)| *k).collect::<Vec<_>>(), ["GLIBC_TUNABLES"]);
        assert_eq!(missing(None, Some(OsStr::new("glibc.malloc.arena_max=2"))).iter().map(|(k, _)| *k).collect::<Vec<_>>(), ["RAYON_NUM_THREADS"]);
        assert!(missing(user, Some(OsStr::new(""))).is_empty());
    }
}
