//! Building the example plugins for the tests.

use std::path::{Path, PathBuf};
use std::process::Command;

/// File extension of shared libraries here.
pub fn ext() -> &'static str {
    if cfg!(target_os = "macos") {
        "dylib"
    } else {
        "so"
    }
}

/// Builds `package` with `features` (in the tests' own profile and target folder, so that
/// `cargo test --release` finds it too) and copies its library to `lib<name>.<ext>` in a
/// folder of this test binary's own, so variants of one package (and other test binaries
/// building it) do not overwrite each other's copy.
pub fn build(package: &str, features: &str, name: &str) -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target = Path::new(env!("CARGO_BIN_EXE_descry")).parent().unwrap().to_path_buf();
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "-p", package]).current_dir(super::repo());
    super::without_cargo_test_env(&mut cmd);
    // The profile's folder is its name, but for the dev and test profiles' `debug`.
    if let Some(profile) = target.file_name().and_then(|n| n.to_str()).filter(|&p| p != "debug") {
        cmd.args(["--profile", profile]);
    }
    if !features.is_empty() {
        cmd.args(["--features", features]);
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "building {package}: {}", String::from_utf8_lossy(&out.stderr));
    let lib = target.join(format!("lib{}.{}", package.replace('-', "_"), ext()));
    let me = std::env::current_exe().unwrap();
    let dir = target.join("plugin-tests").join(me.file_stem().unwrap());
    std::fs::create_dir_all(&dir).unwrap();
    let copy = dir.join(format!("lib{name}.{}", ext()));
    std::fs::copy(&lib, &copy).unwrap();
    copy
}
