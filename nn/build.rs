//! With the `tch` feature: compiles `src/libtorch.cpp` (libtorch's native backward
//! kernels and a one-pass Adam step) against the libtorch that `torch-sys` found and links.
//! Without it: nothing.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "tch")]
    libtorch::compile();
}

#[cfg(feature = "tch")]
mod libtorch {
    use std::path::PathBuf;
    use std::process::Command;

    /// Builds and links the shim, or stops the build saying what is missing.
    pub fn compile() {
        println!("cargo:rerun-if-changed=src/libtorch.cpp");
        println!("cargo:rerun-if-env-changed=LIBTORCH_CXX11_ABI");
        let lib = std::env::var("DEP_TCH_LIBTORCH_LIB")
            .expect("torch-sys did not report its libtorch folder (DEP_TCH_LIBTORCH_LIB)");
        let root = PathBuf::from(&lib).parent().map(PathBuf::from).expect("libtorch's lib folder has a parent");
        let include = root.join("include");
        assert!(
            include.join("ATen").join("ATen.h").exists(),
            "libtorch headers not found under {}: the `tch` feature needs a libtorch with headers \
             (the torch 2.9 wheel has them)",
            include.display()
        );
        cc::Build::new()
            .cpp(true)
            .pic(true)
            .warnings(false)
            .include(&include)
            .include(include.join("torch/csrc/api/include"))
            .flag("-std=c++17")
            .flag(format!("-D_GLIBCXX_USE_CXX11_ABI={}", cxx11_abi()))
            .flag("-DGLOG_USE_GLOG_EXPORT")
            // Lets the Adam loop's square roots vectorise.
            .flag("-fno-math-errno")
            .opt_level(3)
            .file("src/libtorch.cpp")
            .compile("descry_libtorch");
    }

    /// The C++ ABI libtorch was built with: `LIBTORCH_CXX11_ABI` if set, else what the torch
    /// package says (when torch-sys took libtorch from Python), else 1 (torch-sys' default).
    fn cxx11_abi() -> String {
        if let Ok(abi) = std::env::var("LIBTORCH_CXX11_ABI") {
            return abi;
        }
        if std::env::var("LIBTORCH_USE_PYTORCH").is_ok() {
            let python = std::env::var("PYTHON_SYS_EXECUTABLE").unwrap_or_else(|_| "python3".into());
            let out =
                Command::new(python).args(["-c", "import torch; print(int(torch._C._GLIBCXX_USE_CXX11_ABI))"]).output();
            if let Ok(out) = out {
                if out.status.success() {
                    return String::from_utf8_lossy(&out.stdout).trim().to_string();
                }
            }
        }
        "1".into()
    }
}
