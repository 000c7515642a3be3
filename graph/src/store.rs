//! The value store: outputs of finished nodes, shared without copying, each dropped as
//! soon as its last consumer has run so peak memory stays bounded on long pipelines.

use dashmap::DashMap;

use crate::value::Value;

/// Key of a stored value: (node index, output port index).
pub type Slot = (usize, usize);

/// Concurrent map from output slots to values, with a consumer count per slot.
#[derive(Default)]
pub struct ValueStore {
    values: DashMap<Slot, (Value, usize)>,
}

impl ValueStore {
    /// An empty store.
    pub fn new() -> Self {
        ValueStore::default()
    }

    /// Stores `value` for `consumers` future reads; with no consumers it is dropped at once.
    pub fn put(&self, slot: Slot, value: Value, consumers: usize) {
        if consumers > 0 {
            self.values.insert(slot, (value, consumers));
        }
    }

    /// A shared handle to the value in `slot`.
    pub fn get(&self, slot: Slot) -> Option<Value> {
        self.values.get(&slot).map(|e| e.0.clone())
    }

    /// One consumer of `slot` is done; the value is removed after the last one.
    pub fn release(&self, slot: Slot) {
        let remove = match self.values.get_mut(&slot) {
            Some(mut e) => {
                e.1 = e.1.saturating_sub(1);
                e.1 == 0
            }
            None => false,
        };
        if remove {
            self.values.remove(&slot);
        }
    }

    /// Number of values held.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// True when nothing is held.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::value::FileList;

    #[test]
    fn value_lives_until_last_consumer() {
        let store = ValueStore::new();
        store.put((0, 0), Value::new(FileList::default()), 2);
        store.put((1, 0), Value::new(FileList::default()), 0);
        assert_eq!(store.len(), 1);
        let v = store.get((0, 0)).unwrap();
        store.release((0, 0));
        assert!(store.get((0, 0)).is_some());
        store.release((0, 0));
        assert!(store.is_empty());
        assert_eq!(v.summary(), "0 files");
    }
}
