//! `uavcast.v1.Cameras` over the core's camera operations. Role `client`.

use tonic::{Request, Response, Status};
use uavcast_proto::v1 as pb;
use uavcast_store::Role;

use super::{authorize, status};
use crate::core::ForecastService;
use crate::core::cameras::CameraSpec;

pub(crate) struct CamerasGrpc {
    pub service: ForecastService,
}

#[tonic::async_trait]
impl pb::cameras_server::Cameras for CamerasGrpc {
    async fn register_camera(&self, req: Request<pb::RegisterCameraRequest>) -> Result<Response<pb::Camera>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        let spec = CameraSpec::try_from(req.into_inner()).map_err(status)?;
        let camera = self.service.do_register_camera(spec).await.map_err(status)?;
        Ok(Response::new(camera.into()))
    }

    async fn list_cameras(&self, req: Request<pb::ListCamerasRequest>) -> Result<Response<pb::ListCamerasResponse>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        let cameras = self.service.do_list_cameras().await.map_err(status)?;
        Ok(Response::new(pb::ListCamerasResponse { cameras: cameras.into_iter().map(Into::into).collect() }))
    }

    async fn get_camera(&self, req: Request<pb::GetCameraRequest>) -> Result<Response<pb::Camera>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        let camera = self.service.do_get_camera(&req.get_ref().camera_id).await.map_err(status)?;
        Ok(Response::new(camera.into()))
    }

    async fn delete_camera(&self, req: Request<pb::DeleteCameraRequest>) -> Result<Response<pb::DeleteCameraResponse>, Status> {
        authorize(&self.service, req.metadata(), Role::Client).await?;
        self.service.do_delete_camera(&req.get_ref().camera_id).await.map_err(status)?;
        Ok(Response::new(pb::DeleteCameraResponse {}))
    }
}
