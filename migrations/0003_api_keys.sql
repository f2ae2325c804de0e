-- API keys (issue 5). A key is `uavcast_<id>_<secret>`; only the SHA-256 of
-- the 32-byte random secret is stored, never the key itself.
CREATE TABLE api_keys (
    id            TEXT    PRIMARY KEY NOT NULL,  -- 16 hex digits, public part of the key
    secret_sha256 BLOB    NOT NULL,              -- SHA-256 of the secret's 64 hex digits
    role          TEXT    NOT NULL CHECK (role IN ('client', 'admin')),
    label         TEXT,
    created_at_ms BIGINT  NOT NULL,
    revoked_at_ms BIGINT
);
