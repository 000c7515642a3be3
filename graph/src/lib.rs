//! descry-graph: the framework under descry's pipelines.
//!
//! What lives here: the graph-file schema and its located YAML tree ([`yaml`], [`spec`]),
//! `--set` overrides and `${vars.x}` ([`resolve`]), named override sets ([`preset`]),
//! diagnostics with file:line:column ([`diag`]), typed values ([`value`]) and params
//! ([`params`]), the operator contract ([`operator`]) and [`registry`], whole-graph
//! validation into a DAG ([`validate`]), the parallel [`scheduler`] with its [`store`] and
//! node [`context`], stable [`seed`]s, run directories ([`rundir`]), the content-addressed
//! node [`cache`], carrying saved state into an extended run ([`extend`]), restricting a
//! plan to some nodes and what they need ([`subset`]) and graph [`export`].
//!
//! What must not: anything about vision or learning. Value types such as frames or flow
//! fields are defined by the crates that own them; this crate knows types only by name.

pub mod cache;
pub mod codec;
pub mod context;
pub mod diag;
pub mod error;
pub mod export;
pub mod extend;
pub mod files;
pub mod keys;
pub mod operator;
pub mod params;
pub mod preset;
pub mod registry;
pub mod resolve;
pub mod rundir;
pub mod scheduler;
pub mod seed;
pub mod spec;
pub mod store;
pub mod subset;
pub mod suggest;
pub mod sweep;
pub mod validate;
pub mod value;
pub mod yaml;

pub use context::{NodeContext, ProgressHub};
pub use diag::{Diagnostic, Diagnostics, Loc, Sources};
pub use operator::{Inputs, OpError, OpSpec, Operator, Outputs, PortSpec, TypedOperator};
pub use params::{OpParams, ParamDoc, ParamIssue};
pub use registry::Registry;
pub use scheduler::{execute, NodeStatus, RunOptions, RunReport};
pub use spec::{load, load_str, load_str_with, load_with, GraphSpec, LoadedGraph, PluginKind, PluginRef};
pub use validate::{validate, Plan};
pub use value::{FileList, PortValue, TypedValue, Value, ValueType};
