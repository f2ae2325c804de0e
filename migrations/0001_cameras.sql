-- Cameras registered with the forecasting service (issue 5).
-- Portable SQL (SQLite today, PostgreSQL later): no SQLite-only functions;
-- timestamps are milliseconds since the Unix epoch written by the store crate.
CREATE TABLE cameras (
    id            TEXT    PRIMARY KEY NOT NULL,  -- `cam_` + 16 hex digits
    name          TEXT    NOT NULL UNIQUE,       -- operator-chosen label
    camchain_yaml TEXT    NOT NULL,              -- canonical one-camera Kalibr camchain
    t_rig_sensor  TEXT    NOT NULL,              -- JSON 4x4 row-major, p_rig = T * p_sensor
    created_at_ms BIGINT  NOT NULL
);
