//! The Python package (`python/`, its own Cargo workspace so that this one needs no Python)
//! carries the workspace's version and binds the crates of this workspace by path.

use std::path::Path;

#[test]
fn the_python_package_has_the_workspace_version() {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python/Cargo.toml");
    let text = std::fs::read_to_string(&manifest).expect("python/Cargo.toml");
    let version = (text.lines())
        .find_map(|l| l.strip_prefix("version = \""))
        .and_then(|v| v.strip_suffix('"'))
        .expect("a version line");
    assert_eq!(version, env!("CARGO_PKG_VERSION"), "{}", manifest.display());
    let pyproject = manifest.with_file_name("pyproject.toml");
    let text = std::fs::read_to_string(&pyproject).expect("python/pyproject.toml");
    assert!(
        text.contains("dynamic = [\"version\"]"),
        "{}: the version comes from Cargo.toml",
        pyproject.display()
    );
}
