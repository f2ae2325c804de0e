//! API-key extractors: [`ClientKey`] for cameras and streams, [`AdminKey`]
//! for models. The key comes from `Authorization: Bearer <key>` or
//! `X-Api-Key: <key>`.

use axum::extract::FromRequestParts;
use axum::http::HeaderMap;
use axum::http::request::Parts;
use uavcast_store::{ApiKeyRecord, Role};

use crate::core::ForecastService;
use crate::error::ServiceError;

/// The presented key, from either header.
pub(crate) fn presented_key(headers: &HeaderMap) -> Option<&str> {
    if let Some(value) = headers.get(axum::http::header::AUTHORIZATION).and_then(|v| v.to_str().ok()) {
        let value = value.trim();
        return Some(value.strip_prefix("Bearer ").or_else(|| value.strip_prefix("bearer ")).unwrap_or(value).trim());
    }
    headers.get("x-api-key").and_then(|v| v.to_str().ok()).map(str::trim)
}

/// A request authenticated with at least role `client`.
pub struct ClientKey(pub ApiKeyRecord);
/// A request authenticated with role `admin`.
pub struct AdminKey(pub ApiKeyRecord);

impl FromRequestParts<ForecastService> for ClientKey {
    type Rejection = ServiceError;
    async fn from_request_parts(parts: &mut Parts, service: &ForecastService) -> Result<Self, ServiceError> {
        service.do_authenticate(presented_key(&parts.headers), Role::Client).await.map(Self)
    }
}

impl FromRequestParts<ForecastService> for AdminKey {
    type Rejection = ServiceError;
    async fn from_request_parts(parts: &mut Parts, service: &ForecastService) -> Result<Self, ServiceError> {
        service.do_authenticate(presented_key(&parts.headers), Role::Admin).await.map(Self)
    }
}
