//! `model.ensemble`: the descriptor images of several networks joined into one.

use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::types::{DescriptorMap, DescriptorSeq, DescriptorValues, JoinedValues, Precision};

op_params! {
    /// Params of `model.ensemble`.
    pub struct EnsembleParams {
        /// Weight of each input, in wiring order; empty: all alike. Input i's channels are
        /// scaled by √(wᵢ / Σw), so unit descriptors stay unit length and a squared distance
        /// is the weighted mean of the inputs' squared distances. A weight of 0 zeroes that
        /// input's channels: `[0, 1]` scores the second network alone, its distances unchanged,
        /// on the same cached descriptions as the join.
        weights: Vec<f32> = Vec::new(),
        /// How the joined images are stored: f32, or f16 (half the memory).
        precision: Precision = Precision::F32,
    }
}

/// Concatenates the channels of several descriptor sequences of the same frames.
pub struct ModelEnsemble;

impl TypedOperator for ModelEnsemble {
    type Params = EnsembleParams;
    const NAME: &'static str = "model.ensemble";
    const VERSION: u32 = 1;
    const RECOMPUTED: bool = true;
    const DOC: &'static str = "Joins the descriptor images of two or more networks (model.describe nodes, or any \
        descriptor source) of the same frames into one: each pixel's descriptors one after the other, input i \
        scaled by √(wᵢ / Σw). With unit-length inputs the result is unit length and its squared distances are \
        the weighted mean of the inputs' squared distances: eval.correspondence and eval.track then score the \
        networks as one ensemble. The joined images share the inputs' memory (each pixel's values are interleaved, \
        scaled and rounded to `precision` as they are read), so a join adds nothing to a run's peak, and the node \
        cache never stores it: the join is made again in milliseconds from its inputs (loaded from their own \
        entries) whenever a node that runs needs it.";

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::many(
            "descriptors",
            DescriptorSeq::TYPE,
            "descriptor images of the same frames from each network: [a.descriptors, b.descriptors, …]",
        )]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("descriptors", DescriptorSeq::TYPE, "the joined descriptor images, one per frame")]
    }

    fn check(p: &EnsembleParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.weights.iter().any(|w| !w.is_finite() || *w < 0.0)
            || (!p.weights.is_empty() && p.weights.iter().sum::<f32>() <= 0.0)
        {
            issues.push(ParamIssue::at("weights", "give finite weights ≥ 0 with a positive sum, one per input"));
        }
        issues
    }

    fn run(p: &EnsembleParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seqs = inputs.all::<DescriptorSeq>("descriptors")?;
        let scales = scales(&p.weights, seqs.len())?;
        let first = seqs[0];
        for (i, s) in seqs.iter().enumerate().skip(1) {
            if s.indices != first.indices {
                return Err(OpError::with_help(
                    format!(
                        "input {i} describes frames {}, input 0 frames {}",
                        frames_text(&s.indices),
                        frames_text(&first.indices)
                    ),
                    "wire descriptor images of the same frames (model.describe nodes on the same frames input)",
                ));
            }
        }
        let items: Vec<usize> = (0..first.maps.len()).collect();
        let maps = ctx.map_items(&items, "joining", |_, &k| {
            let parts: Vec<&Arc<DescriptorMap>> = seqs.iter().map(|s| &s.maps[k]).collect();
            join(&parts, &scales, p.precision)
                .map(Arc::new)
                .map_err(|e| OpError::failed(format!("frame {}: {e}", first.indices[k])))
        })?;
        Ok(Outputs::new().with("descriptors", Value::new(DescriptorSeq { indices: first.indices.clone(), maps })))
    }
}

/// √(wᵢ / Σw) for each of `n` inputs (all alike when `weights` is empty).
fn scales(weights: &[f32], n: usize) -> Result<Vec<f32>, OpError> {
    if n < 2 {
        return Err(OpError::with_help(
            format!("{n} input wired: an ensemble joins two or more"),
            "wire a list of descriptors: [a.descriptors, b.descriptors]",
        ));
    }
    if weights.is_empty() {
        return Ok(vec![(1.0 / n as f32).sqrt(); n]);
    }
    if weights.len() != n {
        return Err(OpError::with_help(
            format!("{} weights for {n} inputs", weights.len()),
            "give one weight per wired input, in wiring order, or none",
        ));
    }
    let sum: f32 = weights.iter().sum();
    Ok(weights.iter().map(|w| (w / sum).sqrt()).collect())
}

/// The frames of a sequence, briefly: "0–119 (120)" when consecutive, else the count.
fn frames_text(indices: &[usize]) -> String {
    let consecutive = indices.windows(2).all(|w| w[1] == w[0] + 1);
    match (indices.first(), indices.last()) {
        (Some(a), Some(b)) if consecutive => format!("{a}–{b} ({})", indices.len()),
        _ => format!("({} of them)", indices.len()),
    }
}

/// One image whose pixels hold each part's scaled descriptor in turn: a view of the parts,
/// sharing their memory (the values are interleaved and rounded to `precision` as they are
/// read, so they read exactly as a stored copy would).
fn join(parts: &[&Arc<DescriptorMap>], scales: &[f32], precision: Precision) -> Result<DescriptorMap, String> {
    let (w, h) = (parts[0].width, parts[0].height);
    let joined = JoinedValues::new(parts.iter().map(|&m| Arc::clone(m)).collect(), scales.to_vec(), precision)?;
    Ok(DescriptorMap { width: w, height: h, dim: joined.dim(), values: DescriptorValues::Joined(joined) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use descry_graph::value::PortValue;

    fn map(dim: usize, values: Vec<f32>) -> Arc<DescriptorMap> {
        Arc::new(DescriptorMap::f32(2, 1, dim, values))
    }

    #[test]
    fn parts_are_interleaved_per_pixel_and_scaled_to_keep_unit_length() {
        let a = map(2, vec![1.0, 0.0, 0.0, 1.0]);
        let b = map(1, vec![-1.0, 1.0]);
        let joined = join(&[&a, &b], &scales(&[], 2).unwrap(), Precision::F32).unwrap();
        assert_eq!(joined.dim, 3);
        let h = 0.5f32.sqrt();
        assert_eq!(joined.values.to_f32().as_ref(), &[h, 0.0, -h, 0.0, h, h]);
        for px in joined.values.to_f32().chunks(3) {
            assert!((px.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn squared_distances_are_the_weighted_mean_of_the_inputs() {
        // Two networks, two pixels each: d²(p0, p1) is 2 under a and 4 under b.
        let a = map(2, vec![1.0, 0.0, 0.0, 1.0]);
        let b = map(1, vec![1.0, -1.0]);
        let s = scales(&[3.0, 1.0], 2).unwrap();
        let j = join(&[&a, &b], &s, Precision::F32).unwrap();
        let v = j.values.to_f32();
        let d2: f32 = v[..3].iter().zip(&v[3..]).map(|(x, y)| (x - y).powi(2)).sum();
        assert!((d2 - (0.75 * 2.0 + 0.25 * 4.0)).abs() < 1e-6, "{d2}");
    }

    #[test]
    fn a_zero_weight_leaves_the_other_input_alone() {
        // [0, 1]: the first input's channels are zero and the second's are unscaled, so every
        // squared distance is the second network's own.
        let a = map(2, vec![1.0, 0.0, 0.0, 1.0]);
        let b = map(2, vec![0.6, 0.8, -0.8, 0.6]);
        let j = join(&[&a, &b], &scales(&[0.0, 1.0], 2).unwrap(), Precision::F32).unwrap();
        assert_eq!(j.values.to_f32().as_ref(), &[0.0, 0.0, 0.6, 0.8, 0.0, 0.0, -0.8, 0.6]);
        assert!(ModelEnsemble::check(&EnsembleParams { weights: vec![0.0, 1.0], ..Default::default() }).is_empty());
    }

    #[test]
    fn the_join_shares_its_inputs_and_reads_as_a_float16_copy_would() {
        // 3×2 pixels, and 40×30 (a read goes 512 pixels at a time: two whole blocks and a
        // part); 2 and 3 channels and an input without any; float16 and float32 inputs,
        // values that float16 rounds.
        for (w, h) in [(3u32, 2u32), (40, 30)] {
            let n = (w * h) as usize;
            let values = |dim: usize, k: f32| -> Vec<f32> { (0..n * dim).map(|i| (i as f32 * k).sin()).collect() };
            let a = Arc::new(DescriptorMap {
                width: w,
                height: h,
                dim: 2,
                values: DescriptorValues::from_f32(values(2, 0.37), Precision::F16),
            });
            let b = Arc::new(DescriptorMap::f32(w, h, 3, values(3, 0.91)));
            let none = Arc::new(DescriptorMap::f32(w, h, 0, Vec::new()));
            let s = scales(&[2.0, 1.0, 1.0], 3).unwrap();
            let j = join(&[&a, &none, &b], &s, Precision::F16).unwrap();
            assert_eq!((Arc::strong_count(&a), Arc::strong_count(&b)), (2, 2), "the parts are shared, not copied");
            assert_eq!(j.values.memory(), 0);
            assert_eq!(j.values.len(), n * 5);
            // What a copy would hold: each part's values scaled, then stored as float16.
            let (va, vb) = (a.values.to_f32(), b.values.to_f32());
            let mut copy = Vec::new();
            for px in 0..n {
                copy.extend(va[px * 2..px * 2 + 2].iter().map(|x| x * s[0]));
                copy.extend(vb[px * 3..px * 3 + 3].iter().map(|x| x * s[2]));
            }
            let stored = DescriptorValues::from_f32(copy, Precision::F16);
            let copy = stored.to_f32().into_owned();
            assert_eq!(j.values.to_f32().as_ref(), copy.as_slice(), "{w}×{h}");
            if let DescriptorValues::Joined(joined) = &j.values {
                assert_eq!(joined.stored(), stored, "the copy the cache would store");
            }
            // Any range, aligned to pixels or not, single pixels, across blocks.
            let len = n * 5;
            for (start, end) in [(0, len), (3, 4), (4, 13), (len - 5, len), (7, 7), (len / 2 - 3, len - 1)] {
                assert_eq!(j.values.f32s(start..end).as_ref(), &copy[start..end], "{w}×{h}: {start}..{end}");
            }
            assert_eq!(j.get(w - 1, h - 1).as_ref(), &copy[len - 5..len]);
            let seq = DescriptorSeq { indices: vec![0], maps: vec![Arc::new(j)] };
            assert!(seq.summary().contains("1 joined from their inputs' memory"), "{}", seq.summary());
        }
    }

    #[test]
    fn bad_wiring_is_refused_with_what_to_do() {
        assert!(scales(&[], 1).unwrap_err().to_string().contains("two or more"));
        assert!(scales(&[1.0], 2).unwrap_err().to_string().contains("1 weights for 2 inputs"));
        let (a, small) = (map(1, vec![1.0, 1.0]), Arc::new(DescriptorMap::f32(1, 1, 1, vec![1.0])));
        assert!(join(&[&a, &small], &[1.0, 1.0], Precision::F32).unwrap_err().contains("one size"));
        let empty = Arc::new(DescriptorMap::f32(2, 1, 0, Vec::new()));
        assert!(join(&[&empty, &empty], &[1.0, 1.0], Precision::F32).unwrap_err().contains("0 channels"));
        let bad = EnsembleParams { weights: vec![1.0, -1.0], ..Default::default() };
        assert_eq!(ModelEnsemble::check(&bad).len(), 1);
        assert!(ModelEnsemble::check(&EnsembleParams::default()).is_empty());
        assert_eq!(frames_text(&[4, 5, 6]), "4–6 (3)");
        assert_eq!(frames_text(&[1, 5]), "(2 of them)");
        assert_eq!(frames_text(&[5, 1]), "(2 of them)", "out of order: no range, no overflow");
        assert_eq!(frames_text(&[0, 5, 2]), "(3 of them)");
    }
}
