//! The FMU as a package: the archive unpacked into a temporary folder, its
//! `modelDescription.xml` read, its co-simulation interface required, and its binary
//! for this machine found and loaded.

use std::path::Path;

use super::api::Binary;
use super::description::ModelDescription;

/// Unpacks `path` into a temporary folder and reads its model description.
pub(super) fn unpack(path: &Path) -> Result<(tempfile::TempDir, ModelDescription), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| format!("not an FMU (a zip archive): {e}"))?;
    let dir = tempfile::Builder::new()
        .prefix("gradbed-fmu")
        .tempdir()
        .map_err(|e| format!("cannot make a folder to unpack it into: {e}"))?;
    archive
        .extract(dir.path())
        .map_err(|e| format!("cannot unpack into {}: {e}", dir.path().display()))?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml"))
        .map_err(|e| format!("no readable modelDescription.xml at the archive's root: {e}"))?;
    let md = ModelDescription::parse(&xml)?;
    Ok((dir, md))
}

/// Why an FMU without a `<CoSimulation>` element is refused (FMI 2.0 and 3.0 alike),
/// naming the interfaces it does declare (`interfaces`, the elements' names).
pub(super) fn no_co_simulation(interfaces: &[&str]) -> String {
    let offered: Vec<&str> = interfaces
        .iter()
        .map(|i| match *i {
            "ModelExchange" => "model exchange",
            "ScheduledExecution" => "scheduled execution",
            other => other,
        })
        .collect();
    let what = match offered.as_slice() {
        [] => "declares no interface (no <ModelExchange>, <CoSimulation> or <ScheduledExecution>)".to_owned(),
        [one] => format!("offers {one} only (no <CoSimulation> in modelDescription.xml)"),
        many => format!(
            "offers {} only (no <CoSimulation> in modelDescription.xml)",
            many.join(" and ")
        ),
    };
    format!("{what}: gradbed steps co-simulation FMUs")
}

/// The platform folder under `binaries/` for this machine in FMI `version`
/// (FMI 2.0: `linux64`, `win64`, `darwin64`, ...; FMI 3.0: `x86_64-linux`, ...).
fn platform_folder(version: u8) -> Option<String> {
    use std::env::consts::{ARCH, OS};
    if version == 2 {
        let folder = match (OS, ARCH) {
            ("linux", "x86_64") => "linux64",
            ("linux", "x86") => "linux32",
            ("windows", "x86_64") => "win64",
            ("windows", "x86") => "win32",
            ("macos", "x86_64" | "aarch64") => "darwin64",
            _ => return None,
        };
        return Some(folder.to_owned());
    }
    let arch = match ARCH {
        "x86_64" | "aarch64" | "x86" => ARCH,
        "arm" => "aarch32",
        _ => return None,
    };
    let os = match OS {
        "linux" | "windows" => OS,
        "macos" => "darwin",
        _ => return None,
    };
    Some(format!("{arch}-{os}"))
}

/// Checks the FMU carries a binary for this machine, and loads it.
pub(super) fn load_binary(root: &Path, identifier: &str, version: u8) -> Result<Binary, String> {
    let folder = platform_folder(version).ok_or_else(|| {
        format!(
            "no FMI {version}.0 platform folder for this machine ({}-{})",
            std::env::consts::ARCH,
            std::env::consts::OS
        )
    })?;
    let relative = Path::new("binaries")
        .join(folder)
        .join(format!("{identifier}.{}", std::env::consts::DLL_EXTENSION));
    if !root.join(&relative).is_file() {
        let mut present: Vec<String> = std::fs::read_dir(root.join("binaries"))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        present.sort();
        let sources = root.join("sources").is_dir();
        return Err(format!(
            "has no binary for this machine ({}-{}): {} is missing from the archive (its binaries: {}{})",
            std::env::consts::ARCH,
            std::env::consts::OS,
            relative.display(),
            if present.is_empty() {
                "none".to_owned()
            } else {
                present.join(", ")
            },
            if sources {
                "; it has sources/: build it for this platform"
            } else {
                ""
            }
        ));
    }
    Binary::open(&root.join(&relative), version).map_err(|e| format!("cannot load {}: {e}", relative.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An FMU without co-simulation is refused naming what it does offer: scheduled
    /// execution alone (FMI 3.0) is not called model exchange.
    #[test]
    fn a_refusal_names_the_interfaces_offered() {
        let read = |body: &str| {
            let xml = format!(
                "<fmiModelDescription fmiVersion=\"3.0\" instantiationToken=\"t\">{body}</fmiModelDescription>"
            );
            let md = ModelDescription::parse(&xml).unwrap();
            assert!(md.co_simulation.is_none());
            no_co_simulation(&md.interfaces)
        };
        assert!(read("<ScheduledExecution modelIdentifier=\"m\"/>")
            .starts_with("offers scheduled execution only (no <CoSimulation>"));
        assert!(
            read("<ModelExchange modelIdentifier=\"m\"/>").starts_with("offers model exchange only (no <CoSimulation>")
        );
        assert!(
            read("<ModelExchange modelIdentifier=\"m\"/><ScheduledExecution modelIdentifier=\"m\"/>")
                .starts_with("offers model exchange and scheduled execution only")
        );
        assert!(read("").starts_with("declares no interface"));
    }
}
