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
