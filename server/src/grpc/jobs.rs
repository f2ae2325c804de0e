//! `uavcast.v1.Jobs` over the core's job and run operations. Role `admin`.
//! JSON-valued fields travel as JSON text; `WatchJob` polls the job row and
//! sends it whenever its state or progress changed, until it ends.

use std::pin::Pin;
use std::time::Duration;

use tokio_stream::Stream;
use tonic::{Request, Response, Status};
use uavcast_proto::v1 as pb;
use uavcast_store::Role;

use super::{authorize, status};
use crate::core::ForecastService;
use crate::core::job_types::{JobView, MetricDeltaView, RunComparison, RunFilter, RunSummary, RunView, SubmitJob};
use crate::error::ServiceError;

pub(crate) struct JobsGrpc {
    pub service: ForecastService,
}

/// How often `WatchJob` looks at the job.
const WATCH_POLL: Duration = Duration::from_millis(250);

impl From<JobView> for pb::Job {
    fn from(j: JobView) -> Self {
        Self {
            id: j.id,
            kind: j.kind,
            state: j.state,
            params_json: j.params.to_string(),
            upload_id: j.upload_id,
            attempts: j.attempts,
            max_attempts: j.max_attempts,
            stage: j.stage,
            percent: j.percent,
            message: j.message,
            cancel_requested: j.cancel_requested,
            lease_owner: j.lease_owner,
            error: j.error,
            created_at_ms: j.created_at_ms,
            started_at_ms: j.started_at_ms,
            finished_at_ms: j.finished_at_ms,
            updated_at_ms: j.updated_at_ms,
        }
    }
}

impl From<RunView> for pb::Run {
    fn from(r: RunView) -> Self {
        Self {
            job: Some(r.job.into()),
            code_version: r.code_version,
            inputs_json: r.inputs.to_string(),
            outputs_json: r.outputs.to_string(),
            metrics_json: r.metrics.to_string(),
            series_json: r.series.to_string(),
            logs_json: r.logs.to_string(),
            sweep_json: r.sweep.to_string(),
        }
    }
}

impl From<RunSummary> for pb::Run {
    fn from(r: RunSummary) -> Self {
        Self {
            job: Some(r.job.into()),
            code_version: r.code_version,
            inputs_json: r.inputs.to_string(),
            outputs_json: r.outputs.to_string(),
            metrics_json: r.metrics.to_string(),
            series_json: String::new(),
            logs_json: String::new(),
            sweep_json: String::new(),
        }
    }
}

impl From<RunComparison> for pb::RunComparison {
    fn from(c: RunComparison) -> Self {
        Self {
            a: c.a,
            b: c.b,
            metrics: c
                .metrics
                .into_iter()
                .map(|MetricDeltaView { path, a, b, delta }| pb::MetricDelta { path, a, b, delta })
                .collect(),
        }
    }
}

fn filter(r: pb::ListJobsRequest) -> RunFilter {
    RunFilter {
        kind: Some(r.kind),
        state: Some(r.state),
        upload_id: Some(r.upload_id),
        since_ms: r.since_ms,
        model_version: Some(r.model_version),
        limit: r.limit,
    }
}

fn submit_request(r: pb::SubmitJobRequest) -> Result<SubmitJob, ServiceError> {
    let params = if r.params_json.trim().is_empty() {
        serde_json::json!({})
    } else {
        serde_json::from_str(&r.params_json)
            .map_err(|e| ServiceError::InvalidRequest(format!("params_json: not JSON: {e}")))?
    };
    Ok(SubmitJob { kind: r.kind, upload_id: r.upload_id, params, max_attempts: r.max_attempts })
}

type JobStream = Pin<Box<dyn Stream<Item = Result<pb::Job, Status>> + Send>>;

#[tonic::async_trait]
impl pb::jobs_server::Jobs for JobsGrpc {
    async fn submit_job(&self, req: Request<pb::SubmitJobRequest>) -> Result<Response<pb::Job>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let submit = submit_request(req.into_inner()).map_err(status)?;
        Ok(Response::new(self.service.do_submit_job(submit).await.map_err(status)?.into()))
    }

    async fn list_jobs(&self, req: Request<pb::ListJobsRequest>) -> Result<Response<pb::ListJobsResponse>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let jobs = self.service.do_list_jobs(&filter(req.into_inner())).await.map_err(status)?;
        Ok(Response::new(pb::ListJobsResponse { jobs: jobs.into_iter().map(Into::into).collect() }))
    }

    async fn get_job(&self, req: Request<pb::GetJobRequest>) -> Result<Response<pb::Job>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        Ok(Response::new(self.service.do_get_job(&req.get_ref().job_id).await.map_err(status)?.into()))
    }

    async fn cancel_job(&self, req: Request<pb::CancelJobRequest>) -> Result<Response<pb::Job>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        Ok(Response::new(self.service.do_cancel_job(&req.get_ref().job_id).await.map_err(status)?.into()))
    }

    type WatchJobStream = JobStream;

    async fn watch_job(&self, req: Request<pb::GetJobRequest>) -> Result<Response<Self::WatchJobStream>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let id = req.into_inner().job_id;
        let first = self.service.do_get_job(&id).await.map_err(status)?;
        let service = self.service.clone();
        let (tx, rx) = tokio::sync::mpsc::channel::<Result<pb::Job, Status>>(8);
        tokio::spawn(async move {
            let stop = service.shutdown_signal();
            tokio::pin!(stop);
            let mut last: Option<(String, String, u64, String, u32)> = None;
            let mut job = first;
            loop {
                let key = (job.state.clone(), job.stage.clone(), job.percent.to_bits(), job.message.clone(), job.attempts);
                let terminal = matches!(job.state.as_str(), "succeeded" | "failed" | "cancelled");
                if last.as_ref() != Some(&key) {
                    last = Some(key);
                    if tx.send(Ok(job.into())).await.is_err() {
                        return;
                    }
                }
                if terminal {
                    return;
                }
                tokio::select! {
                    () = tokio::time::sleep(WATCH_POLL) => {}
                    () = &mut stop => {
                        let _ = tx.send(Err(Status::unavailable("the server is shutting down"))).await;
                        return;
                    }
                    () = tx.closed() => return,
                }
                job = match service.do_get_job(&id).await {
                    Ok(j) => j,
                    Err(e) => {
                        let _ = tx.send(Err(status(e))).await;
                        return;
                    }
                };
            }
        });
        Ok(Response::new(Box::pin(tokio_stream::wrappers::ReceiverStream::new(rx))))
    }

    async fn get_run(&self, req: Request<pb::GetRunRequest>) -> Result<Response<pb::Run>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        Ok(Response::new(self.service.do_get_run(&req.get_ref().job_id).await.map_err(status)?.into()))
    }

    async fn list_runs(&self, req: Request<pb::ListJobsRequest>) -> Result<Response<pb::ListRunsResponse>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let runs = self.service.do_list_runs(&filter(req.into_inner())).await.map_err(status)?;
        Ok(Response::new(pb::ListRunsResponse { runs: runs.into_iter().map(Into::into).collect() }))
    }

    async fn compare_runs(&self, req: Request<pb::CompareRunsRequest>) -> Result<Response<pb::RunComparison>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let r = req.get_ref();
        Ok(Response::new(self.service.do_compare_runs(&r.a, &r.b).await.map_err(status)?.into()))
    }
}
