//! `uavcast.v1.Models` over the core's model operations. Role `admin`.

use tonic::{Request, Response, Status};
use uavcast_proto::v1 as pb;
use uavcast_store::Role;

use super::{authorize, status};
use crate::core::ForecastService;

pub(crate) struct ModelsGrpc {
    pub service: ForecastService,
}

#[tonic::async_trait]
impl pb::models_server::Models for ModelsGrpc {
    async fn list_models(&self, req: Request<pb::ListModelsRequest>) -> Result<Response<pb::ListModelsResponse>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let models = self.service.do_list_models().await.map_err(status)?;
        Ok(Response::new(pb::ListModelsResponse { models: models.into_iter().map(Into::into).collect() }))
    }

    async fn get_model(&self, req: Request<pb::GetModelRequest>) -> Result<Response<pb::Model>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let model = self.service.do_get_model(&req.get_ref().version).await.map_err(status)?;
        Ok(Response::new(model.into()))
    }

    async fn promote_model(&self, req: Request<pb::PromoteModelRequest>) -> Result<Response<pb::Model>, Status> {
        authorize(&self.service, req.metadata(), Role::Admin).await?;
        let model = self.service.do_promote_model(&req.get_ref().version).await.map_err(status)?;
        Ok(Response::new(model.into()))
    }
}
