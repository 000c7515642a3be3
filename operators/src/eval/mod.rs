//! Evaluation: correspondence metrics of descriptor images against ground truth
//! ([`metric`]), their aggregates ([`summary`]), the `eval.correspondence` operator and
//! point tracking (`eval.track`); and the accuracy of estimated optical flow (`eval.flow`).

pub mod correspondence;
pub mod flow;
pub mod metric;
pub mod summary;
pub mod track;
