//! End-to-end tests across processes live in `tests/tests/`. This crate holds no production code;
//! its library only shares helpers between those tests.
#![warn(missing_docs)]

use std::path::PathBuf;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shared reference data (`../shared/reference` beside the repository).
pub fn reference_dir() -> PathBuf {
    workspace_root().join("../shared/reference")
}
