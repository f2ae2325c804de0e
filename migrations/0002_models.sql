-- Trained models known to the service and which one is served (issue 5).
-- The worker (issue 6) registers rows here; the server promotes one.
CREATE TABLE models (
    version        TEXT    PRIMARY KEY NOT NULL, -- the manifest's model version
    model_dir      TEXT    NOT NULL,             -- directory with model.onnx + manifest.json
    metrics_json   TEXT    NOT NULL DEFAULT '{}',-- metrics.json of its evaluation
    created_at_ms  BIGINT  NOT NULL,
    promoted_at_ms BIGINT,                       -- last promotion, NULL if never
    is_active      INTEGER NOT NULL DEFAULT 0 CHECK (is_active IN (0, 1))
);
-- At most one active model.
CREATE UNIQUE INDEX models_single_active ON models (is_active) WHERE is_active = 1;
