//! `uavcast jobs …`: the job queue and runs from the command line, on the
//! same database as `uavcast serve` and `uavcast worker` (uploads go through
//! `POST /v1/uploads`). `watch` shows a progress bar on a terminal and a
//! line per change otherwise, and exits non-zero unless the job succeeded.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use uavcast_worker::{WorkerConfig, ops};
use uavcast_worker::store::{JobFilter, JobKind, JobRecord, JobState};

use crate::progress::Progress;

/// Where the database is (as `uavcast serve` / `uavcast worker` have it).
#[derive(clap::Args, Debug, Clone)]
pub struct StoreArgs {
    /// Directory of the service's state, shared with `uavcast serve` and `uavcast worker`.
    #[arg(long, env = "UAVCAST_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    /// SQLite database file [default: <data-dir>/uavcast.sqlite3].
    #[arg(long, env = "UAVCAST_DATABASE")]
    pub database: Option<PathBuf>,
}

#[derive(clap::Args, Debug, Clone)]
pub struct ListArgs {
    /// `label`, `train`, `evaluate`, `pipeline` or `sweep`.
    #[arg(long)]
    kind: Option<String>,
    /// `queued`, `running`, `succeeded`, `failed` or `cancelled`.
    #[arg(long)]
    state: Option<String>,
    /// Only jobs on this upload.
    #[arg(long)]
    upload: Option<String>,
    /// Only jobs created at or after this time, ms since the epoch.
    #[arg(long)]
    since_ms: Option<i64>,
    /// Most rows.
    #[arg(long, default_value_t = 50)]
    limit: u32,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Subcommand, Debug)]
pub enum JobsCommand {
    /// Enqueue a job on an upload.
    Submit {
        /// `label`, `train`, `evaluate`, `pipeline` or `sweep`.
        #[arg(long)]
        kind: String,
        /// The upload (`upl_…`, from `POST /v1/uploads`).
        #[arg(long)]
        upload: String,
        /// Parameters as JSON, e.g. '{"from_scratch": true, "training": {"model": "tiny", "steps": 50}}'.
        #[arg(long, default_value = "{}")]
        params: String,
        /// Attempts before the job fails for good.
        #[arg(long)]
        max_attempts: Option<u32>,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// List jobs, newest first.
    List {
        #[command(flatten)]
        filter: ListArgs,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// Show one job and its progress (JSON).
    Show {
        job_id: String,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// Follow a job's progress until it ends (a progress bar on a terminal).
    Watch {
        job_id: String,
        /// Poll period, ms.
        #[arg(long, default_value_t = 500)]
        poll_ms: u64,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// Request cancellation of a job.
    Cancel {
        job_id: String,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// A job's run: code version, inputs, outputs, metrics, series, logs (JSON).
    Run {
        job_id: String,
        /// Log lines to include.
        #[arg(long, default_value_t = 200)]
        log_lines: u32,
        #[command(flatten)]
        store: StoreArgs,
    },
    /// Every numeric metric of two runs side by side (`b − a`).
    Compare {
        a: String,
        b: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        store: StoreArgs,
    },
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().context("starting the tokio runtime")
}

async fn open(store: &StoreArgs) -> anyhow::Result<uavcast_worker::store::Store> {
    let config = WorkerConfig { data_dir: store.data_dir.clone(), database: store.database.clone(), ..WorkerConfig::default() };
    let path = config.database_path();
    if !path.is_file() {
        anyhow::bail!("no database at {} (start `uavcast serve` or `uavcast worker` with the same --data-dir first)", path.display());
    }
    uavcast_worker::open_store(&config).await.with_context(|| format!("opening {}", path.display()))
}

/// A job as JSON (the REST `JobView` fields).
pub fn job_json(j: &JobRecord) -> serde_json::Value {
    serde_json::json!({
        "id": j.id, "kind": j.kind.as_str(), "state": j.state.as_str(), "params": j.params,
        "upload_id": j.upload_id, "attempts": j.attempts, "max_attempts": j.max_attempts,
        "stage": j.progress.stage, "percent": j.progress.percent, "message": j.progress.message,
        "cancel_requested": j.cancel_requested, "lease_owner": j.lease_owner, "error": j.error,
        "created_at_ms": j.created_at_ms, "started_at_ms": j.started_at_ms, "finished_at_ms": j.finished_at_ms,
        "updated_at_ms": j.updated_at_ms,
    })
}

fn print_json(v: &impl serde::Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

fn parse_kind(k: &str) -> anyhow::Result<JobKind> {
    k.parse().map_err(|e: String| anyhow::anyhow!("--kind: {e}"))
}

pub fn run(command: JobsCommand) -> anyhow::Result<()> {
    runtime()?.block_on(async move {
        match command {
            JobsCommand::Submit { kind, upload, params, max_attempts, store } => {
                let kind = parse_kind(&kind)?;
                let params: serde_json::Value = serde_json::from_str(&params).context("--params: not JSON")?;
                let store = open(&store).await?;
                let job = ops::submit_job(&store, kind, &upload, params, max_attempts).await?;
                eprintln!("uavcast: queued {} job {}", job.kind, job.id);
                println!("{}", job.id);
            }
            JobsCommand::List { filter, store } => {
                let f = JobFilter {
                    kind: filter.kind.as_deref().map(parse_kind).transpose()?,
                    state: filter.state.as_deref().map(|s| s.parse::<JobState>().map_err(|e| anyhow::anyhow!("--state: {e}"))).transpose()?,
                    upload_id: filter.upload,
                    since_ms: filter.since_ms,
                    limit: filter.limit,
                };
                let store = open(&store).await?;
                let jobs = ops::list_jobs(&store, &f).await?;
                if filter.json {
                    print_json(&jobs.iter().map(job_json).collect::<Vec<_>>())?;
                } else {
                    println!("{:<21} {:<9} {:<10} {:>6} {:<10} {:>3}  MESSAGE", "JOB", "KIND", "STATE", "PCT", "STAGE", "TRY");
                    for j in &jobs {
                        let msg = j.error.as_deref().filter(|_| j.state == JobState::Failed).unwrap_or(&j.progress.message);
                        println!(
                            "{:<21} {:<9} {:<10} {:>5.1}% {:<10} {:>3}  {msg}",
                            j.id, j.kind.as_str(), j.state.as_str(), j.progress.percent, j.progress.stage, j.attempts
                        );
                    }
                }
            }
            JobsCommand::Show { job_id, store } => {
                let store = open(&store).await?;
                print_json(&job_json(&ops::job_status(&store, &job_id).await?))?;
            }
            JobsCommand::Watch { job_id, poll_ms, store } => {
                let store = open(&store).await?;
                let end = watch(&store, &job_id, Duration::from_millis(poll_ms.max(50))).await?;
                match end.state {
                    JobState::Succeeded => eprintln!("uavcast: job {} succeeded", end.id),
                    other @ (JobState::Queued | JobState::Running | JobState::Failed | JobState::Cancelled) => anyhow::bail!("job {} ended {other}: {}", end.id, end.error.as_deref().unwrap_or(&end.progress.message)),
                }
            }
            JobsCommand::Cancel { job_id, store } => {
                let store = open(&store).await?;
                print_json(&job_json(&ops::cancel_job(&store, &job_id).await?))?;
            }
            JobsCommand::Run { job_id, log_lines, store } => {
                let store = open(&store).await?;
                print_json(&ops::run_report(&store, &job_id, log_lines).await?)?;
            }
            JobsCommand::Compare { a, b, json, store } => {
                let store = open(&store).await?;
                let deltas = ops::compare_runs(&store, &a, &b).await?;
                if json {
                    print_json(&deltas)?;
                } else {
                    let f = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |x| format!("{x:.4}"));
                    println!("{:<60} {:>12} {:>12} {:>12}", "METRIC", "A", "B", "B - A");
                    for d in &deltas {
                        println!("{:<60} {:>12} {:>12} {:>12}", d.path, f(d.a), f(d.b), f(d.delta));
                    }
                }
            }
        }
        anyhow::Ok(())
    })
}

/// Follows the job until it ends: a bar on a terminal, else a line per change.
async fn watch(store: &uavcast_worker::store::Store, job_id: &str, poll: Duration) -> anyhow::Result<JobRecord> {
    let mut bar = std::io::stderr().is_terminal().then(|| Progress::new("job"));
    let mut last = None;
    loop {
        let job = ops::job_status(store, job_id).await?;
        let key = (job.state, job.progress.stage.clone(), job.progress.message.clone(), (job.progress.percent * 10.0) as i64);
        if last.as_ref() != Some(&key) {
            match &mut bar {
                Some(b) => b.update(job.progress.percent / 100.0, &format!("[{}] {}: {}", job.state, job.progress.stage, job.progress.message)),
                None => eprintln!(
                    "job {}: {} {:>5.1}% {} {}",
                    job.id, job.state, job.progress.percent, job.progress.stage, job.progress.message
                ),
            }
            last = Some(key);
        }
        if job.state.is_terminal() {
            if let Some(b) = bar.take() {
                b.finish();
            }
            return Ok(job);
        }
        tokio::time::sleep(poll).await;
    }
}
