//! Captures the git commit and whether the working tree differs from it, for the
//! provenance every result carries (`src/provenance.rs`); "unknown" outside a git
//! checkout (e.g. a crate unpacked from a registry).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

fn main() {
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    let dirty = commit
        .as_ref()
        // Without optional locks, `git status` does not rewrite the index it is watched by.
        .and_then(|_| git(&["--no-optional-locks", "status", "--porcelain", "--untracked-files=no"]))
        .map(|s| if s.is_empty() { "false" } else { "true" });
    println!(
        "cargo:rustc-env=GRADBED_GIT_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
    println!("cargo:rustc-env=GRADBED_GIT_DIRTY={}", dirty.unwrap_or("unknown"));
    // A new commit, a staged change, or an edit to the sources. Git's own files are
    // watched only where they exist (a missing watched path would rebuild every time,
    // e.g. in an unpacked crate or a worktree, where `.git` is a file).
    for kind in ["HEAD", "index", "refs"] {
        if let Some(path) = git(&["rev-parse", "--git-path", kind]).filter(|p| std::path::Path::new(p).exists()) {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    for path in ["src", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={path}");
    }
}
