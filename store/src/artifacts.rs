//! [`ArtifactStore`]: where uploaded logs, label files, models and metrics
//! live, by key (`uploads/upl_…/log.mcap`, `jobs/job_…/labels.csv`). The
//! database holds keys, never paths. [`LocalArtifacts`] keeps them under a
//! directory (the data dir); an `object_store` (S3-compatible) implementation
//! can replace it for the scale-out path, downloading to a local cache in
//! [`ArtifactStore::local_path`]. Methods block (file I/O): async callers
//! use `spawn_blocking`.

use std::fmt::Debug;
use std::path::{Path, PathBuf};

use crate::StoreError;

/// Artefacts by key. Keys are relative, `/`-separated, made of
/// `[A-Za-z0-9._-]` segments, none of them `.` or `..`.
pub trait ArtifactStore: Send + Sync + Debug {
    /// A local file holding the artefact, for readers that need `Seek`.
    fn local_path(&self, key: &str) -> Result<PathBuf, StoreError>;
    /// Stores a file under `key`, consuming it (a rename when possible).
    fn put_file(&self, key: &str, file: &Path) -> Result<(), StoreError>;
    /// Stores bytes under `key` (written to a temporary file, then renamed).
    fn put_bytes(&self, key: &str, bytes: &[u8]) -> Result<(), StoreError>;
    fn get_bytes(&self, key: &str) -> Result<Vec<u8>, StoreError>;
    fn exists(&self, key: &str) -> Result<bool, StoreError>;
    /// Deletes `key` and anything under it (`key` may be a prefix); a
    /// missing key is not an error.
    fn delete(&self, key: &str) -> Result<(), StoreError>;
    /// A directory for temporary files on the same file system as the
    /// artefacts (so that `put_file` is a rename).
    fn staging_dir(&self) -> Result<PathBuf, StoreError>;
}

/// Checks an artefact key (see [`ArtifactStore`]).
pub fn check_key(key: &str) -> Result<(), StoreError> {
    let ok = !key.is_empty()
        && key.len() <= 512
        && key.split('/').all(|seg| {
            !seg.is_empty() && seg != "." && seg != ".." && seg.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
        });
    if ok { Ok(()) } else { Err(StoreError::InvalidArtifactKey(key.to_owned())) }
}

/// Artefacts as files under a root directory.
#[derive(Clone, Debug)]
pub struct LocalArtifacts {
    root: PathBuf,
}

impl LocalArtifacts {
    /// Artefacts under `root` (created on first write).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn path(&self, key: &str) -> Result<PathBuf, StoreError> {
        check_key(key)?;
        Ok(self.root.join(key))
    }
}

fn io<'a>(key: &'a str, what: &'static str) -> impl FnOnce(std::io::Error) -> StoreError + 'a {
    move |source| StoreError::Artifact { key: key.to_owned(), what, source }
}

fn parent_dir(key: &str, path: &Path) -> Result<(), StoreError> {
    match path.parent() {
        Some(parent) => std::fs::create_dir_all(parent).map_err(io(key, "creating its directory")),
        None => Ok(()),
    }
}

impl ArtifactStore for LocalArtifacts {
    fn local_path(&self, key: &str) -> Result<PathBuf, StoreError> {
        let path = self.path(key)?;
        if !path.is_file() {
            return Err(StoreError::ArtifactMissing(key.to_owned()));
        }
        Ok(path)
    }

    fn put_file(&self, key: &str, file: &Path) -> Result<(), StoreError> {
        let path = self.path(key)?;
        parent_dir(key, &path)?;
        if std::fs::rename(file, &path).is_err() {
            std::fs::copy(file, &path).map_err(io(key, "copying"))?;
            std::fs::remove_file(file).map_err(io(key, "removing the source"))?;
        }
        Ok(())
    }

    fn put_bytes(&self, key: &str, bytes: &[u8]) -> Result<(), StoreError> {
        let path = self.path(key)?;
        parent_dir(key, &path)?;
        let tmp = path.with_extension(format!("tmp-{}", crate::random_hex(4)));
        std::fs::write(&tmp, bytes).map_err(io(key, "writing"))?;
        std::fs::rename(&tmp, &path).map_err(io(key, "renaming into place"))
    }

    fn get_bytes(&self, key: &str) -> Result<Vec<u8>, StoreError> {
        let path = self.path(key)?;
        std::fs::read(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound { StoreError::ArtifactMissing(key.to_owned()) } else { io(key, "reading")(e) }
        })
    }

    fn exists(&self, key: &str) -> Result<bool, StoreError> {
        Ok(self.path(key)?.exists())
    }

    fn delete(&self, key: &str) -> Result<(), StoreError> {
        let path = self.path(key)?;
        let result = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        match result {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(key, "deleting")(e)),
            Ok(()) | Err(_) => Ok(()),
        }
    }

    fn staging_dir(&self) -> Result<PathBuf, StoreError> {
        let dir = self.root.join(".staging");
        std::fs::create_dir_all(&dir).map_err(io(".staging", "creating"))?;
        Ok(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_checked_and_files_round_trip() {
        for bad in ["", "/abs", "a/../b", "a//b", "a/./b", "sp ace", "x/"] {
            assert!(check_key(bad).is_err(), "{bad}");
        }
        let dir = tempfile::tempdir().unwrap();
        let store = LocalArtifacts::new(dir.path());
        store.put_bytes("jobs/job_1/metrics.json", b"{}").unwrap();
        assert_eq!(store.get_bytes("jobs/job_1/metrics.json").unwrap(), b"{}");
        let tmp = store.staging_dir().unwrap().join("x");
        std::fs::write(&tmp, b"log").unwrap();
        store.put_file("uploads/u/log.mcap", &tmp).unwrap();
        assert!(!tmp.exists());
        assert!(store.local_path("uploads/u/log.mcap").unwrap().is_file());
        store.delete("uploads/u").unwrap();
        assert!(matches!(store.local_path("uploads/u/log.mcap"), Err(StoreError::ArtifactMissing(_))));
        store.delete("uploads/u").unwrap();
    }
}
