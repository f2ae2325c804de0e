//! One CPU thread for candle's kernels in the commands that train
//! (`train`, `worker`), unless `RAYON_NUM_THREADS` is set: candle otherwise
//! sizes its gemm splits by the host's cores, and on the 2-core machine
//! shared with other jobs a detector step took 4–5× longer (measured: batch
//! 8, 1.24 s vs 0.27 s with one thread; `UAVCAST_BENCH_BATCHES=1 cargo bench
//! -p uavcast-model`).
//!
//! candle reads the count from the environment only, and setting the
//! environment in-process is `unsafe`, so the process replaces itself
//! (`exec`: same PID, so signals, exit status and `kill -9` behave as
//! before) with the variable set. If that is impossible it says so and goes
//! on with candle's default threads.

const CANDLE_THREADS: &str = "1";

/// Returns only when `RAYON_NUM_THREADS` is already set or the re-exec failed.
pub fn exec_with_candle_thread_limit(command: &str) {
    if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let exe = match std::env::current_exe() {
            Ok(exe) => exe,
            Err(e) => {
                eprintln!("{command}: cannot locate the executable to set RAYON_NUM_THREADS ({e}); training uses candle's default threads");
                return;
            }
        };
        let err = std::process::Command::new(&exe)
            .args(std::env::args_os().skip(1))
            .env("RAYON_NUM_THREADS", CANDLE_THREADS)
            .exec();
        eprintln!(
            "{command}: re-executing {} with RAYON_NUM_THREADS={CANDLE_THREADS} failed ({err}); training uses candle's default threads",
            exe.display()
        );
    }
    #[cfg(not(unix))]
    let _ = command;
}
