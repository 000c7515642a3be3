//! Evaluation: correspondence metrics of descriptor images against ground truth
//! ([`metric`]; [`distance`] is the distance transform that splits the background near and
//! far from the object), their aggregates ([`summary`]), the `eval.correspondence` operator
//! and point tracking (`eval.track`); and the accuracy of estimated optical flow (`eval.flow`).

pub mod correspondence;
pub mod distance;
pub mod flow;
pub mod metric;
pub mod summary;
pub mod track;
