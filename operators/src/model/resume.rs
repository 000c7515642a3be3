//! Saved progress of `model.describe`: the descriptor images already computed, in chunk
//! files of the node's `resume/` folder, so that an interrupted description (Ctrl-C, or a
//! process killed between saves) goes on from the frames it had done under `--resume`.
//!
//! `fingerprint.txt` names what the images belong to (operator version, network, params,
//! frames); each `chunk-SSSSSS-EEEEEE.bin` holds frames `S..E` in the descriptor cache
//! codec's layout. Every file is written atomically, the fingerprint first, so a crash
//! leaves either a whole chunk or none. A resumed node uses the chunks that follow one
//! another from frame 0 and match the fingerprint; anything else is described again (so the
//! images an `--extend` carries over from a shorter training, another network, are not used).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use descry_graph::cache::{ByteReader, ByteWriter};
use descry_graph::rundir::{write_atomic, write_atomic_with};

use crate::types::codec::{get_descriptors, put_descriptors};
use crate::types::{DescriptorMap, DescriptorSeq};

const FINGERPRINT: &str = "fingerprint.txt";

/// How a node names what its images belong to (computed only when saving or loading).
type Fingerprint<'a> = Box<dyn Fn() -> Result<String, String> + 'a>;

/// The `resume/` folder of one describe node and how many frames it holds.
pub struct Partial<'a> {
    dir: PathBuf,
    /// Source frame index of every frame to describe.
    indices: Vec<usize>,
    fingerprint: Fingerprint<'a>,
    print: Option<String>,
    saved: usize,
}

impl<'a> Partial<'a> {
    /// Opens the folder `dir` for frames with source `indices`. When `resuming`, returns
    /// the saved images of the first frames (those of whole chunks that follow one another
    /// from frame 0 and match `fingerprint()`); otherwise, or when nothing usable is saved,
    /// clears the folder and returns none. `fingerprint` is called only when images are
    /// saved or found, so a node that never saves pays nothing for it.
    pub fn open(
        dir: PathBuf,
        fingerprint: impl Fn() -> Result<String, String> + 'a,
        indices: &[usize],
        resuming: bool,
    ) -> Result<(Partial<'a>, Vec<Arc<DescriptorMap>>), String> {
        let mut partial =
            Partial { dir, indices: indices.to_vec(), fingerprint: Box::new(fingerprint), print: None, saved: 0 };
        let maps = if resuming && partial.dir.join(FINGERPRINT).is_file() {
            let print = partial.print()?.to_string();
            load(&partial.dir, &print, indices)
        } else {
            Vec::new()
        };
        if maps.is_empty() && partial.dir.exists() {
            let dir = &partial.dir;
            std::fs::remove_dir_all(dir).map_err(|e| format!("cannot remove `{}`: {e}", dir.display()))?;
        }
        partial.saved = maps.len();
        Ok((partial, maps))
    }

    /// The fingerprint, computed once.
    fn print(&mut self) -> Result<&str, String> {
        if self.print.is_none() {
            self.print = Some((self.fingerprint)()?);
        }
        Ok(self.print.as_deref().unwrap_or_default())
    }

    /// Frames whose images are saved.
    pub fn saved(&self) -> usize {
        self.saved
    }

    /// Saves the images of `maps` (the first frames' images, in order) not saved yet, frames
    /// `saved..maps.len()`, as one more chunk.
    pub fn save(&mut self, maps: &[Arc<DescriptorMap>]) -> Result<(), String> {
        let (start, end) = (self.saved, maps.len().min(self.indices.len()));
        if end <= start {
            return Ok(());
        }
        let cannot = |path: &Path, e: std::io::Error| format!("cannot write `{}`: {e}", path.display());
        if start == 0 {
            let print = self.print()?.to_string();
            let path = self.dir.join(FINGERPRINT);
            write_atomic(&path, print.as_bytes()).map_err(|e| cannot(&path, e))?;
        }
        let seq = DescriptorSeq { indices: self.indices[start..end].to_vec(), maps: maps[start..end].to_vec() };
        // Encoded straight into the file: a chunk at paper size is hundreds of megabytes.
        let path = self.dir.join(chunk_name(start, end));
        write_atomic_with(&path, |f| {
            let mut w = ByteWriter::to_file(f.try_clone()?);
            put_descriptors(&seq, &mut w);
            w.finish_file().map(|_| ())
        })
        .map_err(|e| cannot(&path, e))?;
        self.saved = end;
        Ok(())
    }

    /// Removes the folder (and the node's folder above it, when that is left empty): the
    /// node has all its images and hands them on.
    pub fn finish(self) -> Result<(), String> {
        if self.dir.exists() {
            std::fs::remove_dir_all(&self.dir).map_err(|e| format!("cannot remove `{}`: {e}", self.dir.display()))?;
            if let Some(node) = self.dir.parent() {
                // Fails, as it should, unless the folder is empty.
                let _ = std::fs::remove_dir(node);
            }
        }
        Ok(())
    }
}

fn chunk_name(start: usize, end: usize) -> String {
    format!("chunk-{start:06}-{end:06}.bin")
}

/// The (start, end) frames of a chunk file's name.
fn chunk_range(name: &str) -> Option<(usize, usize)> {
    let (s, e) = name.strip_prefix("chunk-")?.strip_suffix(".bin")?.split_once('-')?;
    Some((s.parse().ok()?, e.parse().ok()?))
}

/// The saved images of the first frames, or none; what cannot be used is named in the log.
fn load(dir: &Path, fingerprint: &str, indices: &[usize]) -> Vec<Arc<DescriptorMap>> {
    let Ok(saved) = std::fs::read_to_string(dir.join(FINGERPRINT)) else {
        return Vec::new();
    };
    if saved != fingerprint {
        tracing::warn!(
            folder = %dir.display(),
            "saved descriptor images belong to other settings or frames; describing every frame again"
        );
        return Vec::new();
    }
    let mut ranges: Vec<(usize, usize)> = std::fs::read_dir(dir)
        .map(|entries| entries.flatten().filter_map(|e| chunk_range(&e.file_name().to_string_lossy())).collect())
        .unwrap_or_default();
    ranges.sort_unstable();
    let mut maps = Vec::new();
    for (start, end) in ranges {
        if start != maps.len() || end <= start || end > indices.len() {
            break;
        }
        let path = dir.join(chunk_name(start, end));
        let chunk = std::fs::File::open(&path).map_err(|e| e.to_string()).and_then(|file| {
            let mut r = ByteReader::from_file(file).map_err(|e| e.to_string())?;
            let seq = get_descriptors(&mut r).map_err(|e| e.to_string())?;
            r.finish().map_err(|e| e.to_string())?;
            Ok(seq)
        });
        match chunk {
            Ok(seq) if seq.indices == indices[start..end] && seq.maps.len() == end - start => maps.extend(seq.maps),
            Ok(_) => {
                tracing::warn!(file = %path.display(), "saved chunk holds other frames; describing from there again");
                break;
            }
            Err(e) => {
                tracing::warn!(file = %path.display(), error = %e, "saved chunk is damaged; describing from there again");
                break;
            }
        }
    }
    // Chunks past the first gap are dropped, so the next save cannot overlap them.
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            if chunk_range(&entry.file_name().to_string_lossy()).is_some_and(|(s, _)| s >= maps.len()) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    maps
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fp(s: &str) -> impl Fn() -> Result<String, String> + '_ {
        move || Ok(s.to_string())
    }

    fn map(v: f32) -> Arc<DescriptorMap> {
        Arc::new(DescriptorMap::f32(2, 1, 2, vec![v, 0.0, 0.0, v]))
    }

    #[test]
    fn chunks_come_back_in_order_and_only_for_the_same_fingerprint() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("resume");
        let indices = [4, 5, 6, 7, 8];
        let maps: Vec<_> = (0..5).map(|i| map(i as f32)).collect();
        let (mut p, none) = Partial::open(dir.clone(), fp("a"), &indices, true).unwrap();
        assert!(none.is_empty());
        p.save(&maps[..2]).unwrap();
        p.save(&maps[..2]).unwrap(); // nothing new: no empty chunk
        p.save(&maps[..3]).unwrap();
        assert_eq!(p.saved(), 3);
        assert!(dir.join("chunk-000000-000002.bin").is_file() && dir.join("chunk-000002-000003.bin").is_file());

        let (p, back) = Partial::open(dir.clone(), fp("a"), &indices, true).unwrap();
        assert_eq!((p.saved(), back), (3, maps[..3].to_vec()));
        // Other frames, another fingerprint or a fresh run: nothing, and the folder is cleared.
        assert!(Partial::open(dir.clone(), fp("a"), &[0, 5, 6, 7, 8], true).unwrap().1.is_empty());
        let (mut p, _) = Partial::open(dir.clone(), fp("a"), &indices, true).unwrap();
        assert_eq!(p.saved(), 0);
        p.save(&maps[..2]).unwrap();
        assert!(Partial::open(dir.clone(), fp("b"), &indices, true).unwrap().1.is_empty());
        assert!(!dir.exists());
        let (mut p, _) = Partial::open(dir.clone(), fp("a"), &indices, false).unwrap();
        p.save(&maps[..2]).unwrap();
        assert!(Partial::open(dir.clone(), fp("a"), &indices, false).unwrap().1.is_empty());
        assert!(!dir.exists());
    }

    #[test]
    fn the_fingerprint_is_computed_only_to_save_or_load() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("resume");
        let calls = std::cell::Cell::new(0);
        let counted = || {
            calls.set(calls.get() + 1);
            Ok("a".to_string())
        };
        let (mut p, _) = Partial::open(dir.clone(), counted, &[0, 1], true).unwrap();
        assert_eq!(calls.get(), 0, "nothing saved yet: not needed");
        p.save(&[map(1.0)]).unwrap();
        p.save(&[map(1.0), map(2.0)]).unwrap();
        assert_eq!(calls.get(), 1, "computed once, for the first save");
        let (_, back) = Partial::open(dir.clone(), counted, &[0, 1], true).unwrap();
        assert_eq!((back.len(), calls.get()), (2, 2));
    }

    #[test]
    fn a_damaged_chunk_ends_what_is_used() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("resume");
        std::fs::write(tmp.path().join("loss.csv"), "another file of the node").unwrap();
        let indices = [0, 1, 2, 3];
        let maps: Vec<_> = (0..4).map(|i| map(i as f32)).collect();
        let (mut p, _) = Partial::open(dir.clone(), fp("a"), &indices, false).unwrap();
        for end in 1..=3 {
            p.save(&maps[..end]).unwrap();
        }
        let second = dir.join("chunk-000001-000002.bin");
        let bytes = std::fs::read(&second).unwrap();
        std::fs::write(&second, &bytes[..bytes.len() - 3]).unwrap();
        let (mut p, back) = Partial::open(dir.clone(), fp("a"), &indices, true).unwrap();
        assert_eq!(back, maps[..1].to_vec());
        assert!(!second.exists() && !dir.join("chunk-000002-000003.bin").exists(), "the rest is dropped");
        p.save(&maps).unwrap();
        assert_eq!(Partial::open(dir.clone(), fp("a"), &indices, true).unwrap().1, maps);
        p.finish().unwrap();
        assert!(!dir.exists());
        assert!(tmp.path().join("loss.csv").exists(), "a folder holding anything else stays");
        let node = tmp.path().join("empty");
        let (mut p, _) = Partial::open(node.join("resume"), fp("a"), &indices, false).unwrap();
        p.save(&maps[..1]).unwrap();
        p.finish().unwrap();
        assert!(!node.exists(), "the node's folder held only the saved images");
    }
}
