//! Where a result came from: the gradbed build (version, git commit, whether the tree
//! was dirty), the result schema's version, the SHA-256 of every input file, the
//! command line and the output paths. Every summary JSON carries one (`run --json`,
//! `compare --json`, the sweep's `.summary.json`), so results of two builds or two
//! inputs can be told apart.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The version of the result documents' shape (summary JSON, sweep lines, sweep
/// summary); raised when a field changes meaning or goes.
pub const RESULT_SCHEMA_VERSION: u32 = 1;

/// The crate's version.
pub const GRADBED_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git commit the binary was built from (`unknown` outside a checkout).
pub const GIT_COMMIT: &str = env!("GRADBED_GIT_COMMIT");

/// `true` if the tracked files differed from that commit at build time, `false` if
/// not, `unknown` outside a checkout.
pub const GIT_DIRTY: &str = env!("GRADBED_GIT_DIRTY");

/// An input file and its content's hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    /// The path as the run read it.
    pub path: String,
    /// SHA-256 of its bytes, lowercase hex (`unreadable` if it could not be read again).
    pub sha256: String,
}

/// A result's provenance.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// [`GRADBED_VERSION`].
    pub gradbed_version: String,
    /// [`GIT_COMMIT`].
    pub git_commit: String,
    /// [`GIT_DIRTY`].
    pub git_dirty: String,
    /// [`RESULT_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Every input file, in the order read, each once.
    pub inputs: Vec<InputFile>,
    /// The command line (empty for a library call).
    pub command_line: Vec<String>,
    /// The files written.
    pub outputs: Vec<String>,
}

/// SHA-256 of a file's bytes, lowercase hex.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    Ok(Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect())
}

impl Provenance {
    /// This build's provenance for a result read from `inputs` and written to
    /// `outputs` by `command_line`.
    pub fn new<'a>(
        inputs: impl IntoIterator<Item = &'a PathBuf>,
        command_line: Vec<String>,
        outputs: impl IntoIterator<Item = &'a Path>,
    ) -> Self {
        let mut seen = std::collections::HashSet::new();
        let inputs = inputs
            .into_iter()
            .filter(|p| seen.insert((*p).clone()))
            .map(|p| InputFile {
                path: p.display().to_string(),
                sha256: sha256_file(p).unwrap_or_else(|_| "unreadable".into()),
            })
            .collect();
        Self {
            gradbed_version: GRADBED_VERSION.into(),
            git_commit: GIT_COMMIT.into(),
            git_dirty: GIT_DIRTY.into(),
            schema_version: RESULT_SCHEMA_VERSION,
            inputs,
            command_line,
            outputs: outputs.into_iter().map(|p| p.display().to_string()).collect(),
        }
    }

    /// This process's command line.
    pub fn command_line() -> Vec<String> {
        std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect()
    }
}
