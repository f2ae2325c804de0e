//! The `api_keys` table: API keys with a role, stored hashed.
//!
//! A key reads `uavcast_<id>_<secret>`: `id` is 8 random bytes (16 hex
//! digits) used to find the row, `secret` 32 random bytes (64 hex digits).
//! Only SHA-256(secret) is stored. A plain, unsalted SHA-256 is the right
//! tool for a 256-bit random secret: there is nothing to brute-force that a
//! slow password hash would protect (password hashes are for low-entropy,
//! human-chosen secrets). The presented secret's hash is compared with the
//! stored one in constant time (`subtle`), so response timing reveals
//! nothing about the stored hash either.

use std::fmt;
use std::str::FromStr;

use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use crate::{Store, StoreError, now_ms, random_hex};

const PREFIX: &str = "uavcast_";

/// What a key may do. `client`: cameras and streams; `admin`: also models
/// and uploads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    Client,
    Admin,
}

impl Role {
    /// The role's name as stored and as the CLI spells it.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Client => "client",
            Self::Admin => "admin",
        }
    }

    /// True when a key with this role may do what `required` allows.
    pub fn allows(self, required: Role) -> bool {
        self >= required
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The text was not `client` or `admin`.
#[derive(Debug, thiserror::Error)]
#[error("unknown role `{0}`: expected `client` or `admin`")]
pub struct UnknownRole(pub String);

impl FromStr for Role {
    type Err = UnknownRole;
    fn from_str(s: &str) -> Result<Self, UnknownRole> {
        match s {
            "client" => Ok(Self::Client),
            "admin" => Ok(Self::Admin),
            other => Err(UnknownRole(other.to_owned())),
        }
    }
}

/// A stored key (never its secret).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ApiKeyRecord {
    pub id: String,
    pub role: Role,
    pub label: Option<String>,
    pub created_at_ms: i64,
}

#[derive(sqlx::FromRow)]
struct KeyRow {
    id: String,
    secret_sha256: Vec<u8>,
    role: String,
    label: Option<String>,
    created_at_ms: i64,
}

fn sha256(secret: &str) -> Vec<u8> {
    Sha256::digest(secret.as_bytes()).to_vec()
}

/// Creates a key with `role` and returns it in full; this is the only time
/// the key is visible (what `uavcast keys create --role admin` prints).
pub async fn create_api_key(store: &Store, role: Role) -> Result<String, StoreError> {
    store.create_api_key(role, None).await
}

/// The key record when `presented` is a valid, unrevoked key; `None` for
/// anything else (malformed, unknown id, wrong secret, revoked).
pub async fn authenticate(store: &Store, presented: &str) -> Result<Option<ApiKeyRecord>, StoreError> {
    let Some((id, secret)) = presented.strip_prefix(PREFIX).and_then(|rest| rest.split_once('_')) else {
        return Ok(None);
    };
    if id.len() != 16 || secret.len() != 64 {
        return Ok(None);
    }
    let row: Option<KeyRow> = sqlx::query_as(
        "SELECT id, secret_sha256, role, label, created_at_ms FROM api_keys WHERE id = ? AND revoked_at_ms IS NULL",
    )
    .bind(id)
    .fetch_optional(store.pool())
    .await?;
    let Some(row) = row else { return Ok(None) };
    let matches: bool = sha256(secret).ct_eq(&row.secret_sha256).into();
    if !matches {
        return Ok(None);
    }
    let role = row.role.parse().map_err(|e: UnknownRole| StoreError::Corrupt {
        what: "api_keys.role",
        key: row.id.clone(),
        problem: e.to_string(),
    })?;
    Ok(Some(ApiKeyRecord { id: row.id, role, label: row.label, created_at_ms: row.created_at_ms }))
}

impl Store {
    /// Creates a key with `role` and an optional label; returns the full key.
    pub async fn create_api_key(&self, role: Role, label: Option<&str>) -> Result<String, StoreError> {
        let id = random_hex(8);
        let secret = random_hex(32);
        sqlx::query("INSERT INTO api_keys (id, secret_sha256, role, label, created_at_ms) VALUES (?, ?, ?, ?, ?)")
            .bind(&id)
            .bind(sha256(&secret))
            .bind(role.as_str())
            .bind(label)
            .bind(now_ms())
            .execute(self.pool())
            .await
            .map_err(|e| StoreError::conflict_or(e, "api key", &id))?;
        Ok(format!("{PREFIX}{id}_{secret}"))
    }

    /// Every unrevoked key, oldest first.
    pub async fn list_api_keys(&self) -> Result<Vec<ApiKeyRecord>, StoreError> {
        let rows: Vec<KeyRow> = sqlx::query_as(
            "SELECT id, secret_sha256, role, label, created_at_ms FROM api_keys \
             WHERE revoked_at_ms IS NULL ORDER BY created_at_ms, id",
        )
        .fetch_all(self.pool())
        .await?;
        rows.into_iter()
            .map(|row| {
                let role = row.role.parse().map_err(|e: UnknownRole| StoreError::Corrupt {
                    what: "api_keys.role",
                    key: row.id.clone(),
                    problem: e.to_string(),
                })?;
                Ok(ApiKeyRecord { id: row.id, role, label: row.label, created_at_ms: row.created_at_ms })
            })
            .collect()
    }

    /// Revokes a key by id; `false` when no unrevoked key has that id.
    pub async fn revoke_api_key(&self, id: &str) -> Result<bool, StoreError> {
        let done = sqlx::query("UPDATE api_keys SET revoked_at_ms = ? WHERE id = ? AND revoked_at_ms IS NULL")
            .bind(now_ms())
            .bind(id)
            .execute(self.pool())
            .await?;
        Ok(done.rows_affected() > 0)
    }
}
