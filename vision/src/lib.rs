//! Value types of the vision domain that flow between operators, their cache codecs
//! ([`codec`]) and the bridge to OpenCV ([`cv`]).

use std::borrow::Cow;
use std::sync::Arc;

use descry_graph::value::{PortValue, TypedValue, ValueType};
use half::slice::HalfFloatSliceExt;
use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

pub mod codec;
pub mod cv;

/// Which part of a video a frame belongs to (the paper trains on the first half of each
/// video and tests on the second).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training frames.
    Train,
    /// Held-out test frames.
    Test,
}

/// One frame of a sequence: its index in the original source and its pixels.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Position in the source (file order, or frame number in a video).
    pub index: usize,
    /// The RGB image (shared: selecting frames never copies pixels).
    pub image: Arc<RgbImage>,
    /// The frame's split, when the source defines one.
    pub split: Option<Split>,
}

/// Pinhole camera intrinsics in pixels (pixel centres at half-integers).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

/// Where a sequence comes from (recorded with results; used to group evaluations).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeqInfo {
    /// Name of the video or dataset.
    pub name: String,
    /// The object shown, when known (rendered data).
    pub object: Option<String>,
    /// The background, when known (rendered data).
    pub background: Option<String>,
    /// The camera, when known.
    pub camera: Option<Intrinsics>,
}

/// An ordered sequence of RGB frames that all have the same size.
#[derive(Clone, Debug)]
pub struct FrameSeq {
    /// The frames, in time order.
    pub frames: Vec<Frame>,
    /// Frames per second of the sequence, when known.
    pub fps: Option<f64>,
    /// Provenance.
    pub info: SeqInfo,
}

impl FrameSeq {
    /// Width and height of the frames (`(0, 0)` for an empty sequence).
    pub fn size(&self) -> (u32, u32) {
        self.frames.first().map(|f| f.image.dimensions()).unwrap_or((0, 0))
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

impl PortValue for FrameSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let (w, h) = self.size();
        match self.fps {
            Some(fps) => format!("{} frames {w}×{h} at {fps} fps", self.len()),
            None => format!("{} frames {w}×{h}", self.len()),
        }
    }
}

impl TypedValue for FrameSeq {
    const TYPE: ValueType = ValueType { name: "frames", doc: "a sequence of RGB frames of one size" };
}

/// Per-frame binary masks (255 = object / valid, 0 = not), aligned with a frame sequence.
#[derive(Clone, Debug)]
pub struct MaskSeq {
    /// Source frame index of each mask.
    pub indices: Vec<usize>,
    /// The masks.
    pub masks: Vec<Arc<GrayImage>>,
}

impl MaskSeq {
    /// The mask of source frame `index`, if the sequence has one.
    pub fn mask_of(&self, index: usize) -> Option<&GrayImage> {
        self.indices.iter().position(|&i| i == index).map(|k| self.masks[k].as_ref())
    }
}

impl PortValue for MaskSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let (w, h) = self.masks.first().map(|m| m.dimensions()).unwrap_or((0, 0));
        let on: u64 = self.masks.iter().map(|m| m.pixels().filter(|p| p.0[0] > 127).count() as u64).sum();
        let total: u64 = self.masks.iter().map(|m| u64::from(m.width()) * u64::from(m.height())).sum();
        let share = if total > 0 { 100.0 * on as f64 / total as f64 } else { 0.0 };
        format!("{} masks {w}×{h}, {share:.1}% set", self.masks.len())
    }
}

impl TypedValue for MaskSeq {
    const TYPE: ValueType = ValueType { name: "masks", doc: "per-frame binary masks (object or validity)" };
}

/// A dense map of 3-vectors per pixel, row-major `[x, y, z]` triples.
#[derive(Clone, Debug, PartialEq)]
pub struct CoordMap {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` values; NaN where no surface is seen.
    pub data: Vec<f32>,
}

impl CoordMap {
    /// The 3-D point at pixel (x, y), `None` on background.
    pub fn get(&self, x: u32, y: u32) -> Option<[f32; 3]> {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        let p = [self.data[i], self.data[i + 1], self.data[i + 2]];
        (!p[0].is_nan()).then_some(p)
    }
}

/// Per-frame object-coordinate maps: the object-space surface point seen at each pixel.
#[derive(Clone, Debug)]
pub struct CoordSeq {
    /// Source frame index of each map.
    pub indices: Vec<usize>,
    /// The maps.
    pub maps: Vec<Arc<CoordMap>>,
    /// Split of each map's frame, where the source knows it (empty otherwise).
    pub splits: Vec<Option<Split>>,
}

impl CoordSeq {
    /// The map of source frame `index`, if the sequence has one.
    pub fn of_frame(&self, index: usize) -> Option<&CoordMap> {
        self.indices.iter().position(|&i| i == index).map(|k| self.maps[k].as_ref())
    }

    /// Split of the map at position `k`, if known.
    pub fn split(&self, k: usize) -> Option<Split> {
        self.splits.get(k).copied().flatten()
    }
}

impl PortValue for CoordSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let (w, h) = self.maps.first().map(|m| (m.width, m.height)).unwrap_or((0, 0));
        format!("{} coordinate maps {w}×{h}", self.maps.len())
    }
}

impl TypedValue for CoordSeq {
    const TYPE: ValueType =
        ValueType { name: "coords", doc: "per-frame object-coordinate maps (float32 H×W×3, NaN on background)" };
}

/// A dense optical-flow field: per pixel the displacement `(dx, dy)` to the next frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowField {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 2` values, row-major `(dx, dy)` pairs.
    pub data: Vec<f32>,
}

impl FlowField {
    /// A zero field.
    pub fn zeros(width: u32, height: u32) -> Self {
        FlowField { width, height, data: vec![0.0; width as usize * height as usize * 2] }
    }

    /// The displacement at pixel (x, y).
    pub fn get(&self, x: u32, y: u32) -> [f32; 2] {
        let i = 2 * (y as usize * self.width as usize + x as usize);
        [self.data[i], self.data[i + 1]]
    }
}

/// Flow from each frame to the next: `fields[i]` maps frame `from[i]` to frame `to[i]`.
#[derive(Clone, Debug)]
pub struct FlowSeq {
    /// Source index of the first frame of each pair.
    pub from: Vec<usize>,
    /// Source index of the second frame of each pair.
    pub to: Vec<usize>,
    /// The flow fields.
    pub fields: Vec<Arc<FlowField>>,
}

impl PortValue for FlowSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let (w, h) = self.fields.first().map(|f| (f.width, f.height)).unwrap_or((0, 0));
        format!("{} flow fields {w}×{h}", self.fields.len())
    }
}

impl TypedValue for FlowSeq {
    const TYPE: ValueType =
        ValueType { name: "flow", doc: "optical flow fields between frame pairs (dx, dy per pixel)" };
}

/// One query pixel of frame A and its ground-truth match in frame B (if visible there).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PixelMatch {
    /// Pixel (x, y) in A.
    pub a: [u32; 2],
    /// Pixel (x, y) in B, `None` when the surface point is not visible in B.
    pub b: Option<[u32; 2]>,
}

/// Ground-truth matches between two frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairMatches {
    /// Source index of frame A.
    pub a: usize,
    /// Source index of frame B.
    pub b: usize,
    /// The query pixels and their matches.
    pub matches: Vec<PixelMatch>,
}

/// Ground-truth correspondences for a set of frame pairs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MatchSet {
    /// One entry per frame pair.
    pub pairs: Vec<PairMatches>,
    /// B's frames come from a second sequence (another video of the object), not A's.
    pub across: bool,
}

impl PortValue for MatchSet {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let queries: usize = self.pairs.iter().map(|p| p.matches.len()).sum();
        let visible: usize = self.pairs.iter().flat_map(|p| &p.matches).filter(|m| m.b.is_some()).count();
        format!("{} pairs, {queries} queries, {visible} visible in B", self.pairs.len())
    }
}

impl TypedValue for MatchSet {
    const TYPE: ValueType = ValueType { name: "matches", doc: "ground-truth pixel correspondences for frame pairs" };
}

/// How many samples survived each rejection step of a frame pair.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SampleStats {
    /// Candidate match pixels drawn on A's object.
    pub drawn: usize,
    /// Rejected: the flow leads out of the image.
    pub out_of_image: usize,
    /// Rejected: the flow is marked invalid there.
    pub invalid_flow: usize,
    /// Rejected: the flow lands off the object in B.
    pub off_object: usize,
    /// Matches kept.
    pub matches: usize,
    /// Non-matches drawn (for the kept matches), those on the background included.
    pub non_matches: usize,
    /// Of those, the non-matches drawn on B's background.
    pub background_non_matches: usize,
}

/// A pixel position (x, y) of a training sample, 16 bits a coordinate: `sample.pairs` refuses
/// frames over 65 535 pixels a side. Half the memory of 32-bit positions: a paper-size run
/// with 225 pairs and 240 non-matches per match holds about 75 million of them per network
/// and draw (one per non-match).
pub type SamplePx = [u16; 2];

/// Training samples of one frame pair: the (augmented) images and pixel pairs.
#[derive(Clone, Debug)]
pub struct PairSamples {
    /// Source index of frame A.
    pub a: usize,
    /// Source index of frame B.
    pub b: usize,
    /// Image A.
    pub image_a: Arc<RgbImage>,
    /// Image B after augmentation (the coordinates below refer to it).
    pub image_b: Arc<RgbImage>,
    /// B was flipped horizontally / vertically.
    pub flipped: [bool; 2],
    /// Match pixels (x, y) in A.
    pub match_a: Vec<SamplePx>,
    /// Their matches (x, y) in B.
    pub match_b: Vec<SamplePx>,
    /// Per match (in the order of `match_a`): how many of its non-matches lie on B's object
    /// and how many on B's background. Each non-match starts from its match's pixel in A, so
    /// A's side is not stored (see [`PairSamples::non_matches`]).
    pub non_match_counts: Vec<[u16; 2]>,
    /// Non-match pixels in B, match after match, each match's object ones first.
    pub non_match_b: Vec<SamplePx>,
    /// Rejection counts.
    pub stats: SampleStats,
}

impl PairSamples {
    /// The non-matches as (pixel in A, pixel in B, on B's background), match after match,
    /// in the order of `non_match_b`.
    pub fn non_matches(&self) -> impl Iterator<Item = (SamplePx, SamplePx, bool)> + '_ {
        let per_match = self.match_a.iter().zip(&self.non_match_counts).flat_map(|(&a, &[object, background])| {
            let kinds = std::iter::repeat_n(false, object.into()).chain(std::iter::repeat_n(true, background.into()));
            kinds.map(move |on_background| (a, on_background))
        });
        per_match.zip(&self.non_match_b).map(|((a, on_background), &b)| (a, b, on_background))
    }
}

/// Training samples for a set of frame pairs, in one or more independent draws.
#[derive(Clone, Debug)]
pub struct SampleSet {
    /// One entry per frame pair and draw, draw after draw: the first `pairs.len() / draws`
    /// entries are draw 0.
    pub pairs: Vec<PairSamples>,
    /// Independent draws of every pair's samples and augmentation (at least 1); `train.fit`
    /// trains epoch e on draw e mod `draws`.
    pub draws: usize,
}

impl Default for SampleSet {
    fn default() -> Self {
        SampleSet { pairs: Vec::new(), draws: 1 }
    }
}

impl SampleSet {
    /// One draw's entries (`d` below `draws`), one per frame pair.
    pub fn draw(&self, d: usize) -> &[PairSamples] {
        let n = self.pairs.len() / self.draws.max(1);
        &self.pairs[d * n..(d + 1) * n]
    }

    /// Rejection counts summed over all pairs.
    pub fn totals(&self) -> SampleStats {
        self.pairs.iter().fold(SampleStats::default(), |t, p| SampleStats {
            drawn: t.drawn + p.stats.drawn,
            out_of_image: t.out_of_image + p.stats.out_of_image,
            invalid_flow: t.invalid_flow + p.stats.invalid_flow,
            off_object: t.off_object + p.stats.off_object,
            matches: t.matches + p.stats.matches,
            non_matches: t.non_matches + p.stats.non_matches,
            background_non_matches: t.background_non_matches + p.stats.background_non_matches,
        })
    }
}

impl PortValue for SampleSet {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let t = self.totals();
        format!(
            "{} pairs{}, {} matches, {} non-matches{} (of {} drawn: {} left the image, {} invalid flow, {} off the object)",
            self.draw(0).len(),
            if self.draws > 1 { format!(" × {} draws", self.draws) } else { String::new() },
            t.matches,
            t.non_matches,
            if t.background_non_matches > 0 {
                format!(" ({} on the background)", t.background_non_matches)
            } else {
                String::new()
            },
            t.drawn,
            t.out_of_image,
            t.invalid_flow,
            t.off_object
        )
    }
}

impl TypedValue for SampleSet {
    const TYPE: ValueType = ValueType {
        name: "samples",
        doc: "pixel matches and non-matches for frame pairs, with the (augmented) images",
    };
}

/// How a descriptor image stores its values (see [`DescriptorValues`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// 32-bit floats (4 bytes a value).
    #[default]
    F32,
    /// 16-bit floats (2 bytes a value, about three significant digits).
    F16,
}

/// The stored values of a descriptor image, row-major and pixel-interleaved.
#[derive(Clone, Debug, PartialEq)]
pub enum DescriptorValues {
    /// 32-bit floats.
    F32(Vec<f32>),
    /// 16-bit floats: half the memory.
    F16(Vec<half::f16>),
    /// Bytes, each standing for `byte × scale`: a quarter of the memory and exact for
    /// descriptors that are quantised already (OpenCV's SIFT).
    U8 {
        /// The bytes.
        bytes: Vec<u8>,
        /// The value of byte 1.
        scale: f32,
    },
    /// Other descriptor images' values, interleaved per pixel and scaled as they are read:
    /// `model.ensemble`'s join, which shares its inputs' memory instead of copying it.
    Joined(JoinedValues),
}

/// The parts of a [`DescriptorValues::Joined`] image: pixel p holds each part's descriptor
/// of pixel p in turn, part i's values multiplied by its scale and rounded to `precision`
/// (so they read exactly as a copy stored at that precision would).
#[derive(Clone, Debug, PartialEq)]
pub struct JoinedValues {
    parts: Vec<Arc<DescriptorMap>>,
    scales: Vec<f32>,
    precision: Precision,
}

impl JoinedValues {
    /// Joins `parts` (one or more images of one size), scaling part i by `scales[i]`.
    pub fn new(parts: Vec<Arc<DescriptorMap>>, scales: Vec<f32>, precision: Precision) -> Result<Self, String> {
        let Some(first) = parts.first() else { return Err("nothing to join".into()) };
        let (w, h) = (first.width, first.height);
        if let Some((i, m)) = parts.iter().enumerate().find(|(_, m)| (m.width, m.height) != (w, h)) {
            return Err(format!(
                "input {i} is {}×{}, input 0 {w}×{h}: join descriptor images of one size",
                m.width, m.height
            ));
        }
        if scales.len() != parts.len() {
            return Err(format!("{} scales for {} parts", scales.len(), parts.len()));
        }
        if parts.iter().all(|m| m.dim == 0) {
            return Err("every input has 0 channels: join descriptor images with channels".into());
        }
        Ok(JoinedValues { parts, scales, precision })
    }

    /// Channels per pixel: the parts' channels together.
    pub fn dim(&self) -> usize {
        self.parts.iter().map(|m| m.dim).sum()
    }

    /// Pixels of each part.
    fn pixels(&self) -> usize {
        self.parts[0].width as usize * self.parts[0].height as usize
    }

    /// The copy the join stands for, stored at its precision (what the node cache keeps).
    pub fn stored(&self) -> DescriptorValues {
        DescriptorValues::from_f32(self.joined(0..self.pixels(), false), self.precision)
    }

    /// The joined values of pixels `px`, as a stored copy would read.
    fn values(&self, px: std::ops::Range<usize>) -> Vec<f32> {
        self.joined(px, self.precision == Precision::F16)
    }

    /// The scaled values of pixels `px`, rounded through float16 when `round`. Made a block
    /// of pixels at a time, so each part's converted values and the rounding stay in the
    /// processor's cache (one pass over the output, not three).
    fn joined(&self, px: std::ops::Range<usize>, round: bool) -> Vec<f32> {
        const BLOCK: usize = 512;
        let dim = self.dim();
        let mut out = vec![0.0f32; px.len() * dim];
        let mut h = vec![half::f16::ZERO; if round { BLOCK.min(px.len()) * dim } else { 0 }];
        for (b, block) in out.chunks_mut(BLOCK * dim).enumerate() {
            let start = px.start + b * BLOCK;
            let n = block.len() / dim;
            let mut offset = 0;
            for (m, &s) in self.parts.iter().zip(&self.scales) {
                let d = m.dim;
                let v = m.values.f32s(start * d..(start + n) * d);
                for (dst, src) in block.chunks_exact_mut(dim).zip(v.chunks_exact(d.max(1))) {
                    for (o, &x) in dst[offset..offset + d].iter_mut().zip(src) {
                        *o = x * s;
                    }
                }
                offset += d;
            }
            if round {
                // Through float16 and back (the slice conversions use the processor's
                // conversion instructions where it has them).
                let h = &mut h[..block.len()];
                h.convert_from_f32_slice(block);
                h.convert_to_f32_slice(block);
            }
        }
        out
    }

    /// Values `range` (in values, not pixels).
    fn f32s(&self, range: std::ops::Range<usize>) -> Vec<f32> {
        let dim = self.dim();
        let (first, end) = (range.start / dim, range.end.div_ceil(dim));
        let mut v = self.values(first..end);
        let skip = range.start - first * dim;
        v.truncate(skip + range.len());
        v.drain(..skip);
        v
    }
}

impl DescriptorValues {
    /// `data` stored at `precision`.
    pub fn from_f32(data: Vec<f32>, precision: Precision) -> Self {
        match precision {
            Precision::F32 => DescriptorValues::F32(data),
            Precision::F16 => {
                let mut out = vec![half::f16::ZERO; data.len()];
                out.convert_from_f32_slice(&data);
                DescriptorValues::F16(out)
            }
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            DescriptorValues::F32(v) => v.len(),
            DescriptorValues::F16(v) => v.len(),
            DescriptorValues::U8 { bytes, .. } => bytes.len(),
            DescriptorValues::Joined(j) => j.pixels() * j.dim(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of memory the values hold themselves (a joined image none: its parts' memory
    /// is theirs).
    pub fn memory(&self) -> usize {
        match self {
            DescriptorValues::F32(v) => v.len() * 4,
            DescriptorValues::F16(v) => v.len() * 2,
            DescriptorValues::U8 { bytes, .. } => bytes.len(),
            DescriptorValues::Joined(_) => 0,
        }
    }

    /// Values `range` as 32-bit floats: borrowed when stored so, converted otherwise.
    pub fn f32s(&self, range: std::ops::Range<usize>) -> Cow<'_, [f32]> {
        match self {
            DescriptorValues::F32(v) => Cow::Borrowed(&v[range]),
            DescriptorValues::F16(v) => {
                let mut out = vec![0.0; range.len()];
                v[range].convert_to_f32_slice(&mut out);
                Cow::Owned(out)
            }
            DescriptorValues::U8 { bytes, scale } => {
                Cow::Owned(bytes[range].iter().map(|&b| b as f32 * scale).collect())
            }
            DescriptorValues::Joined(j) => Cow::Owned(j.f32s(range)),
        }
    }

    /// Every value as a 32-bit float.
    pub fn to_f32(&self) -> Cow<'_, [f32]> {
        self.f32s(0..self.len())
    }
}

/// A dense descriptor image: `dim` values per pixel, row-major, pixel-interleaved.
#[derive(Clone, Debug, PartialEq)]
pub struct DescriptorMap {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Channels per pixel.
    pub dim: usize,
    /// `width * height * dim` values.
    pub values: DescriptorValues,
}

impl DescriptorMap {
    /// A descriptor image of 32-bit floats.
    pub fn f32(width: u32, height: u32, dim: usize, data: Vec<f32>) -> Self {
        DescriptorMap { width, height, dim, values: DescriptorValues::F32(data) }
    }

    /// The descriptor of pixel (x, y), as 32-bit floats.
    pub fn get(&self, x: u32, y: u32) -> Cow<'_, [f32]> {
        let i = (y as usize * self.width as usize + x as usize) * self.dim;
        self.values.f32s(i..i + self.dim)
    }
}

/// Per-frame descriptor images.
#[derive(Clone, Debug)]
pub struct DescriptorSeq {
    /// Source frame index of each map.
    pub indices: Vec<usize>,
    /// The maps.
    pub maps: Vec<Arc<DescriptorMap>>,
}

impl PortValue for DescriptorSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let m = self.maps.first();
        let (w, h, d) = m.map(|m| (m.width, m.height, m.dim)).unwrap_or((0, 0, 0));
        let joined = self.maps.iter().filter(|m| matches!(m.values, DescriptorValues::Joined(_))).count();
        let mib = self.maps.iter().map(|m| m.values.memory()).sum::<usize>() as f64 / (1 << 20) as f64;
        let held = if joined == 0 {
            format!("{mib:.1} MiB")
        } else {
            format!("{mib:.1} MiB; {joined} joined from their inputs' memory without a copy")
        };
        format!("{} descriptor images {w}×{h}×{d} ({held})", self.maps.len())
    }
}

impl TypedValue for DescriptorSeq {
    const TYPE: ValueType = ValueType {
        name: "descriptors",
        doc: "per-frame dense descriptor images (H×W×D values: float32, float16 or scaled bytes)",
    };
}

/// A detected keypoint with its descriptor.
#[derive(Clone, Debug, PartialEq)]
pub struct Keypoint {
    /// Sub-pixel x.
    pub x: f32,
    /// Sub-pixel y.
    pub y: f32,
    /// Diameter of the described region (pixels).
    pub size: f32,
    /// Orientation in degrees.
    pub angle: f32,
    /// Detector response (higher = stronger).
    pub response: f32,
    /// The descriptor (unit length).
    pub descriptor: Vec<f32>,
}

impl Keypoint {
    /// The pixel containing the keypoint, clamped into a `width`×`height` image.
    pub fn pixel(&self, width: u32, height: u32) -> [u32; 2] {
        let c = |v: f32, n: u32| (v.round().max(0.0) as u32).min(n.saturating_sub(1));
        [c(self.x, width), c(self.y, height)]
    }
}

/// Per-frame keypoints.
#[derive(Clone, Debug)]
pub struct KeypointSeq {
    /// Source frame index of each list.
    pub indices: Vec<usize>,
    /// Frame size (width, height) the keypoints were detected in.
    pub size: (u32, u32),
    /// The keypoints of each frame.
    pub frames: Vec<Arc<Vec<Keypoint>>>,
}

impl PortValue for KeypointSeq {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let total: usize = self.frames.iter().map(|k| k.len()).sum();
        format!("{total} keypoints in {} frames", self.frames.len())
    }
}

impl TypedValue for KeypointSeq {
    const TYPE: ValueType =
        ValueType { name: "keypoints", doc: "per-frame keypoints (position, size, angle) with descriptors" };
}
