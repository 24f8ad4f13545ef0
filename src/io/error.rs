//! The error type of the output module: every variant names the file.

use std::path::{Path, PathBuf};

/// An output error, always naming the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An operating-system I/O error (create, write, fsync, rename, …).
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An error reported by the HDF5 library.
    #[error("{}: HDF5: {source}", path.display())]
    Hdf5 {
        path: PathBuf,
        #[source]
        source: ::hdf5::Error,
    },
    /// The data handed to a writer is inconsistent (e.g. a field of the wrong
    /// length); nothing was written under the final name.
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
}

impl IoError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn hdf5(path: &Path, source: ::hdf5::Error) -> Self {
        IoError::Hdf5 {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> Self {
        IoError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Io { path, .. }
            | IoError::Hdf5 { path, .. }
            | IoError::Invalid { path, .. } => path,
        }
    }
}

/// Result alias of the output module.
pub type Result<T> = std::result::Result<T, IoError>;
