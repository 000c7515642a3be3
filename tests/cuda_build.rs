//! The `cuda` cargo feature builds (scripts/build-cuda.sh, against the LLVM that
//! scripts/setup.sh --cuda lays out), and on a machine without an NVIDIA
//! driver refuses `--backend cuda` with an error that says what to do while the graph is
//! checked, before any node runs.
//! Without the LLVM laid out the test skips, unless `DESCRY_REQUIRE_CUDA_BUILD=1` (CI) makes
//! it fail. On a machine with a GPU, scripts/gpu-check.sh runs the backend instead.

mod common;

use std::path::PathBuf;
use std::process::Command;

/// Whether scripts/cuda/llvm-bundle.sh has laid out an LLVM for the build.
fn llvm_laid_out() -> bool {
    let Ok(entries) = std::fs::read_dir(common::tools_dir().join("llvm/tracel")) else { return false };
    entries.flatten().any(|e| e.path().join(".tracel-llvm-installed").is_file())
}

#[test]
fn the_cuda_feature_builds_and_refuses_cleanly_without_a_gpu() {
    if !llvm_laid_out() {
        assert!(
            std::env::var("DESCRY_REQUIRE_CUDA_BUILD").as_deref() != Ok("1"),
            "DESCRY_REQUIRE_CUDA_BUILD=1 but no LLVM is laid out for the `cuda` build: run scripts/setup.sh --cuda"
        );
        eprintln!("skipped: no LLVM laid out for the `cuda` build (scripts/setup.sh --cuda)");
        return;
    }
    // The build CI's prebuild makes too (its one definition is in the script): the `descry`
    // binary in a folder of its own; the script prints the binary's path last.
    let mut build = Command::new(common::repo().join("scripts/build-cuda.sh"));
    build.arg("--for-tests").current_dir(common::repo());
    // So that it finds what CI's prebuild has built.
    common::without_cargo_test_env(&mut build);
    let build = build.output().expect("scripts/build-cuda.sh starts");
    assert!(build.status.success(), "the `cuda` build failed:\n{}", common::text(&build));
    let stdout = String::from_utf8_lossy(&build.stdout);
    let bin = PathBuf::from(stdout.lines().last().unwrap_or_default().trim());
    assert!(bin.is_file(), "scripts/build-cuda.sh --for-tests named no binary:\n{}", common::text(&build));

    let has_gpu = Command::new("nvidia-smi").arg("-L").output().is_ok_and(|o| o.status.success());
    if has_gpu {
        eprintln!("a GPU is present: scripts/gpu-check.sh runs the backend; only the build is checked here");
        return;
    }
    let run_dir = tempfile::tempdir().unwrap();
    let run = Command::new(&bin)
        .args(["run", "graphs/train.yaml", "--backend", "cuda", "--no-progress", "--out"])
        .arg(run_dir.path().join("run"))
        .env("DESCRY_NO_CACHE", "1")
        .current_dir(common::repo())
        .output()
        .expect("descry starts");
    let text = common::text(&run);
    // Refused while the graph is checked: nothing ran, no run folder.
    assert_eq!(run.status.code(), Some(2), "{text}");
    assert!(!run_dir.path().join("run").exists(), "{text}");
    assert!(text.contains("backend `cuda`") && text.contains("or use backend `flex`"), "{text}");
    assert!(!text.contains("panicked"), "{text}");
}
