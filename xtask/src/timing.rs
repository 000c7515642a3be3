//! What the kernel benchmarks share: a median timer, random `flex` tensors, and the table
//! cell that compares burn's result with descry's.

use std::time::Instant;

use burn::backend::flex::FlexTensor;
use burn::prelude::*;
use burn::tensor::Distribution;

/// The median of `v` (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median ms of `f` over `reps` runs after one untimed run, and its last result.
pub fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = f();
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        out = f();
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    (median(ms), out)
}

/// A `flex` tensor of `shape` with standard normal values.
pub fn random(shape: [usize; 4], device: &Device) -> FlexTensor {
    FlexTensor::from_data(Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), device).into_data())
}

/// One table cell: burn's and descry's times, the speed-up, and the largest difference of
/// descry's result from burn's relative to burn's largest magnitude.
pub fn compare((burn_ms, a): (f64, FlexTensor), (fast_ms, b): (f64, FlexTensor)) -> String {
    let (a, b) =
        (a.into_data().try_to_vec::<f32>().unwrap_or_default(), b.into_data().try_to_vec::<f32>().unwrap_or_default());
    let diff = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
    let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(f32::MIN_POSITIVE);
    format!("{burn_ms:.1} / {fast_ms:.1}  {:.2}× {:.0e}", burn_ms / fast_ms, diff / scale)
}
