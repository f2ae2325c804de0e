//! The crate's error type.

/// What can go wrong talking to the database.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// Opening the database file failed.
    #[error("cannot open database {url}: {source}")]
    Open {
        url: String,
        #[source]
        source: sqlx::Error,
    },
    /// Applying the migrations failed.
    #[error("database migration failed: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// A row with the same unique key already exists.
    #[error("{what} `{key}` already exists")]
    Conflict { what: &'static str, key: String },
    /// A stored value does not parse back (the database was edited by hand
    /// or written by an incompatible version).
    #[error("corrupt {what} in row `{key}`: {problem}")]
    Corrupt { what: &'static str, key: String, problem: String },
    /// The job's lease is held by someone else now (it expired and the job
    /// was re-claimed, or the job was finished): the write was not made.
    #[error("job `{0}`: the lease is lost (expired and re-claimed, or the job is finished)")]
    LeaseLost(String),
    /// An artefact key that is not a safe relative path.
    #[error("invalid artefact key `{0}`: expected `/`-separated segments of [A-Za-z0-9._-], no `.` or `..`")]
    InvalidArtifactKey(String),
    /// No artefact under the key.
    #[error("artefact `{0}` does not exist")]
    ArtifactMissing(String),
    /// Reading or writing an artefact failed.
    #[error("artefact `{key}`: {what}: {source}")]
    Artifact {
        key: String,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// Any other database error.
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
}

impl StoreError {
    /// Maps a unique-constraint violation to [`StoreError::Conflict`].
    pub(crate) fn conflict_or(source: sqlx::Error, what: &'static str, key: &str) -> Self {
        // `sqlx::Error` is non-exhaustive: test the one case of interest.
        if let sqlx::Error::Database(db) = &source
            && db.is_unique_violation()
        {
            return Self::Conflict { what, key: key.to_owned() };
        }
        Self::Database(source)
    }
}
