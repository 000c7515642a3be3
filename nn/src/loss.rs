//! The pixelwise contrastive loss (Schmidt et al., as used by the paper): D² for matches
//! and max(0, M − D)² for non-matches, where D is the Euclidean distance between
//! descriptors, each term averaged over its pairs — or the non-match term over the hard
//! negatives only (those with a positive hinge), as in Dense Object Nets. The non-matches on
//! B's background can form a term of their own with its own weight (Dense Object Nets' split
//! of masked and background non-matches), and a margin of their own. Optionally a third
//! term ranks each query's true match against every pixel of B: the cross-entropy of the
//! match under a softmax of −D²/τ over all of B's pixels ([`SoftmaxTerm`]). Descriptors are
//! gathered at the sample coordinates on the backend (`select`), not in Rust loops.

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu};
use serde::{Deserialize, Serialize};

/// Loss settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContrastiveLoss {
    /// Margin M of the non-match hinge.
    pub margin: f32,
    /// Average the non-match term over hard negatives only.
    pub hard_negatives: bool,
    /// Weight of the non-match term.
    pub non_match_weight: f32,
    /// `Some(w)`: the non-match term is the object non-matches' mean hinge plus w times the
    /// background non-matches' mean hinge, each averaged over its own non-matches (or its own
    /// hard negatives). `None`: one mean over all non-matches together, wherever they lie.
    #[serde(default)]
    pub background_weight: Option<f32>,
    /// `Some(m)`: the hinge of the non-matches on B's background is max(0, m − D)², so they
    /// can be pushed further from the object than the object's own non-matches (`margin`).
    /// `None`: every non-match has `margin`.
    #[serde(default)]
    pub background_margin: Option<f32>,
    /// `Some`: add the softmax term over all of B's pixels. `None` (the paper's recipe): none.
    #[serde(default)]
    pub softmax: Option<SoftmaxTerm>,
}

/// The softmax term: for each of `queries` matches (u_a, u_b*) of a pair, −log of u_b*'s
/// share of a softmax of −‖f_A(u_a) − f_B(u)‖² / `temperature` over every pixel u of B,
/// averaged over the queries and weighted by `weight`. Where the contrastive term sees a
/// hundred sampled non-matches per match, this one sees all of B at once, weighted towards
/// the pixels that come closest: the cross-entropy form of the false-positive percentile
/// (InfoNCE over the image; the pixelwise distribution loss of Florence et al. with a
/// one-pixel target).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SoftmaxTerm {
    /// Weight of the term in the total.
    pub weight: f32,
    /// Matches per pair used as queries (evenly spaced through the pair's matches; all of
    /// them when it has fewer). Memory grows with queries × B's pixels.
    pub queries: usize,
    /// Temperature τ of the softmax, in squared descriptor distance (unit descriptors lie at
    /// most 4 apart).
    pub temperature: f32,
}

impl Default for ContrastiveLoss {
    fn default() -> Self {
        ContrastiveLoss {
            margin: 0.5,
            hard_negatives: false,
            non_match_weight: 1.0,
            background_weight: None,
            background_margin: None,
            softmax: None,
        }
    }
}

/// Flat pixel indices (y · width + x) of one pair's samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SampleIndices {
    /// Matches in A.
    pub match_a: Vec<i64>,
    /// Matches in B.
    pub match_b: Vec<i64>,
    /// Non-matches in A.
    pub non_match_a: Vec<i64>,
    /// Non-matches in B.
    pub non_match_b: Vec<i64>,
    /// Per non-match: it lies on B's background (missing entries count as on the object).
    pub non_match_background: Vec<bool>,
}

/// The loss of a batch and its two terms (each a one-element tensor).
pub struct LossTerms {
    /// Match term + weighted non-match term, averaged over the batch.
    pub total: Tensor<1>,
    /// The match term.
    pub matches: Tensor<1>,
    /// The non-match term.
    pub non_matches: Tensor<1>,
    /// The softmax term, unweighted (zero without one).
    pub softmax: Tensor<1>,
}

/// Pair `n`'s descriptors as a `[D, H·W]` matrix.
fn flat(desc: &Tensor<4>, n: usize) -> Tensor<2> {
    let [_, d, h, w] = desc.dims();
    desc.clone().slice([n..n + 1, 0..d, 0..h, 0..w]).reshape([d, h * w])
}

fn gather(desc: &Tensor<4>, n: usize, idx: &[i64]) -> Tensor<2> {
    flat(desc, n).select(1, Tensor::<1, Int>::from_ints(idx, &desc.device()))
}

impl SoftmaxTerm {
    /// The mean cross-entropy of pair `n`'s query matches, or `None` when it has no match.
    fn forward(&self, a: &Tensor<4>, b: &Tensor<4>, n: usize, s: &SampleIndices) -> Option<Tensor<1>> {
        let total = s.match_a.len().min(s.match_b.len());
        let k = self.queries.min(total);
        if k == 0 {
            return None;
        }
        let picks: Vec<usize> = (0..k).map(|i| i * total / k).collect();
        let qa: Vec<i64> = picks.iter().map(|&i| s.match_a[i]).collect();
        let qb: Vec<i64> = picks.iter().map(|&i| s.match_b[i]).collect();
        let queries = gather(a, n, &qa).transpose(); // [K, D]
        let fb = flat(b, n); // [D, HW]
        let hw = fb.dims()[1];
        // −‖q − f‖² = 2 q·f − ‖f‖² − ‖q‖²; the last is one constant per row, which a softmax
        // along the row ignores.
        let b_norms = fb.clone().powf_scalar(2.0).sum_dim(0).expand([k, hw]);
        let logits = (queries.matmul(fb).mul_scalar(2.0) - b_norms).div_scalar(self.temperature);
        let truth = Tensor::<1, Int>::from_ints(qb.as_slice(), &a.device()).reshape([k, 1]);
        Some(log_softmax(logits, 1).gather(1, truth).mean().neg())
    }
}

impl ContrastiveLoss {
    /// The loss of descriptors `a`, `b` (`[N, D, H, W]`) at the samples of each of the N pairs.
    pub fn forward(&self, a: &Tensor<4>, b: &Tensor<4>, samples: &[SampleIndices]) -> LossTerms {
        let device = a.device();
        let zero = || Tensor::<1>::zeros([1], &device);
        let (mut matches, mut non_matches, mut softmax) = (zero(), zero(), zero());
        for (n, s) in samples.iter().enumerate() {
            if let Some(term) = self.softmax.and_then(|t| t.forward(a, b, n, s)) {
                softmax = softmax + term.reshape([1]);
            }
            if !s.match_a.is_empty() {
                let d2 = (gather(a, n, &s.match_a) - gather(b, n, &s.match_b)).powf_scalar(2.0).sum_dim(0);
                matches = matches + d2.mean().reshape([1]);
            }
            if !s.non_match_a.is_empty() {
                let d2 = (gather(a, n, &s.non_match_a) - gather(b, n, &s.non_match_b)).powf_scalar(2.0).sum_dim(0);
                // sqrt has an infinite slope at 0: keep D away from it.
                let dist = d2.add_scalar(1e-12).sqrt();
                let n = s.non_match_a.len();
                let flag = |i: usize| s.non_match_background.get(i) == Some(&true);
                // 1 where a non-match lies on B's background; built once, only when used.
                let background_mask =
                    (self.background_margin.is_some() || self.background_weight.is_some()).then(|| {
                        let on_bg: Vec<f32> = (0..n).map(|i| f32::from(u8::from(flag(i)))).collect();
                        Tensor::<1>::from_floats(on_bg.as_slice(), &device).reshape([1, n])
                    });
                let hinge = match (self.background_margin, &background_mask) {
                    (Some(m), Some(mask)) => {
                        let margins = mask.clone().mul_scalar(m - self.margin).add_scalar(self.margin);
                        relu(margins - dist).powf_scalar(2.0)
                    }
                    // The expression runs without it always used (their numbers to the last bit).
                    _ => relu(dist.neg().add_scalar(self.margin)).powf_scalar(2.0),
                };
                let term = match (self.background_weight, background_mask) {
                    (Some(weight), Some(mask)) => {
                        let background = (0..n).filter(|&i| flag(i)).count();
                        let object_part =
                            self.average(hinge.clone() * mask.clone().neg().add_scalar(1.0), n - background);
                        let background_part = self.average(hinge * mask, background);
                        object_part + background_part.mul_scalar(weight)
                    }
                    _ => self.average(hinge, n),
                };
                non_matches = non_matches + term.reshape([1]);
            }
        }
        let count = samples.len().max(1) as f32;
        let (matches, non_matches) = (matches.div_scalar(count), non_matches.div_scalar(count));
        let mut total = matches.clone() + non_matches.clone().mul_scalar(self.non_match_weight);
        let softmax = softmax.div_scalar(count);
        if let Some(t) = self.softmax {
            total = total + softmax.clone().mul_scalar(t.weight);
        }
        LossTerms { total, matches, non_matches, softmax }
    }

    /// The mean of `hinge` over its `count` non-matches (the others are zeroed out by the
    /// caller), or over its hard negatives (its positive entries) with `hard_negatives`; zero
    /// when there are none. Over all of them it is `mean()`, the expression the pooled term
    /// always used, so runs without `background_weight` keep their numbers to the last bit.
    fn average(&self, hinge: Tensor<2>, count: usize) -> Tensor<1> {
        if self.hard_negatives {
            let hard = hinge.clone().greater_elem(0.0).float().sum().clamp_min(1.0);
            hinge.sum() / hard
        } else if count == hinge.dims()[1] {
            hinge.mean()
        } else {
            hinge.sum().div_scalar(count.max(1) as f32)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn descriptors(values: &[f32], device: &Device) -> Tensor<4> {
        Tensor::<1>::from_floats(values, device).reshape([1, 2, 2, 3])
    }

    #[test]
    fn known_values_and_hard_negative_averaging() {
        let device = Device::flex();
        // D = 2 channels on a 3×2 image; pixel i has descriptor (c0[i], c1[i]).
        let a = descriptors(&[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &device);
        let s = SampleIndices {
            match_a: vec![0, 1],
            match_b: vec![0, 1],
            non_match_a: vec![0, 0],
            non_match_b: vec![1, 2],
            non_match_background: vec![false, false],
        };
        let loss = ContrastiveLoss { margin: 2.0, ..Default::default() };
        let t = loss.forward(&a, &a, std::slice::from_ref(&s));
        assert!(t.matches.into_scalar::<f32>().abs() < 1e-6, "identical descriptors match perfectly");
        // Non-matches: |(0,0)-(1,0)| = 1 and |(0,0)-(0,1)| = 1, hinge (2-1)² = 1 each.
        assert!((t.non_matches.into_scalar::<f32>() - 1.0).abs() < 1e-5);
        let far = ContrastiveLoss { margin: 1.0, hard_negatives: true, ..Default::default() };
        assert!(far.forward(&a, &a, &[s]).non_matches.into_scalar::<f32>().abs() < 1e-6, "no hard negative");
    }

    #[test]
    fn background_non_matches_as_a_term_of_their_own() {
        let device = Device::flex();
        // Pixel 0 at (0, 0), pixel 1 at (1, 0), pixel 2 at (0, 0.5); non-matches 0–1 (D = 1,
        // on the object) and 0–2 (D = 0.5, on the background).
        let a = descriptors(&[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0], &device);
        let s = [SampleIndices {
            match_a: vec![0],
            match_b: vec![0],
            non_match_a: vec![0, 0],
            non_match_b: vec![1, 2],
            non_match_background: vec![false, true],
        }];
        let non_matches = |loss: ContrastiveLoss| loss.forward(&a, &a, &s).non_matches.into_scalar::<f32>();
        let close = |x: f32, want: f32| assert!((x - want).abs() < 1e-5, "{x} ≠ {want}");
        // Margin 2: hinges (2 − 1)² = 1 on the object and (2 − 0.5)² = 2.25 on the background.
        close(non_matches(ContrastiveLoss { margin: 2.0, ..Default::default() }), (1.0 + 2.25) / 2.0);
        close(non_matches(ContrastiveLoss { margin: 2.0, background_weight: Some(2.0), ..Default::default() }), 5.5);
        close(non_matches(ContrastiveLoss { margin: 2.0, background_weight: Some(0.0), ..Default::default() }), 1.0);
        // Margin 0.75 with hard negatives: only the background pair is hard, (0.25)² each way.
        let hard = ContrastiveLoss { margin: 0.75, hard_negatives: true, ..Default::default() };
        close(non_matches(hard), 0.0625);
        close(non_matches(ContrastiveLoss { background_weight: Some(2.0), ..hard }), 0.125);
        // No background non-matches at all: the background part is zero, not a division by 0.
        let object_only = [SampleIndices { non_match_background: vec![false, false], ..s[0].clone() }];
        let weighted = ContrastiveLoss { margin: 2.0, background_weight: Some(3.0), ..Default::default() };
        close(weighted.forward(&a, &a, &object_only).non_matches.into_scalar::<f32>(), (1.0 + 2.25) / 2.0);
        // A margin of their own for the background non-matches: 3 gives (3 − 0.5)² = 6.25
        // there while the object's keeps margin 2, pooled or weighted apart; a margin equal to
        // `margin` changes nothing.
        let own = ContrastiveLoss { margin: 2.0, background_margin: Some(3.0), ..Default::default() };
        close(non_matches(own), (1.0 + 6.25) / 2.0);
        close(non_matches(ContrastiveLoss { background_weight: Some(2.0), ..own }), 1.0 + 2.0 * 6.25);
        let same = ContrastiveLoss { background_margin: Some(2.0), ..own };
        close(non_matches(same), non_matches(ContrastiveLoss { margin: 2.0, ..Default::default() }));
        // Margin 0.75 with hard negatives and 0.4 on the background: no hard negative is left.
        close(non_matches(ContrastiveLoss { background_margin: Some(0.4), ..hard }), 0.0);
    }

    #[test]
    fn the_softmax_term_is_the_cross_entropy_of_the_true_match_over_all_of_b() {
        let device = Device::flex();
        let values: Vec<f32> = (0..12).map(|i| ((i * 5 % 7) as f32 - 3.0) * 0.21).collect();
        let other: Vec<f32> = (0..12).map(|i| ((i * 3 % 5) as f32 - 2.0) * 0.17).collect();
        let (a, b) = (descriptors(&values, &device), descriptors(&other, &device));
        // Three matches; two queries take the first and the second (evenly spaced: 0, 3/2).
        let s = SampleIndices { match_a: vec![0, 2, 5], match_b: vec![4, 1, 3], ..Default::default() };
        let term = SoftmaxTerm { weight: 2.0, queries: 2, temperature: 0.25 };
        let loss = ContrastiveLoss { softmax: Some(term), ..Default::default() };
        let t = loss.forward(&a, &b, std::slice::from_ref(&s));
        // By hand: pixel i's descriptor is (c0[i], c1[i]) with c0 = v[0..6], c1 = v[6..12].
        let at = |v: &[f32], i: usize| [f64::from(v[i]), f64::from(v[6 + i])];
        let cross_entropy = |qa: usize, qb: usize| {
            let q = at(&values, qa);
            let logit = |u: usize| {
                let f = at(&other, u);
                -((q[0] - f[0]).powi(2) + (q[1] - f[1]).powi(2)) / 0.25
            };
            let log_sum: f64 = (0..6).map(|u| logit(u).exp()).sum::<f64>().ln();
            log_sum - logit(qb)
        };
        let want = (cross_entropy(0, 4) + cross_entropy(2, 1)) / 2.0;
        let got = f64::from(t.softmax.into_scalar::<f32>());
        assert!((got - want).abs() < 1e-5, "{got} ≠ {want}");
        let total = f64::from(t.total.into_scalar::<f32>());
        let contrastive = f64::from(t.matches.into_scalar::<f32>());
        assert!((total - contrastive - 2.0 * want).abs() < 1e-5, "the total adds the term × its weight");
        // Without the term it is zero and the total is the contrastive loss alone.
        let off = ContrastiveLoss::default().forward(&a, &b, std::slice::from_ref(&s));
        assert_eq!(off.softmax.into_scalar::<f32>(), 0.0);
        assert!((f64::from(off.total.into_scalar::<f32>()) - contrastive).abs() < 1e-7);
        // Identical descriptors and a sharp softmax: the true match takes all of it.
        let sharp = ContrastiveLoss {
            softmax: Some(SoftmaxTerm { weight: 1.0, queries: 8, temperature: 1e-3 }),
            ..Default::default()
        };
        let same = SampleIndices { match_a: vec![0, 1, 2], match_b: vec![0, 1, 2], ..Default::default() };
        let distinct = descriptors(&[0.0, 1.0, 0.0, -1.0, 0.5, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0], &device);
        let ce = sharp.forward(&distinct, &distinct, &[same]).softmax.into_scalar::<f32>();
        assert!(ce.abs() < 1e-4, "{ce}");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let device = Device::flex().autodiff();
        let values: Vec<f32> = (0..12).map(|i| ((i * 7 % 5) as f32 - 2.0) * 0.13).collect();
        let other: Vec<f32> = (0..12).map(|i| ((i * 3 % 7) as f32 - 3.0) * 0.09).collect();
        let s = vec![SampleIndices {
            match_a: vec![0, 4],
            match_b: vec![1, 5],
            non_match_a: vec![2, 3],
            non_match_b: vec![0, 4],
            non_match_background: vec![false, true],
        }];
        for loss in [
            ContrastiveLoss { margin: 0.8, ..Default::default() },
            ContrastiveLoss { margin: 0.8, background_weight: Some(2.5), ..Default::default() },
            ContrastiveLoss {
                margin: 0.8,
                background_weight: Some(2.5),
                background_margin: Some(1.3),
                ..Default::default()
            },
            ContrastiveLoss {
                margin: 0.8,
                softmax: Some(SoftmaxTerm { weight: 0.7, queries: 2, temperature: 0.3 }),
                ..Default::default()
            },
        ] {
            let b = descriptors(&other, &device);
            let eval = |v: &[f32]| loss.forward(&descriptors(v, &device), &b, &s).total.into_scalar::<f32>();
            let a = descriptors(&values, &device).require_grad();
            let grads = loss.forward(&a, &b, &s).total.backward();
            let g = a.grad(&grads).expect("a has a gradient").into_data().try_into_vec::<f32>().unwrap();
            for i in 0..12 {
                let (mut up, mut down) = (values.clone(), values.clone());
                up[i] += 1e-3;
                down[i] -= 1e-3;
                let numeric = (eval(&up) - eval(&down)) / 2e-3;
                assert!((numeric - g[i]).abs() < 2e-3, "d/dx{i}: analytic {} numeric {numeric}", g[i]);
            }
        }
    }
}
