//! Typed values that flow between nodes.
//!
//! The framework knows value types only by name ([`ValueType`]); crates that define data
//! (frames, flow fields, models …) implement [`PortValue`] for their own types. A [`Value`]
//! is an `Arc`, so handing one output to several consumers never copies it.

use std::any::Any;
use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

/// The type of a port, compared by name when the graph is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ValueType {
    /// Short name used in messages and docs, e.g. `frames`.
    pub name: &'static str,
    /// One line on what a value of this type holds.
    pub doc: &'static str,
}

impl fmt::Display for ValueType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

/// Data that can sit on a port.
pub trait PortValue: Any + Send + Sync {
    /// The port type this value has.
    fn value_type(&self) -> ValueType;
    /// A one-line human summary (`12 frames 320×240`), recorded in `run.json`.
    fn summary(&self) -> String;
}

/// A [`PortValue`] whose type is known statically, so [`Value::get`] can downcast to it.
pub trait TypedValue: PortValue {
    /// The port type of every value of this Rust type.
    const TYPE: ValueType;
}

/// A shared, immutable value on a port.
#[derive(Clone)]
pub struct Value(Arc<dyn PortValue>);

impl Value {
    /// Wraps a value.
    pub fn new<T: PortValue>(v: T) -> Self {
        Value(Arc::new(v))
    }

    /// Wraps an already shared value.
    pub fn from_arc<T: PortValue>(v: Arc<T>) -> Self {
        Value(v)
    }

    /// The value's port type.
    pub fn value_type(&self) -> ValueType {
        self.0.value_type()
    }

    /// One-line summary.
    pub fn summary(&self) -> String {
        self.0.summary()
    }

    /// The value as `T`, if it is one.
    pub fn get<T: TypedValue>(&self) -> Option<&T> {
        let any: &dyn Any = self.0.as_ref();
        any.downcast_ref::<T>()
    }

    /// The value as a type-erased reference (plugins and generic code).
    pub fn as_port_value(&self) -> &dyn PortValue {
        self.0.as_ref()
    }
}

impl fmt::Debug for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Value({}: {})", self.value_type(), self.summary())
    }
}

/// Files written by a node (e.g. by `io.write_images`), in order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FileList {
    /// Absolute or run-relative paths of the files.
    pub paths: Vec<PathBuf>,
}

impl PortValue for FileList {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        match self.paths.first() {
            Some(p) => format!("{} files, first {}", self.paths.len(), p.display()),
            None => "0 files".into(),
        }
    }
}

impl TypedValue for FileList {
    const TYPE: ValueType = ValueType { name: "files", doc: "a list of files written to disk" };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downcasts_to_the_right_type_only() {
        let v = Value::new(FileList { paths: vec!["a.png".into()] });
        assert_eq!(v.value_type(), FileList::TYPE);
        assert_eq!(v.get::<FileList>().unwrap().paths.len(), 1);
        assert!(v.summary().starts_with("1 files"));
    }
}
