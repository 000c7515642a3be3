//! Evaluation: correspondence metrics of descriptor images against ground truth
//! ([`metric`]), their aggregates ([`summary`]) and the `eval.correspondence` operator.

pub mod correspondence;
pub mod metric;
pub mod summary;
