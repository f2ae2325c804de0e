-- Uploads, the job queue, runs and their metrics (issue 6).
-- Portable SQL (SQLite today, PostgreSQL later): no SQLite-only functions;
-- timestamps are milliseconds since the Unix epoch written by the store
-- crate; ids are text written by the store crate (no autoincrement).

-- A validated log upload: the MCAP log, its rig.yaml and camchain.yaml, as
-- artefacts (keys of the artefact store), with their SHA-256 digests.
CREATE TABLE uploads (
    id               TEXT    PRIMARY KEY NOT NULL,  -- `upl_` + 16 hex digits
    name             TEXT    NOT NULL,              -- the client's file name, informative
    log_key          TEXT    NOT NULL,
    log_sha256       TEXT    NOT NULL,
    log_bytes        BIGINT  NOT NULL,
    rig_key          TEXT    NOT NULL,
    rig_sha256       TEXT    NOT NULL,
    camchain_key     TEXT    NOT NULL,
    camchain_sha256  TEXT    NOT NULL,
    channels_json    TEXT    NOT NULL,              -- [{topic, schema_name, message_count}]
    created_at_ms    BIGINT  NOT NULL
);

-- The queue. A job is claimed atomically (UPDATE ... RETURNING; PostgreSQL:
-- FOR UPDATE SKIP LOCKED) by setting a fresh lease token; every later write
-- of the worker names that token, so a worker that lost its lease cannot
-- write any more.
CREATE TABLE jobs (
    id                TEXT    PRIMARY KEY NOT NULL, -- `job_` + 16 hex digits
    kind              TEXT    NOT NULL CHECK (kind IN ('label', 'train', 'evaluate', 'pipeline', 'sweep')),
    state             TEXT    NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    params_json       TEXT    NOT NULL,
    upload_id         TEXT    REFERENCES uploads (id),
    attempts          INTEGER NOT NULL DEFAULT 0,   -- claims so far
    max_attempts      INTEGER NOT NULL,
    run_after_ms      BIGINT  NOT NULL,             -- not claimed before (back-off)
    lease_owner       TEXT,                         -- worker id holding the lease
    lease_token       TEXT,                         -- fencing token of the current claim
    lease_expires_ms  BIGINT,
    cancel_requested  INTEGER NOT NULL DEFAULT 0 CHECK (cancel_requested IN (0, 1)),
    stage             TEXT    NOT NULL DEFAULT '',
    percent           DOUBLE PRECISION NOT NULL DEFAULT 0,
    message           TEXT    NOT NULL DEFAULT '',
    checkpoint_json   TEXT    NOT NULL DEFAULT '{}',-- completed steps and their outputs
    error             TEXT,                         -- why it failed (last attempt)
    created_at_ms     BIGINT  NOT NULL,
    started_at_ms     BIGINT,
    finished_at_ms    BIGINT,
    updated_at_ms     BIGINT  NOT NULL
);
CREATE INDEX jobs_by_state ON jobs (state, run_after_ms);
CREATE INDEX jobs_by_created ON jobs (created_at_ms);

-- What a job ran with and produced (one row per job, filled as it runs).
CREATE TABLE runs (
    job_id            TEXT    PRIMARY KEY NOT NULL REFERENCES jobs (id),
    code_version      TEXT    NOT NULL,             -- crate version + git hash (or `unknown`)
    inputs_json       TEXT    NOT NULL DEFAULT '{}',-- input digests
    outputs_json      TEXT    NOT NULL DEFAULT '{}',-- artefact keys, model version
    metrics_json      TEXT    NOT NULL DEFAULT '{}',-- metrics.json of the run (or step summaries)
    updated_at_ms     BIGINT  NOT NULL
);

-- Scalar series of a run (loss curves, per-setting sweep values): one value
-- per (series, step); a retried step overwrites instead of duplicating.
CREATE TABLE run_series (
    job_id   TEXT             NOT NULL REFERENCES jobs (id),
    series   TEXT             NOT NULL,
    step     BIGINT           NOT NULL,
    value    DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (job_id, series, step)
);

-- Log lines of a run, ordered by (at_ms, seq); seq is unique per job.
CREATE TABLE run_logs (
    job_id   TEXT    NOT NULL REFERENCES jobs (id),
    seq      BIGINT  NOT NULL,
    at_ms    BIGINT  NOT NULL,
    level    TEXT    NOT NULL,
    message  TEXT    NOT NULL,
    PRIMARY KEY (job_id, seq)
);

-- A sweep's settings and each one's metrics; (job_id, idx) is unique, so a
-- setting finished before a crash is neither lost nor recorded twice.
CREATE TABLE sweep_points (
    job_id        TEXT    NOT NULL REFERENCES jobs (id),
    idx           INTEGER NOT NULL,
    params_json   TEXT    NOT NULL,
    metrics_json  TEXT    NOT NULL,
    created_at_ms BIGINT  NOT NULL,
    PRIMARY KEY (job_id, idx)
);

-- Evaluations of registered models, keyed by the digest of the evaluation
-- logs, so two models are compared only on the same logs.
CREATE TABLE model_evaluations (
    version       TEXT    NOT NULL REFERENCES models (version),
    eval_key      TEXT    NOT NULL,                 -- SHA-256 over the sorted log digests
    metrics_json  TEXT    NOT NULL,
    job_id        TEXT,
    created_at_ms BIGINT  NOT NULL,
    PRIMARY KEY (version, eval_key)
);
