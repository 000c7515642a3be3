//! A plugin that misbehaves on purpose, for descry's refusal tests: `test.panic` panics,
//! `test.garbage` returns a buffer shorter than its size says. Features build variants
//! with a wrong ABI version (`wrong-abi`), without an entry point (`no-entry`), with an
//! operator named like a built-in (`shadow`: `flow.farneback`) and with a port of a type
//! plugins cannot exchange (`bad-port`).

use descry_plugin::{Buffer, Op, Port};

/// Panics when run.
pub struct Panic;

impl Op for Panic {
    fn name(&self) -> &str {
        "test.panic"
    }
    fn doc(&self) -> &str {
        "Panics (test plugin)."
    }
    fn inputs(&self) -> Vec<Port> {
        vec![Port::new("frames", "frames", "any frames")]
    }
    fn outputs(&self) -> Vec<Port> {
        vec![Port::new("frames", "frames", "never produced")]
    }
    fn run(&self, _: &serde_json::Value, _: &[Vec<Buffer>]) -> Result<Vec<Vec<Buffer>>, String> {
        panic!("deliberate panic in test.panic")
    }
}

/// Returns a malformed buffer.
pub struct Garbage;

impl Op for Garbage {
    fn name(&self) -> &str {
        "test.garbage"
    }
    fn doc(&self) -> &str {
        "Returns a 4×4 RGB frame holding 5 bytes (test plugin)."
    }
    fn inputs(&self) -> Vec<Port> {
        vec![Port::new("frames", "frames", "any frames")]
    }
    fn outputs(&self) -> Vec<Port> {
        vec![Port::new("frames", "frames", "a malformed frame")]
    }
    fn run(&self, _: &serde_json::Value, _: &[Vec<Buffer>]) -> Result<Vec<Vec<Buffer>>, String> {
        Ok(vec![vec![Buffer::u8(4, 4, 3, 0, vec![0; 5])]])
    }
}

/// A named operator with one port of the given type.
pub struct Named(&'static str, &'static str);

impl Op for Named {
    fn name(&self) -> &str {
        self.0
    }
    fn doc(&self) -> &str {
        "A name or port type descry must refuse (test plugin)."
    }
    fn inputs(&self) -> Vec<Port> {
        vec![Port::new("frames", self.1, "anything")]
    }
    fn outputs(&self) -> Vec<Port> {
        vec![Port::new("frames", "frames", "never produced")]
    }
    fn run(&self, _: &serde_json::Value, _: &[Vec<Buffer>]) -> Result<Vec<Vec<Buffer>>, String> {
        Err("never run".into())
    }
}

#[cfg(not(any(feature = "wrong-abi", feature = "no-entry", feature = "shadow", feature = "bad-port")))]
descry_plugin::export_plugin!(Panic, Garbage);

#[cfg(all(feature = "shadow", not(feature = "no-entry")))]
descry_plugin::export_plugin!(Named("flow.farneback", "frames"));

#[cfg(all(feature = "bad-port", not(feature = "no-entry")))]
descry_plugin::export_plugin!(Named("test.badport", "point-cloud"));

#[cfg(all(feature = "wrong-abi", not(feature = "no-entry")))]
mod wrong {
    use descry_plugin::abi::{RawList, RawPlugin, RawResult};
    use std::ffi::c_char;

    unsafe extern "C" fn run(_: u32, _: *const c_char, _: *const RawList, _: usize) -> RawResult {
        RawResult { ports: std::ptr::null(), count: 0, error: std::ptr::null(), owner: std::ptr::null_mut() }
    }
    unsafe extern "C" fn free(_: RawResult) {}

    struct Holder(RawPlugin);
    unsafe impl Sync for Holder {}
    static PLUGIN: Holder =
        Holder(RawPlugin { abi_version: 999, crate_version: c"9.9.9".as_ptr(), manifest: c"{}".as_ptr(), run, free });

    /// An entry point of a future ABI.
    #[no_mangle]
    pub extern "C" fn descry_plugin_entry_v1() -> *const RawPlugin {
        &PLUGIN.0
    }
}

/// Something to export when there is no entry point.
#[cfg(feature = "no-entry")]
#[no_mangle]
pub extern "C" fn not_a_descry_plugin() -> u32 {
    7
}
