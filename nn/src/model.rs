//! A descriptor network with its architecture and training steps ([`DescriptorModel`]),
//! what it computes for a batch of images ([`DenseDescriptors`]), and its weights as
//! SafeTensors bytes, from which an equal network is rebuilt.

use std::sync::Mutex;

use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};

use super::fcn::{images_to_tensor, Decoder, Encoder, Fcn};

/// The architecture of a descriptor network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Architecture {
    /// Encoder.
    pub encoder: Encoder,
    /// Decoder layout (absent in values written before it existed: descry's batch-norm one).
    #[serde(default)]
    pub decoder: Decoder,
    /// Descriptor channels.
    pub dim: usize,
}

impl Architecture {
    /// A network of this architecture drawn from `seed` (see [`Fcn::seeded`]).
    pub fn network(&self, device: &Device, seed: u64) -> Fcn {
        Fcn::seeded_with(self.encoder, self.decoder, self.dim, device, seed)
    }

    /// How messages name it: "a resnet34 network (batchnorm decoder) with 16 channels".
    pub fn describe(&self) -> String {
        format!("a {} network ({} decoder) with {} channels", self.encoder.name(), self.decoder.name(), self.dim)
    }
}

/// Test-time flip averaging (`model.describe`'s `flips`): each frame is also described
/// flipped, the flipped descriptor image flipped back, and the unit descriptors of all the
/// passes summed and renormalised per pixel. `sample.pairs` trains descriptors that flips
/// leave in place (B flipped, its coordinates with it), so the passes describe the same
/// points; averaging them can lower what one pass alone gets wrong (at 320×240 it barely
/// moved the paper's tables: docs/results.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flips {
    /// One pass per frame (the paper's).
    #[default]
    None,
    /// Two passes: the frame and its mirror image (left-right).
    Horizontal,
    /// Two passes: the frame and its upside-down image.
    Vertical,
    /// Four passes: the frame, left-right, upside-down and both.
    Both,
}

impl Flips {
    /// The passes, each as (left-right, upside-down) flips of the frame; the first is the frame itself.
    pub fn passes(self) -> &'static [(bool, bool)] {
        match self {
            Flips::None => &[(false, false)],
            Flips::Horizontal => &[(false, false), (true, false)],
            Flips::Vertical => &[(false, false), (false, true)],
            Flips::Both => &[(false, false), (true, false), (false, true), (true, true)],
        }
    }
}

/// `x` (`[N, C, H, W]`) flipped left-right and/or upside-down.
fn flipped(x: Tensor<4>, (horizontal, vertical): (bool, bool)) -> Tensor<4> {
    match (horizontal, vertical) {
        (false, false) => x,
        (true, false) => x.flip([3]),
        (false, true) => x.flip([2]),
        (true, true) => x.flip([2, 3]),
    }
}

/// A descriptor network, its architecture and how it was made (it runs on whichever backend a node asks for).
pub struct DescriptorModel {
    /// Architecture.
    pub arch: Architecture,
    /// The network (a lock, because burn modules are used from one thread at a time).
    pub net: Mutex<Fcn>,
    /// Optimiser steps it was trained for (0 = untrained).
    pub steps: usize,
}

/// The descriptor image of one frame, pixel-interleaved (`dim` values per pixel, rows top
/// to bottom), unit length per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseDescriptors {
    /// Width in pixels (the frame's).
    pub width: u32,
    /// Height in pixels (the frame's).
    pub height: u32,
    /// Descriptor channels.
    pub dim: usize,
    /// `width · height · dim` values.
    pub values: Vec<f32>,
}

impl DescriptorModel {
    /// The weights as SafeTensors bytes (what a cache stores; the same weights give the same bytes).
    pub fn safetensors(&self) -> Result<Vec<u8>, String> {
        let net = self.net.lock().unwrap_or_else(|e| e.into_inner());
        let mut store = SafetensorsStore::from_bytes(None).clear_metadata().metadata("producer", "descry (burn 0.22)");
        net.save_into(&mut store).map_err(|e| format!("cannot serialise the network: {e}"))?;
        store.get_bytes().map_err(|e| format!("cannot serialise the network: {e}"))
    }

    /// The network of `arch` with SafeTensors `bytes` from [`DescriptorModel::safetensors`]
    /// (on `flex`; callers move it to their device), trained for `steps`; refuses bytes
    /// that do not fit the architecture exactly.
    pub fn from_safetensors(arch: Architecture, steps: usize, bytes: Vec<u8>) -> Result<Self, String> {
        let device = Device::flex();
        let mut net = arch.network(&device, 0);
        let mut store = SafetensorsStore::from_bytes(Some(bytes)).allow_partial(false).validate(true);
        let applied = net.load_from(&mut store).map_err(|e| format!("weights: {e}"))?;
        if !applied.missing.is_empty() || !applied.errors.is_empty() || !applied.unused.is_empty() {
            return Err(format!("the weights do not fit {}", arch.describe()));
        }
        Ok(DescriptorModel { arch, net: Mutex::new(net.valid()), steps })
    }

    /// Descriptors of `images` (all of one size), in inference mode, `batch` at a time, on
    /// `device`, averaged over the passes of `flips`. With `scale` ≠ 1
    /// each image is resized by it first (bilinear) and its descriptor image resized back to
    /// the image's size (bilinear) and renormalised per pixel; 1 is the plain pass, bit for bit.
    pub fn describe(
        &self,
        images: &[&image::RgbImage],
        batch: usize,
        device: &Device,
        flips: Flips,
        scale: f32,
    ) -> Result<Vec<DenseDescriptors>, String> {
        let net = self.net.lock().unwrap_or_else(|e| e.into_inner()).valid().to_device(device);
        let mut out = Vec::with_capacity(images.len());
        for chunk in images.chunks(batch.max(1)) {
            let (width, height) = chunk.first().map(|i| i.dimensions()).unwrap_or((0, 0));
            let scaled: Vec<image::RgbImage>;
            let input = if scale == 1.0 {
                images_to_tensor(chunk, device)
            } else {
                let (sw, sh) = scaled_size(width, height, scale);
                scaled = chunk
                    .iter()
                    .map(|i| image::imageops::resize(*i, sw, sh, image::imageops::FilterType::Triangle))
                    .collect();
                images_to_tensor(&scaled.iter().collect::<Vec<_>>(), device)
            };
            let desc = match flips {
                // One pass as before: no renormalisation, so its numbers stay the same to the bit.
                Flips::None => net.forward(input),
                _ => {
                    let sum = flips
                        .passes()
                        .iter()
                        .map(|&pass| flipped(net.forward(flipped(input.clone(), pass)), pass))
                        .reduce(|a, b| a + b)
                        .expect("every flip setting has at least one pass");
                    let norm = sum.clone().powi_scalar(2).sum_dim(1).sqrt().clamp_min(1e-12);
                    sum / norm
                }
            };
            let [n, d, h, w] = desc.dims();
            // [N, D, H, W] → [N, H, W, D]: pixel-interleaved maps.
            let data = desc
                .permute([0, 2, 3, 1])
                .into_data()
                .try_into_vec::<f32>()
                .map_err(|e| format!("cannot read the network's output as float32: {e:?}"))?;
            let plane = h * w * d;
            for k in 0..n {
                let map = &data[k * plane..(k + 1) * plane];
                let values = if scale == 1.0 {
                    map.to_vec()
                } else {
                    resize_descriptors(map, (w, h), d, (width as usize, height as usize))
                };
                // The network's output has its input's size, so at scale 1 that is the frame's.
                out.push(DenseDescriptors { width, height, dim: d, values });
            }
        }
        Ok(out)
    }
}

/// The size a `width`×`height` image is described at under `scale` (rounded, at least 1×1).
pub fn scaled_size(width: u32, height: u32, scale: f32) -> (u32, u32) {
    let side = |v: u32| ((v as f32 * scale).round() as u32).max(1);
    (side(width), side(height))
}

/// A pixel-interleaved `from` (width, height) descriptor image of `dim` channels resized
/// bilinearly to `to` (pixel centres aligned, edges clamped), each pixel renormalised to unit
/// length (interpolating unit vectors shortens them).
fn resize_descriptors(map: &[f32], from: (usize, usize), dim: usize, to: (usize, usize)) -> Vec<f32> {
    let ((fw, fh), (tw, th)) = (from, to);
    // Source coordinate, its two neighbours and the weight of the second, along one axis.
    let taps = |f: usize, n: usize| -> Vec<(usize, usize, f32)> {
        (0..n)
            .map(|i| {
                let s = ((i as f32 + 0.5) * f as f32 / n as f32 - 0.5).clamp(0.0, (f - 1) as f32);
                let lo = s.floor() as usize;
                (lo, (lo + 1).min(f - 1), s - lo as f32)
            })
            .collect()
    };
    let (xs, ys) = (taps(fw, tw), taps(fh, th));
    let mut out = vec![0.0f32; tw * th * dim];
    for (y, &(y0, y1, fy)) in ys.iter().enumerate() {
        for (x, &(x0, x1, fx)) in xs.iter().enumerate() {
            let px = &mut out[(y * tw + x) * dim..(y * tw + x + 1) * dim];
            for (&(sy, sx), wgt) in [(y0, x0), (y0, x1), (y1, x0), (y1, x1)].iter().zip([
                (1.0 - fy) * (1.0 - fx),
                (1.0 - fy) * fx,
                fy * (1.0 - fx),
                fy * fx,
            ]) {
                let src = &map[(sy * fw + sx) * dim..(sy * fw + sx + 1) * dim];
                for (o, v) in px.iter_mut().zip(src) {
                    *o += wgt * v;
                }
            }
            let norm = px.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
            px.iter_mut().for_each(|v| *v /= norm);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fcn::Encoder;

    #[test]
    fn the_safetensors_bytes_rebuild_the_same_network() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Plain, dim: 3 };
        let model = DescriptorModel { arch, net: Mutex::new(arch.network(&device, 5).valid()), steps: 7 };
        let bytes = model.safetensors().unwrap();
        assert_eq!(bytes, model.safetensors().unwrap(), "the same weights give the same bytes");
        let back = DescriptorModel::from_safetensors(arch, 7, bytes.clone()).unwrap();
        assert_eq!((back.arch, back.steps), (arch, 7));
        let img = image::RgbImage::from_fn(32, 32, |x, y| image::Rgb([x as u8 * 8, y as u8 * 8, 90]));
        let da = model.describe(&[&img], 1, &device, Flips::None, 1.0).unwrap();
        let db = back.describe(&[&img], 1, &device, Flips::None, 1.0).unwrap();
        assert_eq!(da, db, "the rebuilt network computes the same descriptors (batch-norm state included)");
        let other = Architecture { dim: 4, ..arch };
        let err = DescriptorModel::from_safetensors(other, 7, bytes).err().unwrap();
        assert!(err.contains("weights"), "{err}");
    }

    /// An untrained 4-channel ResNet-18 network with `decoder`, and a 37×29 test image (not
    /// a multiple of the network's stride, so it is padded inside the network).
    fn untrained_and_image(decoder: Decoder, device: &Device) -> (DescriptorModel, image::RgbImage) {
        let arch = Architecture { encoder: Encoder::Resnet18, decoder, dim: 4 };
        let model = DescriptorModel { arch, net: Mutex::new(arch.network(device, 3).valid()), steps: 0 };
        let img = image::RgbImage::from_fn(37, 29, |x, y| image::Rgb([(x * 7) as u8, (y * 9) as u8, (x * y) as u8]));
        (model, img)
    }

    #[test]
    fn flip_averaging_is_flip_equivariant_and_unit_length() {
        let device = Device::flex();
        // The padding makes a pass on the mirror image other than the mirror of a pass on
        // the image; the average over the passes is the mirror.
        let (model, img) = untrained_and_image(Decoder::Resize, &device);
        let mirror = image::imageops::flip_horizontal(&img);
        let upside = image::imageops::flip_vertical(&img);
        let describe = |i: &image::RgbImage, f: Flips| model.describe(&[i], 1, &device, f, 1.0).unwrap().remove(0);
        let at = |m: &DenseDescriptors, x: u32, y: u32| {
            let i = ((y * m.width + x) as usize) * m.dim;
            m.values[i..i + m.dim].to_vec()
        };
        let plain = describe(&img, Flips::None);
        let plain_mirror = describe(&mirror, Flips::None);
        let averaged = describe(&img, Flips::Horizontal);
        let averaged_mirror = describe(&mirror, Flips::Horizontal);
        let both = describe(&img, Flips::Both);
        let both_upside = describe(&upside, Flips::Both);
        let mut differs = false;
        for y in 0..29 {
            for x in 0..37 {
                // Two passes add the same two images in either order: exactly equal.
                assert_eq!(at(&averaged, x, y), at(&averaged_mirror, 36 - x, y), "at ({x}, {y})");
                // Four passes add the same four in another order: equal to rounding.
                for (a, b) in at(&both, x, y).iter().zip(at(&both_upside, x, 28 - y)) {
                    assert!((a - b).abs() < 1e-5, "at ({x}, {y}): {a} against {b}");
                }
                for m in [&averaged, &both] {
                    let norm: f32 = at(m, x, y).iter().map(|v| v * v).sum::<f32>().sqrt();
                    assert!((norm - 1.0).abs() < 1e-5, "|d| = {norm} at ({x}, {y})");
                }
                let (p, q) = (at(&plain, x, y), at(&plain_mirror, 36 - x, y));
                differs |= p.iter().zip(&q).any(|(a, b)| (a - b).abs() > 1e-4);
            }
        }
        assert!(differs, "an untrained network is not flip-equivariant by itself, so the test means something");
        assert_eq!(Flips::None.passes().len(), 1);
        assert_eq!(Flips::Both.passes().len(), 4);
    }

    #[test]
    fn the_batch_size_changes_no_descriptor() {
        // `batch` trades memory for speed only: every frame's descriptors are the same to
        // the bit however the frames are grouped (batch items are computed apart, each
        // product summed in one order), at scale 1 and scaled, so a large scale can be run
        // one frame per pass without changing a number.
        let device = Device::flex();
        let (model, img) = untrained_and_image(Decoder::Resize, &device);
        let images = [img.clone(), image::imageops::flip_vertical(&img), image::imageops::rotate180(&img)];
        let refs: Vec<&image::RgbImage> = images.iter().collect();
        for scale in [1.0, 1.5] {
            let one = model.describe(&refs, 1, &device, Flips::None, scale).unwrap();
            assert_eq!(one.len(), 3);
            assert_ne!(one[0], one[1], "the frames differ, so a mix-up would show");
            for batch in [2, 3] {
                let grouped = model.describe(&refs, batch, &device, Flips::None, scale).unwrap();
                assert_eq!(grouped, one, "batch {batch} at scale {scale}");
            }
        }
    }

    #[test]
    fn descriptor_resizing_interpolates_between_pixel_centres_and_renormalises() {
        // Two 2-channel pixels, (1, 0) and (0, 1), stretched to four: the outer two sit
        // beyond the first and last centre (clamped), the inner two a quarter of the way.
        let out = resize_descriptors(&[1.0, 0.0, 0.0, 1.0], (2, 1), 2, (4, 1));
        let inner = [0.75f32 / 0.625f32.sqrt(), 0.25 / 0.625f32.sqrt()];
        let want = [1.0, 0.0, inner[0], inner[1], inner[1], inner[0], 0.0, 1.0];
        for (o, w) in out.iter().zip(want) {
            assert!((o - w).abs() < 1e-6, "{out:?} against {want:?}");
        }
        // The same size gives the map back.
        let unit = [0.6f32, 0.8, 0.0, 1.0, 1.0, 0.0];
        assert_eq!(resize_descriptors(&unit, (3, 1), 2, (3, 1)), unit.to_vec());
        assert_eq!(scaled_size(320, 240, 0.75), (240, 180));
        assert_eq!(scaled_size(3, 2, 0.25), (1, 1));
    }

    #[test]
    fn a_scaled_pass_gives_unit_descriptors_at_the_frames_size() {
        let device = Device::flex();
        let (model, img) = untrained_and_image(Decoder::Batchnorm, &device);
        let plain = model.describe(&[&img], 1, &device, Flips::None, 1.0).unwrap().remove(0);
        for scale in [0.5, 1.5] {
            let m = model.describe(&[&img], 1, &device, Flips::None, scale).unwrap().remove(0);
            assert_eq!((m.width, m.height, m.dim), (37, 29, 4));
            let v = &m.values;
            for px in v.chunks(4) {
                let norm = px.iter().map(|x| x * x).sum::<f32>().sqrt();
                assert!((norm - 1.0).abs() < 1e-5, "|d| = {norm} at scale {scale}");
            }
            assert_ne!(v, &plain.values, "scale {scale} describes another image than scale 1");
        }
    }
}
