//! Cache keys: what a node's outputs are a function of.
//!
//! key(node) = SHA-256 over the cache format, descry's version, the operator's name,
//! version and fingerprint (plugins: a hash of their library or script), the params with
//! defaults filled in (canonical JSON, keys sorted), the node's seed when its operator uses
//! it ([`crate::BoundOperator::uses_seed`]; a seedless node's key is the same under any id
//! and graph seed, so a renamed or re-seeded graph finds it), the keys of the nodes
//! wired into each input port (with the producing port's name), and the content of every
//! file or folder a param names (so editing a video or a checkpoint changes the key).
//! Thread count, node timing and the run directory are not part of it: results do not
//! depend on them.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::validate::Plan;

/// Bumped when the key recipe or the entry layout changes so that an old entry could be
/// read as a new one. (Leaving the seed out of seedless nodes' keys needed no bump: no key
/// made before had that field sequence, so old entries of those nodes simply miss, and
/// seeded nodes, training among them, keep their keys.)
pub const FORMAT: u32 = 1;

/// A SHA-256 cache key.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CacheKey(pub [u8; 32]);

impl CacheKey {
    /// Lowercase hex, 64 characters.
    pub fn hex(&self) -> String {
        hex(&self.0)
    }

    /// Parses 64 hex characters.
    pub fn parse(s: &str) -> Option<CacheKey> {
        if s.len() != 64 {
            return None;
        }
        let mut out = [0u8; 32];
        for (i, b) in out.iter_mut().enumerate() {
            *b = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(CacheKey(out))
    }
}

impl fmt::Display for CacheKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

impl fmt::Debug for CacheKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CacheKey({})", &self.hex()[..12])
    }
}

/// Lowercase hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of `text`, as hex (a resolved graph's identity between a sweep and its runs).
pub fn text_sha256(text: &str) -> String {
    hex(&Sha256::digest(text.as_bytes()))
}

/// SHA-256 of a file's content, as hex.
pub fn file_sha256(path: &Path) -> std::io::Result<String> {
    // A FIFO or a device (a link to `/dev/zero`, say) is refused, never read: it could
    // block or never end.
    let mut f = crate::files::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

/// Keys of every node of `plan` whose key is wanted (`wanted[i]`), and of their ancestors;
/// `None` for the others and for nodes whose key cannot be made (a file a param names is
/// unreadable: the node itself will report that) and their descendants.
pub fn node_keys(plan: &Plan, wanted: &[bool]) -> Vec<Option<CacheKey>> {
    let n = plan.nodes.len();
    // A key needs the keys of all ancestors.
    let mut need = wanted.to_vec();
    let order = topo_order(plan);
    for &i in order.iter().rev() {
        if need[i] {
            for w in &plan.nodes[i].wires {
                need[w.from] = true;
            }
        }
    }
    let mut keys: Vec<Option<CacheKey>> = vec![None; n];
    for &i in &order {
        if !need[i] {
            continue;
        }
        keys[i] = node_key(plan, i, &keys, false);
    }
    keys
}

/// Keys of every node with its operator's growable params left out (see
/// [`crate::Operator::growable_params`]), its inputs' keys made the same way: two nodes of
/// two plans with the same extension key compute the same thing up to those params, so a
/// state one saved may seed the other (`descry run --extend`).
pub fn extension_keys(plan: &Plan) -> Vec<Option<CacheKey>> {
    let mut keys: Vec<Option<CacheKey>> = vec![None; plan.nodes.len()];
    for i in topo_order(plan) {
        keys[i] = node_key(plan, i, &keys, true);
    }
    keys
}

/// A node's params without its operator's growable ones.
pub fn fixed_params(node: &crate::validate::PlannedNode) -> serde_json::Value {
    let mut params = node.bound.params();
    if let serde_json::Value::Object(m) = &mut params {
        for name in node.op.growable_params() {
            m.remove(*name);
        }
    }
    params
}

/// Node indices with every producer before its consumers.
pub fn topo_order(plan: &Plan) -> Vec<usize> {
    match petgraph::algo::toposort(&plan.dag, None) {
        Ok(order) => order.into_iter().map(|ix| plan.dag[ix]).collect(),
        // Validation refuses cycles; file order is the fallback.
        Err(_) => (0..plan.nodes.len()).collect(),
    }
}

fn node_key(plan: &Plan, i: usize, keys: &[Option<CacheKey>], growable_out: bool) -> Option<CacheKey> {
    let node = &plan.nodes[i];
    let spec = node.op.spec();
    let mut h = Sha256::new();
    let mut field = |name: &str, value: &[u8]| {
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update((value.len() as u64).to_le_bytes());
        h.update(value);
    };
    field("format", &FORMAT.to_le_bytes());
    field("descry", env!("CARGO_PKG_VERSION").as_bytes());
    field("op", spec.name.as_bytes());
    field("op_version", &spec.version.to_le_bytes());
    field("fingerprint", node.op.fingerprint().unwrap_or_default().as_bytes());
    let params = if growable_out { fixed_params(node) } else { node.bound.params() };
    field("params", canonical_json(&params).as_bytes());
    if node.bound.uses_seed() {
        field("seed", &node.seed.to_le_bytes());
    }
    let mut wires: Vec<_> = node.wires.iter().collect();
    // Wires of one port keep their written order (list ports are ordered).
    wires.sort_by_key(|w| w.port);
    for w in wires {
        let from = keys[w.from]?;
        let from_port = &plan.nodes[w.from].op.spec().outputs[w.from_port].name;
        let port = &spec.inputs[w.port].name;
        field("input", format!("{port}<-{}.{from_port}", from.hex()).as_bytes());
    }
    let mut files = Vec::new();
    collect_paths(&params, &plan.spec.dir, &mut files);
    for (text, path) in files {
        let digest = path_digest(&path).ok()?;
        field("file", format!("{text}={digest}").as_bytes());
    }
    Some(CacheKey(h.finalize().into()))
}

/// JSON with object keys sorted at every level, so equal params always hash alike.
pub fn canonical_json(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            let inner: Vec<String> = keys
                .into_iter()
                .map(|k| format!("{}:{}", serde_json::Value::String(k.clone()), canonical_json(&m[k])))
                .collect();
            format!("{{{}}}", inner.join(","))
        }
        serde_json::Value::Array(a) => format!("[{}]", a.iter().map(canonical_json).collect::<Vec<_>>().join(",")),
        other => other.to_string(),
    }
}

/// Every string param that names an existing file or folder (relative to the graph's folder).
fn collect_paths(v: &serde_json::Value, base: &Path, out: &mut Vec<(String, PathBuf)>) {
    match v {
        serde_json::Value::String(s) if !s.is_empty() => {
            let p = Path::new(s);
            let path = if p.is_absolute() { p.to_path_buf() } else { base.join(p) };
            if path.exists() {
                out.push((s.clone(), path));
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| collect_paths(x, base, out)),
        serde_json::Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            for k in keys {
                collect_paths(&m[k], base, out);
            }
        }
        _ => {}
    }
}

/// Content digest of a file, or of a folder (names and contents of everything in it).
pub fn path_digest(path: &Path) -> std::io::Result<String> {
    if !path.is_dir() {
        return file_sha256(path);
    }
    let mut h = Sha256::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let mut entries: Vec<_> =
            std::fs::read_dir(path.join(&rel))?.map(|e| e.map(|e| e.file_name())).collect::<Result<_, _>>()?;
        entries.sort();
        for name in entries.into_iter().rev() {
            let child = rel.join(&name);
            let full = path.join(&child);
            if full.is_dir() {
                h.update(format!("d {}\n", child.display()).as_bytes());
                stack.push(child);
            } else {
                h.update(format!("f {} {}\n", child.display(), file_sha256(&full)?).as_bytes());
            }
        }
    }
    Ok(hex(&h.finalize()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_json_sorts_keys() {
        let a: serde_json::Value = serde_json::json!({"b": 1, "a": {"y": [1, 2], "x": "s"}});
        assert_eq!(canonical_json(&a), r#"{"a":{"x":"s","y":[1,2]},"b":1}"#);
        let key = CacheKey([0xab; 32]);
        assert_eq!(CacheKey::parse(&key.hex()), Some(key));
        assert_eq!(CacheKey::parse("zz"), None);
    }

    #[test]
    fn folder_digest_follows_names_and_contents() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        std::fs::write(dir.path().join("sub/a.txt"), "one").unwrap();
        let d1 = path_digest(dir.path()).unwrap();
        assert_eq!(d1, path_digest(dir.path()).unwrap());
        std::fs::write(dir.path().join("sub/a.txt"), "two").unwrap();
        let d2 = path_digest(dir.path()).unwrap();
        assert_ne!(d1, d2);
        std::fs::rename(dir.path().join("sub/a.txt"), dir.path().join("sub/b.txt")).unwrap();
        assert_ne!(d2, path_digest(dir.path()).unwrap());
    }
}
