//! Cache codecs of the vision value types (see `descry_graph::cache`): frames, masks,
//! coordinate maps, flow, ground-truth matches, training samples, descriptor images and
//! keypoints. Each writes its pixels raw (little-endian) with the sizes first, and decoding
//! checks every size against the bytes present, so a damaged entry is an error.
//! [`from_fns`] makes a codec of any other value type from two functions.

use std::sync::Arc;

use descry_graph::cache::{ByteReader, ByteWriter, CodecError, ValueCodec};
use descry_graph::registry::Registry;
use descry_graph::value::{TypedValue, Value, ValueType};
use image::{GrayImage, RgbImage};

use crate::{
    CoordMap, CoordSeq, DescriptorMap, DescriptorSeq, DescriptorValues, FlowField, FlowSeq, Frame, FrameSeq, Keypoint,
    KeypointSeq, MaskSeq, MatchSet, PairMatches, PairSamples, PixelMatch, SampleSet, SampleStats, SeqInfo, Split,
};

type Result<T> = std::result::Result<T, CodecError>;

/// A codec from a pair of functions.
struct FnCodec<T> {
    version: u32,
    encode: fn(&T, &mut ByteWriter),
    decode: fn(&mut ByteReader<'_>) -> Result<T>,
}

impl<T: TypedValue> ValueCodec for FnCodec<T> {
    fn value_type(&self) -> ValueType {
        T::TYPE
    }
    fn version(&self) -> u32 {
        self.version
    }
    fn encode(&self, value: &Value, out: &mut ByteWriter) -> Result<()> {
        let v =
            value.get::<T>().ok_or_else(|| CodecError(format!("a {} value, not {}", value.value_type(), T::TYPE)))?;
        (self.encode)(v, out);
        Ok(())
    }
    fn decode(&self, input: &mut ByteReader<'_>) -> Result<Value> {
        (self.decode)(input).map(Value::new)
    }
}

fn codec<T: TypedValue>(
    encode: fn(&T, &mut ByteWriter),
    decode: fn(&mut ByteReader<'_>) -> Result<T>,
) -> Arc<dyn ValueCodec> {
    from_fns(1, encode, decode)
}

/// The codec of value type `T`, at format `version` (bump it when the bytes change), that
/// writes with `encode` and reads with `decode`.
pub fn from_fns<T: TypedValue>(
    version: u32,
    encode: fn(&T, &mut ByteWriter),
    decode: fn(&mut ByteReader<'_>) -> Result<T>,
) -> Arc<dyn ValueCodec> {
    Arc::new(FnCodec { version, encode, decode })
}

/// Registers the codecs of every value type defined in this crate that is worth caching.
pub fn register_codecs(registry: &mut Registry) {
    registry.register_codec(codec(put_frames, get_frames));
    registry.register_codec(codec(put_masks, get_masks));
    registry.register_codec(codec(put_coords, get_coords));
    registry.register_codec(codec(put_flow, get_flow));
    registry.register_codec(codec(put_matches, get_matches));
    // 2: the count of background non-matches; 4: a background flag per non-match; 5: 16-bit
    // positions and per-match non-match counts instead of A's side and the flags.
    registry.register_codec(from_fns(5, put_samples, get_samples));
    // 2: a storage tag per image (float32, float16, scaled bytes).
    registry.register_codec(from_fns(2, put_descriptors, get_descriptors));
    registry.register_codec(codec(put_keypoints, get_keypoints));
}

fn bad(what: &str) -> CodecError {
    CodecError(what.to_string())
}

fn put_split(w: &mut ByteWriter, s: Option<Split>) {
    w.u8(match s {
        None => 0,
        Some(Split::Train) => 1,
        Some(Split::Test) => 2,
    });
}

fn get_split(r: &mut ByteReader<'_>) -> Result<Option<Split>> {
    match r.u8()? {
        0 => Ok(None),
        1 => Ok(Some(Split::Train)),
        2 => Ok(Some(Split::Test)),
        n => Err(CodecError(format!("unknown split tag {n}"))),
    }
}

fn put_rgb(w: &mut ByteWriter, img: &RgbImage) {
    w.u32(img.width());
    w.u32(img.height());
    w.bytes(img.as_raw());
}

fn get_rgb(r: &mut ByteReader<'_>) -> Result<RgbImage> {
    let (width, height) = (r.u32()?, r.u32()?);
    RgbImage::from_raw(width, height, r.bytes()?.into_owned())
        .ok_or_else(|| bad("an RGB image's size does not match its pixels"))
}

fn put_gray(w: &mut ByteWriter, img: &GrayImage) {
    w.u32(img.width());
    w.u32(img.height());
    w.bytes(img.as_raw());
}

fn get_gray(r: &mut ByteReader<'_>) -> Result<GrayImage> {
    let (width, height) = (r.u32()?, r.u32()?);
    GrayImage::from_raw(width, height, r.bytes()?.into_owned())
        .ok_or_else(|| bad("a mask's size does not match its pixels"))
}

/// A float grid of `channels` per pixel: width, height, data.
fn get_grid(r: &mut ByteReader<'_>, channels: usize) -> Result<(u32, u32, Vec<f32>)> {
    let (width, height) = (r.u32()?, r.u32()?);
    let data = r.f32s()?;
    if data.len() != width as usize * height as usize * channels {
        return Err(bad("a float image's size does not match its data"));
    }
    Ok((width, height, data))
}

fn put_frames(v: &FrameSeq, w: &mut ByteWriter) {
    w.usize(v.frames.len());
    for f in &v.frames {
        w.usize(f.index);
        put_split(w, f.split);
        put_rgb(w, &f.image);
    }
    match v.fps {
        Some(fps) => {
            w.u8(1);
            w.f64(fps);
        }
        None => w.u8(0),
    }
    w.str(&serde_json::to_string(&v.info).unwrap_or_default());
}

fn get_frames(r: &mut ByteReader<'_>) -> Result<FrameSeq> {
    let n = r.count(17)?;
    let mut frames = Vec::with_capacity(n);
    for _ in 0..n {
        let index = r.usize()?;
        let split = get_split(r)?;
        frames.push(Frame { index, split, image: Arc::new(get_rgb(r)?) });
    }
    let fps = if r.u8()? == 1 { Some(r.f64()?) } else { None };
    let info: SeqInfo = serde_json::from_str(&r.str()?).map_err(|e| CodecError(format!("sequence info: {e}")))?;
    Ok(FrameSeq { frames, fps, info })
}

fn put_masks(v: &MaskSeq, w: &mut ByteWriter) {
    w.usizes(&v.indices);
    w.usize(v.masks.len());
    v.masks.iter().for_each(|m| put_gray(w, m));
}

fn get_masks(r: &mut ByteReader<'_>) -> Result<MaskSeq> {
    let indices = r.usizes()?;
    let n = r.count(16)?;
    let masks = (0..n).map(|_| get_gray(r).map(Arc::new)).collect::<Result<Vec<_>>>()?;
    Ok(MaskSeq { indices, masks })
}

fn put_coords(v: &CoordSeq, w: &mut ByteWriter) {
    w.usizes(&v.indices);
    w.usize(v.maps.len());
    for m in &v.maps {
        w.u32(m.width);
        w.u32(m.height);
        w.f32s(&m.data);
    }
    w.usize(v.splits.len());
    v.splits.iter().for_each(|s| put_split(w, *s));
}

fn get_coords(r: &mut ByteReader<'_>) -> Result<CoordSeq> {
    let indices = r.usizes()?;
    let n = r.count(16)?;
    let mut maps = Vec::with_capacity(n);
    for _ in 0..n {
        let (width, height, data) = get_grid(r, 3)?;
        maps.push(Arc::new(CoordMap { width, height, data }));
    }
    let k = r.count(1)?;
    let splits = (0..k).map(|_| get_split(r)).collect::<Result<Vec<_>>>()?;
    Ok(CoordSeq { indices, maps, splits })
}

fn put_flow(v: &FlowSeq, w: &mut ByteWriter) {
    w.usizes(&v.from);
    w.usizes(&v.to);
    w.usize(v.fields.len());
    for f in &v.fields {
        w.u32(f.width);
        w.u32(f.height);
        w.f32s(&f.data);
    }
}

fn get_flow(r: &mut ByteReader<'_>) -> Result<FlowSeq> {
    let (from, to) = (r.usizes()?, r.usizes()?);
    let n = r.count(16)?;
    let mut fields = Vec::with_capacity(n);
    for _ in 0..n {
        let (width, height, data) = get_grid(r, 2)?;
        fields.push(Arc::new(FlowField { width, height, data }));
    }
    Ok(FlowSeq { from, to, fields })
}

fn put_px(w: &mut ByteWriter, p: [u32; 2]) {
    w.u32(p[0]);
    w.u32(p[1]);
}

fn get_px(r: &mut ByteReader<'_>) -> Result<[u32; 2]> {
    Ok([r.u32()?, r.u32()?])
}

fn put_matches(v: &MatchSet, w: &mut ByteWriter) {
    w.u8(u8::from(v.across));
    w.usize(v.pairs.len());
    for p in &v.pairs {
        w.usize(p.a);
        w.usize(p.b);
        w.usize(p.matches.len());
        for m in &p.matches {
            put_px(w, m.a);
            match m.b {
                Some(b) => {
                    w.u8(1);
                    put_px(w, b);
                }
                None => w.u8(0),
            }
        }
    }
}

fn get_matches(r: &mut ByteReader<'_>) -> Result<MatchSet> {
    let across = r.u8()? == 1;
    let n = r.count(24)?;
    let mut pairs = Vec::with_capacity(n);
    for _ in 0..n {
        let (a, b) = (r.usize()?, r.usize()?);
        let k = r.count(9)?;
        let mut matches = Vec::with_capacity(k);
        for _ in 0..k {
            let a = get_px(r)?;
            let b = if r.u8()? == 1 { Some(get_px(r)?) } else { None };
            matches.push(PixelMatch { a, b });
        }
        pairs.push(PairMatches { a, b, matches });
    }
    Ok(MatchSet { pairs, across })
}

/// Pairs of 16-bit values (sample positions, non-match counts) as one length-prefixed run
/// of little-endian bytes, four a pair.
fn put_u16_pairs(w: &mut ByteWriter, ps: &[[u16; 2]]) {
    w.bytes(&ps.iter().flatten().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>());
}

fn get_u16_pairs(r: &mut ByteReader<'_>, what: &str) -> Result<Vec<[u16; 2]>> {
    let bytes = r.bytes()?;
    if bytes.len() % 4 != 0 {
        return Err(CodecError(format!("{what}: {} bytes are not pairs of 16-bit values", bytes.len())));
    }
    Ok(bytes.chunks_exact(4).map(|c| [u16::from_le_bytes([c[0], c[1]]), u16::from_le_bytes([c[2], c[3]])]).collect())
}

fn put_samples(v: &SampleSet, w: &mut ByteWriter) {
    w.usize(v.draws);
    w.usize(v.pairs.len());
    for p in &v.pairs {
        w.usize(p.a);
        w.usize(p.b);
        put_rgb(w, &p.image_a);
        put_rgb(w, &p.image_b);
        w.u8(u8::from(p.flipped[0]) | (u8::from(p.flipped[1]) << 1));
        for list in [&p.match_a, &p.match_b, &p.non_match_counts, &p.non_match_b] {
            put_u16_pairs(w, list);
        }
        let s = &p.stats;
        for n in
            [s.drawn, s.out_of_image, s.invalid_flow, s.off_object, s.matches, s.non_matches, s.background_non_matches]
        {
            w.usize(n);
        }
    }
}

fn get_samples(r: &mut ByteReader<'_>) -> Result<SampleSet> {
    let draws = r.usize()?;
    let n = r.count(64)?;
    if draws == 0 || n % draws != 0 {
        return Err(CodecError(format!("{n} sampled pairs cannot be {draws} equal draws")));
    }
    let mut pairs = Vec::with_capacity(n);
    for _ in 0..n {
        let (a, b) = (r.usize()?, r.usize()?);
        let (image_a, image_b) = (Arc::new(get_rgb(r)?), Arc::new(get_rgb(r)?));
        let flags = r.u8()?;
        let match_a = get_u16_pairs(r, "matches in A")?;
        let match_b = get_u16_pairs(r, "matches in B")?;
        let non_match_counts = get_u16_pairs(r, "non-match counts")?;
        let non_match_b = get_u16_pairs(r, "non-matches in B")?;
        let counted: usize = non_match_counts.iter().map(|&[o, b]| usize::from(o) + usize::from(b)).sum();
        if match_b.len() != match_a.len() || non_match_counts.len() != match_a.len() || counted != non_match_b.len() {
            return Err(CodecError(format!(
                "pair {a}→{b}: {} matches in A, {} in B, {} non-match counts summing to {counted}, {} non-matches in B",
                match_a.len(),
                match_b.len(),
                non_match_counts.len(),
                non_match_b.len()
            )));
        }
        let mut c = [0usize; 7];
        for x in &mut c {
            *x = r.usize()?;
        }
        let stats = SampleStats {
            drawn: c[0],
            out_of_image: c[1],
            invalid_flow: c[2],
            off_object: c[3],
            matches: c[4],
            non_matches: c[5],
            background_non_matches: c[6],
        };
        pairs.push(PairSamples {
            a,
            b,
            image_a,
            image_b,
            flipped: [flags & 1 != 0, flags & 2 != 0],
            match_a,
            match_b,
            non_match_counts,
            non_match_b,
            stats,
        });
    }
    Ok(SampleSet { pairs, draws })
}

/// Writes descriptor images (also `model.describe`'s saved chunks).
pub fn put_descriptors(v: &DescriptorSeq, w: &mut ByteWriter) {
    w.usizes(&v.indices);
    w.usize(v.maps.len());
    for m in &v.maps {
        w.u32(m.width);
        w.u32(m.height);
        w.usize(m.dim);
        put_values(&m.values, w);
    }
}

/// Writes one image's values under their storage tag.
fn put_values(values: &DescriptorValues, w: &mut ByteWriter) {
    match values {
        DescriptorValues::F32(v) => {
            w.u8(0);
            w.f32s(v);
        }
        DescriptorValues::F16(v) => {
            w.u8(1);
            // The bytes of each float16 in turn, without a copy of them all.
            w.u16s_as_bytes(v.iter().map(|x| x.to_bits()));
        }
        DescriptorValues::U8 { bytes, scale } => {
            w.u8(2);
            w.f32(*scale);
            w.bytes(bytes);
        }
        // A join is stored as the copy it stands for, at its precision; it loads as one.
        DescriptorValues::Joined(j) => put_values(&j.stored(), w),
    }
}

/// Reads what [`put_descriptors`] wrote, checking every size.
pub fn get_descriptors(r: &mut ByteReader<'_>) -> Result<DescriptorSeq> {
    let indices = r.usizes()?;
    let n = r.count(24)?;
    let mut maps = Vec::with_capacity(n);
    for _ in 0..n {
        let (width, height, dim) = (r.u32()?, r.u32()?, r.usize()?);
        let values = match r.u8()? {
            0 => DescriptorValues::F32(r.f32s()?),
            1 => DescriptorValues::F16(r.u16s_from_bytes(half::f16::from_bits)?),
            2 => {
                let scale = r.f32()?;
                DescriptorValues::U8 { bytes: r.bytes()?.into_owned(), scale }
            }
            n => return Err(CodecError(format!("unknown descriptor storage tag {n}"))),
        };
        if Some(values.len()) != (width as usize * height as usize).checked_mul(dim) {
            return Err(bad("a descriptor image's size does not match its data"));
        }
        maps.push(Arc::new(DescriptorMap { width, height, dim, values }));
    }
    Ok(DescriptorSeq { indices, maps })
}

fn put_keypoints(v: &KeypointSeq, w: &mut ByteWriter) {
    w.usizes(&v.indices);
    w.u32(v.size.0);
    w.u32(v.size.1);
    w.usize(v.frames.len());
    for kps in &v.frames {
        w.usize(kps.len());
        for k in kps.iter() {
            for x in [k.x, k.y, k.size, k.angle, k.response] {
                w.f32(x);
            }
            w.f32s(&k.descriptor);
        }
    }
}

fn get_keypoints(r: &mut ByteReader<'_>) -> Result<KeypointSeq> {
    let indices = r.usizes()?;
    let size = (r.u32()?, r.u32()?);
    let n = r.count(8)?;
    let mut frames = Vec::with_capacity(n);
    for _ in 0..n {
        let k = r.count(28)?;
        let mut kps = Vec::with_capacity(k);
        for _ in 0..k {
            let (x, y, size, angle, response) = (r.f32()?, r.f32()?, r.f32()?, r.f32()?, r.f32()?);
            kps.push(Keypoint { x, y, size, angle, response, descriptor: r.f32s()? });
        }
        frames.push(Arc::new(kps));
    }
    Ok(KeypointSeq { indices, size, frames })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Frame, Precision};

    /// `n` frames of a colour pattern.
    fn synthetic_frames(n: usize, w: u32, h: u32, fps: Option<f64>) -> FrameSeq {
        let frames = (0..n)
            .map(|t| {
                let image = RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 7 + t as u32) as u8, (y * 13) as u8, 5]));
                Frame { index: t, image: Arc::new(image), split: None }
            })
            .collect();
        FrameSeq { frames, fps, info: Default::default() }
    }

    fn round_trip(registry: &Registry, value: Value) -> Value {
        let codec = registry.codecs().get(value.value_type().name).expect("a codec for every cached type").clone();
        let mut w = ByteWriter::new();
        codec.encode(&value, &mut w).unwrap();
        let bytes = w.into_bytes();
        // Every truncation is an error, never a panic or a wrong value.
        for cut in [0, 1, bytes.len() / 2, bytes.len() - 1] {
            let mut r = ByteReader::new(&bytes[..cut]);
            assert!(codec.decode(&mut r).and_then(|_| r.finish()).is_err(), "truncated at {cut} of {}", bytes.len());
        }
        let mut r = ByteReader::new(&bytes);
        let back = codec.decode(&mut r).unwrap();
        r.finish().unwrap();
        assert_eq!(back.summary(), value.summary());
        back
    }

    #[test]
    fn every_type_round_trips() {
        let mut registry = Registry::new();
        register_codecs(&mut registry);
        let mut frames = synthetic_frames(3, 8, 6, Some(25.0));
        frames.frames[1].split = Some(Split::Test);
        frames.info.object = Some("drill".into());
        let back = round_trip(&registry, Value::new(frames.clone()));
        let back = back.get::<FrameSeq>().unwrap();
        assert_eq!(back.frames[1].split, Some(Split::Test));
        assert_eq!(back.frames[2].image.as_raw(), frames.frames[2].image.as_raw());
        assert_eq!(back.info, frames.info);

        let mask = || Arc::new(GrayImage::from_pixel(3, 2, image::Luma([255])));
        let masks = MaskSeq { indices: vec![4, 5], masks: vec![mask(), mask()] };
        round_trip(&registry, Value::new(masks));

        let map = CoordMap { width: 2, height: 1, data: vec![1.0, 2.0, 3.0, f32::NAN, f32::NAN, f32::NAN] };
        let coords = CoordSeq { indices: vec![0], maps: vec![Arc::new(map)], splits: vec![Some(Split::Train)] };
        let back = round_trip(&registry, Value::new(coords));
        let back = back.get::<CoordSeq>().unwrap();
        assert_eq!(back.maps[0].get(0, 0), Some([1.0, 2.0, 3.0]));
        assert_eq!(back.maps[0].get(1, 0), None);

        let flow = FlowSeq { from: vec![0], to: vec![1], fields: vec![Arc::new(FlowField::zeros(4, 3))] };
        round_trip(&registry, Value::new(flow));

        let pm = PairMatches {
            a: 0,
            b: 2,
            matches: vec![PixelMatch { a: [1, 2], b: Some([3, 4]) }, PixelMatch { a: [0, 0], b: None }],
        };
        let back = round_trip(&registry, Value::new(MatchSet { pairs: vec![pm.clone()], across: true }));
        assert_eq!(back.get::<MatchSet>().unwrap().pairs[0], pm);

        let img = Arc::new(RgbImage::new(4, 3));
        let pair = PairSamples {
            a: 0,
            b: 1,
            image_a: img.clone(),
            image_b: img,
            flipped: [true, false],
            match_a: vec![[1, 1]],
            match_b: vec![[2, 2]],
            non_match_counts: vec![[1, 1]],
            non_match_b: vec![[0, 0], [3, 2]],
            stats: SampleStats {
                drawn: 5,
                out_of_image: 1,
                invalid_flow: 1,
                off_object: 2,
                matches: 1,
                non_matches: 2,
                background_non_matches: 1,
            },
        };
        let mut second = pair.clone();
        second.flipped = [false, true];
        let back = round_trip(&registry, Value::new(SampleSet { pairs: vec![pair, second], draws: 2 }));
        let set = back.get::<SampleSet>().unwrap();
        assert_eq!((set.draws, set.draw(1)[0].flipped), (2, [false, true]));
        let back = &set.draw(0)[0];
        assert_eq!(back.flipped, [true, false]);
        assert_eq!(back.non_match_b, vec![[0, 0], [3, 2]]);
        assert_eq!(back.non_matches().collect::<Vec<_>>(), vec![([1, 1], [0, 0], false), ([1, 1], [3, 2], true)]);
        assert_eq!(back.stats.background_non_matches, 1);
        // Counts that do not add up to the stored non-matches are an error, not a misaligned pair.
        let mut skewed = back.clone();
        skewed.non_match_counts = vec![[2, 1]];
        let codec = registry.codecs().get(SampleSet::TYPE.name).unwrap().clone();
        let mut w = ByteWriter::new();
        codec.encode(&Value::new(SampleSet { pairs: vec![skewed], draws: 1 }), &mut w).unwrap();
        let bytes = w.into_bytes();
        let Err(err) = codec.decode(&mut ByteReader::new(&bytes)) else { panic!("inconsistent counts are refused") };
        assert!(err.to_string().contains("summing to 3, 2 non-matches in B"), "{err}");

        let data: Vec<f32> = (0..12).map(|x| x as f32 * 0.25).collect();
        for values in [
            DescriptorValues::F32(data.clone()),
            DescriptorValues::from_f32(data.clone(), Precision::F16),
            DescriptorValues::U8 { bytes: (0..12).collect(), scale: 0.25 },
        ] {
            let desc = DescriptorMap { width: 2, height: 2, dim: 3, values };
            assert_eq!(
                desc.values.to_f32(),
                data.as_slice(),
                "{:?}: these values are exact in every storage",
                desc.values
            );
            let back = round_trip(
                &registry,
                Value::new(DescriptorSeq { indices: vec![7], maps: vec![Arc::new(desc.clone())] }),
            );
            assert_eq!(*back.get::<DescriptorSeq>().unwrap().maps[0], desc);
        }
        // A join (model.ensemble's view of its inputs) is stored as the copy it stands for,
        // at its precision, and loads as that copy.
        let part = Arc::new(DescriptorMap { width: 2, height: 2, dim: 3, values: DescriptorValues::F32(data.clone()) });
        for precision in [Precision::F32, Precision::F16] {
            let joined = crate::JoinedValues::new(vec![part.clone(), part.clone()], vec![0.5, 2.0], precision);
            let desc = DescriptorMap { width: 2, height: 2, dim: 6, values: DescriptorValues::Joined(joined.unwrap()) };
            let codec = registry.codecs().get(DescriptorSeq::TYPE.name).unwrap().clone();
            let mut w = ByteWriter::new();
            codec
                .encode(&Value::new(DescriptorSeq { indices: vec![3], maps: vec![Arc::new(desc.clone())] }), &mut w)
                .unwrap();
            let bytes = w.into_bytes();
            let mut r = ByteReader::new(&bytes);
            let back = codec.decode(&mut r).unwrap();
            r.finish().unwrap();
            let back = back.get::<DescriptorSeq>().unwrap().maps[0].clone();
            assert_eq!((back.width, back.height, back.dim), (2, 2, 6));
            assert_eq!(back.values.to_f32(), desc.values.to_f32(), "{precision:?}");
            let stored_as = match precision {
                Precision::F32 => matches!(back.values, DescriptorValues::F32(_)),
                Precision::F16 => matches!(back.values, DescriptorValues::F16(_)),
            };
            assert!(stored_as, "{precision:?}: {:?}", back.values);
        }

        let kp = Keypoint { x: 1.5, y: 2.5, size: 3.0, angle: 90.0, response: 0.1, descriptor: vec![0.5; 4] };
        let kps = KeypointSeq { indices: vec![0], size: (8, 6), frames: vec![Arc::new(vec![kp.clone()])] };
        let back = round_trip(&registry, Value::new(kps));
        assert_eq!(back.get::<KeypointSeq>().unwrap().frames[0][0], kp);
    }
}
