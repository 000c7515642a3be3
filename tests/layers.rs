//! The workspace's crates form layers: each depends only on crates of a lower layer, so the
//! graph of their imports has no upward arrow and no loop (docs/ARCHITECTURE.md, "Crates").

use std::collections::BTreeMap;

/// Each workspace crate's layer, bottom up; the plugin examples sit on the plugin ABI alone.
const LAYERS: &[(&str, u32)] = &[
    ("descry-plugin", 0),
    ("descry-nn", 0),
    ("descry-graph", 1),
    ("descry-s3", 2),
    ("descry-vision", 2),
    ("descry-render", 3),
    ("descry-dataset", 3),
    ("descry-operators", 4),
    ("descry", 5),
    ("descry-xtask", 5),
    ("descry-flow-blockmatch", 1),
    ("descry-segment-colour", 1),
    ("descry-plugin-misbehave", 1),
];

#[test]
fn crates_depend_only_on_lower_layers() {
    let out = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let layer: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    let packages = meta["packages"].as_array().unwrap();
    let mut seen = Vec::new();
    for package in packages {
        let name = package["name"].as_str().unwrap();
        let own = *layer.get(name).unwrap_or_else(|| panic!("crate `{name}` has no layer in LAYERS: give it one"));
        seen.push(name);
        for dep in package["dependencies"].as_array().unwrap() {
            let dep_name = dep["name"].as_str().unwrap();
            let Some(&theirs) = layer.get(dep_name) else { continue };
            if dep["kind"].is_null() || dep["kind"] == "build" {
                assert!(theirs < own, "`{name}` (layer {own}) depends on `{dep_name}` (layer {theirs})");
            }
        }
    }
    assert_eq!(seen.len(), LAYERS.len(), "every layer entry is a workspace crate: {seen:?}");
    // The networks know nothing of graphs.
    let nn = packages.iter().find(|p| p["name"] == "descry-nn").unwrap();
    assert!(nn["dependencies"].as_array().unwrap().iter().all(|d| !d["name"].as_str().unwrap().starts_with("descry")));
}
