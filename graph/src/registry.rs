//! The operator registry: built-ins and plugins register here; graphs look ops up by name.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::codec::{Codecs, ValueCodec};
use crate::operator::{Operator, Typed, TypedOperator};

/// Why an operator could not be registered.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RegistryError {
    /// The name is taken.
    #[error("operator `{name}` from {new} collides with the one from {existing}")]
    Duplicate {
        /// The operator name.
        name: String,
        /// Provider of the registered operator.
        existing: String,
        /// Provider of the rejected one.
        new: String,
    },
    /// The name is not `family.name`.
    #[error("operator name `{0}` must look like `family.name` (lowercase letters, digits, `_`)")]
    BadName(String),
}

/// Operators by name, and the cache codecs of value types.
#[derive(Clone, Default)]
pub struct Registry {
    ops: BTreeMap<String, Arc<dyn Operator>>,
    codecs: Codecs,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Registry::default()
    }

    /// Adds an operator; refuses duplicates and malformed names.
    pub fn register(&mut self, op: Arc<dyn Operator>) -> Result<(), RegistryError> {
        let spec = op.spec();
        if !valid_name(&spec.name) {
            return Err(RegistryError::BadName(spec.name.clone()));
        }
        if let Some(existing) = self.ops.get(&spec.name) {
            return Err(RegistryError::Duplicate {
                name: spec.name.clone(),
                existing: existing.spec().provider.clone(),
                new: spec.provider.clone(),
            });
        }
        self.ops.insert(spec.name.clone(), op);
        Ok(())
    }

    /// Adds a typed built-in operator.
    pub fn register_typed<T: TypedOperator>(&mut self) -> Result<(), RegistryError> {
        self.register(Arc::new(Typed::<T>::new()))
    }

    /// Registers the cache codec of a value type (the last one registered for a type wins).
    pub fn register_codec(&mut self, codec: Arc<dyn ValueCodec>) {
        self.codecs.insert(codec.value_type().name, codec);
    }

    /// The codecs by type name.
    pub fn codecs(&self) -> &Codecs {
        &self.codecs
    }

    /// The operator called `name`.
    pub fn get(&self, name: &str) -> Option<&Arc<dyn Operator>> {
        self.ops.get(name)
    }

    /// All operator names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.ops.keys().map(String::as_str)
    }

    /// All operators, sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = &Arc<dyn Operator>> {
        self.ops.values()
    }

    /// Number of operators.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// True when nothing is registered.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }
}

fn valid_name(name: &str) -> bool {
    let part = |p: &str| {
        !p.is_empty()
            && p.starts_with(|c: char| c.is_ascii_lowercase())
            && p.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    };
    match name.split_once('.') {
        Some((family, rest)) => part(family) && part(rest),
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_must_be_family_dot_name() {
        assert!(valid_name("flow.farneback"));
        assert!(valid_name("io.write_images"));
        assert!(!valid_name("flow"));
        assert!(!valid_name("Flow.x"));
        assert!(!valid_name("a.b.c"));
    }
}
