//! The operator contract: a name, a version, typed ports, typed params, docs, and `run`.
//!
//! Built-ins implement [`TypedOperator`] (params as a serde struct); the blanket adapter
//! [`Typed`] turns one into the object-safe [`Operator`] the registry stores. Plugins
//! implement [`Operator`] directly.

use std::marker::PhantomData;

use crate::context::NodeContext;
pub use crate::error::OpError;
use crate::params::{self, OpParams, ParamDoc, ParamIssue};
use crate::value::{TypedValue, Value, ValueType};

/// One input or output port.
#[derive(Clone, Debug, PartialEq)]
pub struct PortSpec {
    /// Port name, unique among the operator's inputs (or outputs).
    pub name: String,
    /// The type of value on the port.
    pub ty: ValueType,
    /// What the port carries.
    pub doc: String,
    /// Inputs: must the graph wire it? Outputs: is leaving it unused worth a warning?
    /// (`false` for outputs that only record a side effect, such as written files.)
    pub required: bool,
    /// Inputs only: does the port take a list of wires (`port: [a.out, b.out]`)? A required
    /// list port needs at least one wire; the operator reads them with [`Inputs::all`].
    pub many: bool,
}

impl PortSpec {
    /// A required input or an output.
    pub fn new(name: &str, ty: ValueType, doc: &str) -> Self {
        PortSpec { name: name.into(), ty, doc: doc.into(), required: true, many: false }
    }

    /// A required input that takes a list of one or more wires, in the order written.
    pub fn many(name: &str, ty: ValueType, doc: &str) -> Self {
        PortSpec { many: true, ..PortSpec::new(name, ty, doc) }
    }

    /// An input the graph may leave unwired or wire with a list of one or more wires.
    pub fn optional_many(name: &str, ty: ValueType, doc: &str) -> Self {
        PortSpec { many: true, required: false, ..PortSpec::new(name, ty, doc) }
    }

    /// An input the graph may leave unwired, or an output it may leave unused.
    pub fn optional(name: &str, ty: ValueType, doc: &str) -> Self {
        PortSpec { required: false, ..PortSpec::new(name, ty, doc) }
    }
}

/// Everything descry knows about an operator without running it.
#[derive(Clone, Debug, PartialEq)]
pub struct OpSpec {
    /// `family.name`, e.g. `flow.farneback`.
    pub name: String,
    /// Bumped whenever the operator's results change for the same inputs and params.
    pub version: u32,
    /// What the operator does (first line: a summary).
    pub doc: String,
    /// Input ports.
    pub inputs: Vec<PortSpec>,
    /// Output ports.
    pub outputs: Vec<PortSpec>,
    /// Params with types, defaults and docs.
    pub params: Vec<ParamDoc>,
    /// Where the operator comes from (`built-in`, or a plugin's path).
    pub provider: String,
}

impl OpSpec {
    /// The input port called `name`.
    pub fn input(&self, name: &str) -> Option<&PortSpec> {
        self.inputs.iter().find(|p| p.name == name)
    }

    /// The output port called `name`.
    pub fn output(&self, name: &str) -> Option<&PortSpec> {
        self.outputs.iter().find(|p| p.name == name)
    }

    /// The family part of the name (`flow` in `flow.farneback`).
    pub fn family(&self) -> &str {
        self.name.split('.').next().unwrap_or(&self.name)
    }
}

/// The values wired into a node's input ports.
pub struct Inputs<'a> {
    ports: &'a [PortSpec],
    values: Vec<Vec<Value>>,
}

impl<'a> Inputs<'a> {
    /// Inputs for `ports`; `values[i]` belongs to `ports[i]` (`None` when unwired).
    pub fn new(ports: &'a [PortSpec], values: Vec<Option<Value>>) -> Self {
        Inputs { ports, values: values.into_iter().map(|v| v.into_iter().collect()).collect() }
    }

    /// Inputs for `ports` where `values[i]` lists every value wired into `ports[i]`, in
    /// wiring order (list ports may hold several).
    pub fn from_lists(ports: &'a [PortSpec], values: Vec<Vec<Value>>) -> Self {
        Inputs { ports, values }
    }

    fn slot_all(&self, name: &str) -> Result<&[Value], OpError> {
        let idx = self.ports.iter().position(|p| p.name == name).ok_or_else(|| {
            OpError::failed(format!("operator bug: it reads input `{name}`, which it does not declare"))
        })?;
        // A port past the values given (a caller that built fewer slots) is unwired.
        Ok(self.values.get(idx).map_or(&[], Vec::as_slice))
    }

    fn slot(&self, name: &str) -> Result<Option<&Value>, OpError> {
        Ok(self.slot_all(name)?.first())
    }

    /// Every value on a list input (see [`PortSpec::many`]), as `T`, in wiring order.
    pub fn all<T: TypedValue>(&self, name: &str) -> Result<Vec<&T>, OpError> {
        self.slot_all(name)?
            .iter()
            .map(|v| {
                v.get::<T>().ok_or_else(|| {
                    OpError::failed(format!("input `{name}` holds {}, expected {}", v.value_type(), T::TYPE))
                })
            })
            .collect()
    }

    /// The value on a required input, as `T`.
    pub fn get<T: TypedValue>(&self, name: &str) -> Result<&T, OpError> {
        self.optional(name)?.ok_or_else(|| OpError::failed(format!("input `{name}` is not wired")))
    }

    /// The value on an optional input, as `T`, or `None` when unwired.
    pub fn optional<T: TypedValue>(&self, name: &str) -> Result<Option<&T>, OpError> {
        match self.slot(name)? {
            None => Ok(None),
            Some(v) => v.get::<T>().map(Some).ok_or_else(|| {
                OpError::failed(format!("input `{name}` holds {}, expected {}", v.value_type(), T::TYPE))
            }),
        }
    }

    /// The raw value on an input (type-erased), if wired.
    pub fn value(&self, name: &str) -> Result<Option<&Value>, OpError> {
        self.slot(name)
    }
}

/// The values a node produced, by output port name.
#[derive(Default, Debug)]
pub struct Outputs {
    values: Vec<(String, Value)>,
}

impl Outputs {
    /// No outputs yet.
    pub fn new() -> Self {
        Outputs::default()
    }

    /// Sets output `name` (builder style).
    pub fn with(mut self, name: &str, value: Value) -> Self {
        self.set(name, value);
        self
    }

    /// Sets output `name`.
    pub fn set(&mut self, name: &str, value: Value) {
        self.values.retain(|(n, _)| n != name);
        self.values.push((name.to_string(), value));
    }

    /// Takes output `name` out.
    pub fn take(&mut self, name: &str) -> Option<Value> {
        let idx = self.values.iter().position(|(n, _)| n == name)?;
        Some(self.values.swap_remove(idx).1)
    }

    /// Names of the outputs set.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.values.iter().map(|(n, _)| n.as_str())
    }
}

/// An operator with its params checked and decoded, ready to run on inputs.
pub trait BoundOperator: Send + Sync {
    /// The complete params, defaults filled in (recorded in the run directory).
    fn params(&self) -> serde_json::Value;
    /// Runs the node.
    fn run(&self, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError>;
    /// Do the outputs depend on the node's seed ([`NodeContext::seed`])? When false the seed
    /// stays out of the node's cache key, so the same computation under another node id or
    /// graph seed is found in the node cache; the scheduler refuses the outputs of a node
    /// that says false and reads its seed. True (the safe answer) unless overridden.
    fn uses_seed(&self) -> bool {
        true
    }
    /// Files and folders the node reads that must exist before it runs, as
    /// `(param name, path as written)`; `descry validate` checks them and reports a missing
    /// one at its param. Empty unless overridden.
    fn input_paths(&self) -> Vec<(String, std::path::PathBuf)> {
        Vec::new()
    }
    /// How to get the file of `param` when `path` (one of [`BoundOperator::input_paths`]) is
    /// missing, e.g. which script fetches a model; `descry validate` adds it to the error.
    /// None unless overridden.
    fn missing_path_help(&self, _param: &str, _path: &std::path::Path) -> Option<String> {
        None
    }
}

/// The object-safe operator interface stored in the registry.
pub trait Operator: Send + Sync {
    /// Name, version, ports, params and docs.
    fn spec(&self) -> &OpSpec;
    /// Decodes and checks params; the issues carry paths into the params document.
    fn bind(&self, params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>>;
    /// May the node cache store and reuse this operator's outputs? True for deterministic
    /// operators whose only side effects are files in their artifact folder (the cache
    /// keeps a copy of that folder). Outputs also need codecs (see [`crate::cache`]).
    fn cacheable(&self) -> bool {
        true
    }
    /// Are the outputs cheap to make again from the inputs (views of them, or a join of
    /// them)? Then the node cache never stores them: the node is keyed like a cached one,
    /// so the nodes after it are found in the cache, and it runs only when a node that runs
    /// needs its values (its inputs are then loaded or computed). Only read when
    /// [`Operator::cacheable`] is true. False unless overridden.
    fn recomputed(&self) -> bool {
        false
    }
    /// Folders of the artifact folder the cache does not keep (state only a resumed run
    /// reads, such as training checkpoints for `--resume`).
    fn cache_excludes(&self) -> &[&'static str] {
        &[]
    }
    /// Params a run may raise when it extends an earlier one (`descry run --extend`): a state
    /// saved with other values of them stays valid. The operator guarantees what that needs
    /// (`train.fit`'s `epochs`: the first epochs do not depend on how many follow;
    /// `sample.pairs`' `draws`: draw d is the same whatever the count), and a node that loads
    /// such a state checks the rest (e.g. that the epochs already trained used the same draws).
    fn growable_params(&self) -> &[&'static str] {
        &[]
    }
    /// What identifies the operator's code beyond name and version (plugins: a hash of
    /// their library or script); part of the cache key.
    fn fingerprint(&self) -> Option<String> {
        None
    }
}

/// A built-in operator with a typed params struct.
pub trait TypedOperator: Send + Sync + 'static {
    /// The params struct (see [`crate::op_params!`]).
    type Params: OpParams;
    /// `family.name`.
    const NAME: &'static str;
    /// Result-affecting version.
    const VERSION: u32;
    /// What the operator does.
    const DOC: &'static str;
    /// Input ports.
    fn inputs() -> Vec<PortSpec>;
    /// Output ports.
    fn outputs() -> Vec<PortSpec>;
    /// See [`Operator::cacheable`].
    const CACHEABLE: bool = true;
    /// See [`Operator::recomputed`].
    const RECOMPUTED: bool = false;
    /// See [`Operator::cache_excludes`].
    const CACHE_EXCLUDES: &'static [&'static str] = &[];
    /// See [`Operator::growable_params`].
    const GROWABLE_PARAMS: &'static [&'static str] = &[];
    /// Checks of param values beyond their types (ranges, combinations).
    fn check(_params: &Self::Params) -> Vec<ParamIssue> {
        Vec::new()
    }
    /// See [`BoundOperator::uses_seed`]. False unless overridden: a built-in operator that
    /// draws random numbers says so here (the scheduler refuses the outputs of one that
    /// reads its seed without saying so, so a missing override fails loudly in the tests).
    fn uses_seed(_params: &Self::Params) -> bool {
        false
    }
    /// See [`BoundOperator::input_paths`]: the params naming files or folders the operator
    /// reads (sources, weights), with their paths.
    fn input_paths(_params: &Self::Params) -> Vec<(&'static str, std::path::PathBuf)> {
        Vec::new()
    }
    /// See [`BoundOperator::missing_path_help`].
    fn missing_path_help(_param: &str, _path: &std::path::Path) -> Option<String> {
        None
    }
    /// Runs the operator.
    fn run(params: &Self::Params, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError>;
}

/// Adapter from [`TypedOperator`] to [`Operator`].
pub struct Typed<T: TypedOperator> {
    spec: OpSpec,
    _op: PhantomData<fn() -> T>,
}

impl<T: TypedOperator> Typed<T> {
    /// Wraps the operator type `T`.
    pub fn new() -> Self {
        Typed {
            spec: OpSpec {
                name: T::NAME.into(),
                version: T::VERSION,
                doc: T::DOC.into(),
                inputs: T::inputs(),
                outputs: T::outputs(),
                params: T::Params::docs(),
                provider: "built-in".into(),
            },
            _op: PhantomData,
        }
    }
}

impl<T: TypedOperator> Default for Typed<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: TypedOperator> Operator for Typed<T> {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }

    fn bind(&self, params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        let decoded: T::Params = params::decode(params)?;
        let issues = T::check(&decoded);
        if !issues.is_empty() {
            return Err(issues);
        }
        Ok(Box::new(BoundTyped::<T> { params: decoded }))
    }

    fn cacheable(&self) -> bool {
        T::CACHEABLE
    }

    fn recomputed(&self) -> bool {
        T::RECOMPUTED
    }

    fn cache_excludes(&self) -> &[&'static str] {
        T::CACHE_EXCLUDES
    }

    fn growable_params(&self) -> &[&'static str] {
        T::GROWABLE_PARAMS
    }
}

struct BoundTyped<T: TypedOperator> {
    params: T::Params,
}

impl<T: TypedOperator> BoundOperator for BoundTyped<T> {
    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).unwrap_or(serde_json::Value::Null)
    }

    fn run(&self, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        T::run(&self.params, inputs, ctx)
    }

    fn uses_seed(&self) -> bool {
        T::uses_seed(&self.params)
    }

    fn input_paths(&self) -> Vec<(String, std::path::PathBuf)> {
        T::input_paths(&self.params).into_iter().map(|(k, p)| (k.to_string(), p)).collect()
    }

    fn missing_path_help(&self, param: &str, path: &std::path::Path) -> Option<String> {
        T::missing_path_help(param, path)
    }
}
