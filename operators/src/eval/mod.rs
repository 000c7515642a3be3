//! Evaluation: correspondence metrics of descriptor images against ground truth
//! ([`metric`]), their aggregates ([`summary`]), the `eval.correspondence` operator and
//! point tracking (`eval.track`).

pub mod correspondence;
pub mod metric;
pub mod summary;
pub mod track;
