//! `uavcast.v1.Forecast`: stream lifecycle, the bidirectional `Track` call
//! and the server-streaming `Subscribe`. Role `client`.
//!
//! `Track` answers every frame with one `TrackResponse`, in order. Errors
//! about a frame come back in-band (`TrackResponse.error`) and the call
//! goes on; errors about the call (unknown or closed stream, shutdown, a
//! missing `stream_id`) end it with a status. On shutdown the frame in hand
//! finishes and is answered first.

use std::pin::Pin;

use tokio::sync::{broadcast, mpsc};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use uavcast_proto::v1 as pb;
use uavcast_store::Role;

use super::{authorize, status};
use crate::core::ForecastService;
use crate::core::decode::FrameInput;
use crate::error::ServiceError;

pub(crate) struct ForecastGrpc {
    pub service: ForecastService,
}

type BoxStream<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send + 'static>>;

/// Whether an error from a frame ends the `Track` call.
fn ends_track(e: &ServiceError) -> bool {
    match e {
        ServiceError::StreamNotFound(_)
        | ServiceError::ShuttingDown
        | ServiceError::Unauthenticated(_)
        | ServiceError::PermissionDenied { .. } => true,
        ServiceError::InvalidRequest(_)
        | ServiceError::InvalidCalibration { .. }
        | ServiceError::CameraNotFound(_)
        | ServiceError::CameraExists(_)
        | ServiceError::ModelNotFound(_)
        | ServiceError::UploadNotFound(_)
        | ServiceError::JobNotFound(_)
        | ServiceError::UploadRejected { .. }
        | ServiceError::DuplicateTimestamp { .. }
        | ServiceError::OutOfOrderTimestamp { .. }
        | ServiceError::FrameSizeMismatch(_)
        | ServiceError::UndecodableImage(_)
        | ServiceError::UnsupportedFormat(_)
        | ServiceError::InvalidEvents(_)
        | ServiceError::PayloadTooLarge(_)
        | ServiceError::RequestTimeout(_)
        | ServiceError::EstimatorRejected(_)
        | ServiceError::TooManyStreams { .. }
        | ServiceError::Overloaded(_)
        | ServiceError::ModelUnavailable(_)
        | ServiceError::ModelLoadFailed { .. }
        | ServiceError::NoSuchRoute(_)
        | ServiceError::MethodNotAllowed(_)
        | ServiceError::EstimatorFailed(_)
        | ServiceError::Store(_)
        | ServiceError::Internal(_) => false,
    }
}

fn frame_error(timestamp_ns: i64, e: &ServiceError) -> pb::TrackResponse {
    let body = e.body();
    pb::TrackResponse {
        result: Some(pb::track_response::Result::Error(pb::FrameError {
            timestamp_ns,
            code: body.code,
            message: body.message,
        })),
    }
}

/// Runs one `Track` call: reads frames until the client ends, the stream is
/// gone or the server shuts down.
async fn run_track(service: ForecastService, mut inbound: Streaming<pb::TrackRequest>, tx: mpsc::Sender<Result<pb::TrackResponse, Status>>) {
    let stop = service.shutdown_signal();
    tokio::pin!(stop);
    let mut stream_id: Option<String> = None;
    loop {
        let message = tokio::select! {
            message = inbound.message() => message,
            () = &mut stop => {
                let _ = tx.send(Err(status(ServiceError::ShuttingDown))).await;
                return;
            }
        };
        let request = match message {
            Ok(Some(request)) => request,
            Ok(None) => return,
            Err(e) => {
                tracing::debug!(error = %e, "Track: client stream failed");
                return;
            }
        };
        match (&stream_id, request.stream_id.is_empty()) {
            (None, true) => {
                let e = ServiceError::InvalidRequest("the first TrackRequest must name its stream_id".into());
                let _ = tx.send(Err(status(e))).await;
                return;
            }
            (None, false) => stream_id = Some(request.stream_id.clone()),
            (Some(id), false) if *id != request.stream_id => {
                let e = ServiceError::InvalidRequest(format!(
                    "stream_id changed from `{id}` to `{}` within one Track call",
                    request.stream_id
                ));
                let _ = tx.send(Err(status(e))).await;
                return;
            }
            (Some(_), _) => {}
        }
        let id = stream_id.as_deref().unwrap_or_default();
        let response = match request.frame {
            None => frame_error(0, &ServiceError::InvalidRequest("TrackRequest.frame is missing".into())),
            Some(frame) => {
                let timestamp_ns = frame.timestamp_ns;
                let result = match FrameInput::try_from(frame) {
                    Ok(input) => service.do_submit_frame(id, input).await,
                    Err(e) => Err(e),
                };
                match result {
                    Ok(estimate) => pb::TrackResponse { result: Some(pb::track_response::Result::Estimate(estimate.into())) },
                    Err(e) if ends_track(&e) => {
                        let _ = tx.send(Err(status(e))).await;
                        return;
                    }
                    Err(e) => frame_error(timestamp_ns, &e),
                }
            }
        };
        if tx.send(Ok(response)).await.is_err() {
            return; // the client went away
        }
    }
}

/// Forwards a stream's estimates until it closes, the client leaves or the
/// server shuts down.
async fn run_subscribe(service: ForecastService, mut rx: broadcast::Receiver<crate::core::types::Estimate>, tx: mpsc::Sender<Result<pb::Estimate, Status>>) {
    let stop = service.shutdown_signal();
    tokio::pin!(stop);
    loop {
        tokio::select! {
            received = rx.recv() => match received {
                Ok(estimate) => {
                    if tx.send(Ok(estimate.into())).await.is_err() {
                        return;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(skipped)) => {
                    tracing::warn!(skipped, "Subscribe: slow subscriber skipped estimates");
                }
                Err(broadcast::error::RecvError::Closed) => return,
            },
            () = tx.closed() => return,
            () = &mut stop => return,
        }
    }
}

#[tonic::async_trait]
impl pb::forecast_server::Forecast for ForecastGrpc {
    async fn create_stream(&self, req: Request<pb::CreateStreamRequest>) -> Result<Response<pb::StreamInfo>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        let info = self.service.do_create_stream(&req.get_ref().camera_id).await.map_err(status)?;
        Ok(Response::new(info.into()))
    }

    async fn close_stream(&self, req: Request<pb::CloseStreamRequest>) -> Result<Response<pb::CloseStreamResponse>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        self.service.do_close_stream(&req.get_ref().stream_id).await.map_err(status)?;
        Ok(Response::new(pb::CloseStreamResponse {}))
    }

    type TrackStream = BoxStream<pb::TrackResponse>;

    async fn track(&self, req: Request<Streaming<pb::TrackRequest>>) -> Result<Response<Self::TrackStream>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        let (tx, rx) = mpsc::channel(4);
        tokio::spawn(run_track(self.service.clone(), req.into_inner(), tx));
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }

    type SubscribeStream = BoxStream<pb::Estimate>;

    async fn subscribe(&self, req: Request<pb::SubscribeRequest>) -> Result<Response<Self::SubscribeStream>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        let rx = self.service.do_subscribe(&req.get_ref().stream_id).map_err(status)?;
        let (tx, out) = mpsc::channel(16);
        tokio::spawn(run_subscribe(self.service.clone(), rx, tx));
        Ok(Response::new(Box::pin(ReceiverStream::new(out))))
    }
}
