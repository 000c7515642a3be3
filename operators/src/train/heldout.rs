//! Held-out matches scored at the end of every epoch of `train.fit` (its `heldout_*`
//! inputs): the figures of `eval.correspondence` per epoch, in `heldout.csv`, the loss log
//! and `heldout.png`, so over- and under-training show while the run goes on.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use burn::prelude::*;
use descry_graph::rundir::write_atomic;
use descry_graph::{Inputs, OpError};

use crate::eval::correspondence::score_pairs;
use crate::eval::summary::{CorrespondenceEval, Figures};
use crate::learn::fcn::Fcn;
use crate::learn::model::{Architecture, DescriptorModel, Flips};
use crate::model::value::ModelValue;
use crate::types::{DescriptorSeq, FrameSeq, MaskSeq, MatchSet, Precision};

/// The held-out frames, their matches (within one video) and masks, and the figures so far.
pub struct Heldout<'a> {
    frames: &'a FrameSeq,
    matches: &'a MatchSet,
    masks: Option<&'a MaskSeq>,
    /// Per scored epoch: (epoch, step, figures).
    pub rows: Vec<(usize, usize, Figures)>,
}

impl<'a> Heldout<'a> {
    /// The held-out inputs of `train.fit`, if wired: `heldout_frames` and `heldout_matches`
    /// both or neither, matches within one video, every matched frame among the frames.
    pub fn from_inputs(inputs: &'a Inputs) -> Result<Option<Self>, OpError> {
        let frames = inputs.optional::<FrameSeq>("heldout_frames")?;
        let matches = inputs.optional::<MatchSet>("heldout_matches")?;
        let masks = inputs.optional::<MaskSeq>("heldout_masks")?;
        let (frames, matches) = match (frames, matches) {
            (Some(f), Some(m)) => (f, m),
            (None, None) if masks.is_none() => return Ok(None),
            _ => {
                return Err(OpError::with_help(
                    "held-out scoring needs both `heldout_frames` and `heldout_matches`",
                    "wire both (and optionally `heldout_masks`), or none of them",
                ))
            }
        };
        if matches.across {
            return Err(OpError::with_help(
                "the held-out matches pair frames of two videos",
                "give matches within the held-out frames' own video (truth.matches without coords_b, or truth.flow)",
            ));
        }
        for pm in &matches.pairs {
            for i in [pm.a, pm.b] {
                if !frames.frames.iter().any(|f| f.index == i) {
                    return Err(OpError::with_help(
                        format!("held-out frame {i} of the matches is not among `heldout_frames`"),
                        "wire the frames the matches were made from",
                    ));
                }
            }
        }
        Ok(Some(Heldout { frames, matches, masks, rows: Vec::new() }))
    }

    /// On resuming at `epoch`: the rows of the epochs before it, from the training state's
    /// copy of heldout.csv in `state_dir` (carried by `--extend` too), else from `dir`'s (a
    /// resumed or extended run's file then equals an uninterrupted run's).
    pub fn restore(&mut self, state_dir: &Path, dir: &Path, epoch: usize) -> Result<(), String> {
        if epoch > 0 {
            let saved = state_dir.join("heldout.csv");
            let path = if saved.is_file() { saved } else { dir.join("heldout.csv") };
            let text = std::fs::read_to_string(&path)
                .map_err(|e| format!("resuming held-out scoring: cannot read `{}`: {e}", path.display()))?;
            self.rows = read_rows(&text, epoch).map_err(|e| format!("`{}`: {e}", path.display()))?;
        }
        Ok(())
    }

    /// Describes the matched frames with `net` (inference mode) and scores the matches;
    /// records the figures as epoch `epoch`'s, after `step` steps.
    pub fn score(&mut self, net: &Fcn, arch: Architecture, epoch: usize, step: usize) -> Result<Figures, OpError> {
        let used: std::collections::BTreeSet<usize> = self.matches.pairs.iter().flat_map(|p| [p.a, p.b]).collect();
        let frames: Vec<_> = self.frames.frames.iter().filter(|f| used.contains(&f.index)).collect();
        let model = ModelValue(DescriptorModel { arch, net: Mutex::new(net.clone()), steps: step });
        let images: Vec<&image::RgbImage> = frames.iter().map(|f| f.image.as_ref()).collect();
        let maps = model
            .describe_images(&images, 2, &Device::flex(), Flips::None, 1.0, Precision::F32)
            .map_err(|e| OpError::failed(format!("describing the held-out frames after epoch {epoch}: {e}")))?;
        let desc = DescriptorSeq {
            indices: frames.iter().map(|f| f.index).collect(),
            maps: maps.into_iter().map(Arc::new).collect(),
        };
        let (pairs, near_px) = score_pairs(self.matches, (&desc, &desc), self.masks, 0.1, &|| Ok(()), &|| {})?;
        let eval =
            CorrespondenceEval { method: "held-out".into(), pck_max: 100, near_px, tags: Default::default(), pairs };
        let figures = eval.summary().figures;
        self.rows.push((epoch, step, figures));
        Ok(figures)
    }

    /// The scored figures as curves over the step: percentiles over the image (and the
    /// object, with masks) and the median error.
    pub fn series(&self) -> Vec<crate::plot::Series> {
        let series = |name: &str, pick: fn(&Figures) -> Option<f64>| crate::plot::Series {
            name: name.into(),
            points: self.rows.iter().filter_map(|(_, step, f)| pick(f).map(|v| (*step as f64, v))).collect(),
        };
        let mut lines = vec![series("over the image (%)", |f| Some(f.fp_image))];
        if self.rows.iter().any(|r| r.2.fp_object.is_some()) {
            lines.push(series("over the object (%)", |f| f.fp_object));
        }
        lines.push(series("median error (px)", |f| Some(f.median_px)));
        lines
    }

    /// Writes `heldout.csv` (a row per scored epoch) and `heldout.png` into `dir`, and the
    /// csv into the training state's folder `state_dir` for resuming.
    pub fn write(&self, dir: &Path, state_dir: &Path) -> Result<Vec<PathBuf>, OpError> {
        let csv = rows_csv(&self.rows);
        std::fs::create_dir_all(state_dir).map_err(|e| OpError::io("create", state_dir, e))?;
        let saved = state_dir.join("heldout.csv");
        write_atomic(&saved, csv.as_bytes()).map_err(|e| OpError::io("write", &saved, e))?;
        let path = dir.join("heldout.csv");
        write_atomic(&path, csv.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
        let lines = self.series();
        let chart = crate::plot::LineChart {
            title: "held-out matches after each epoch".into(),
            x_label: "step".into(),
            y_label: "false-positive percentile (%) / median error (px)".into(),
            series: lines,
            right: None,
        };
        let png = dir.join("heldout.png");
        chart.write_png(&png, 720, 450).map_err(OpError::failed)?;
        Ok(vec![path, png])
    }
}

/// A scored epoch: (epoch, step, figures).
type Row = (usize, usize, Figures);

/// heldout.csv's text: a header and a row per scored epoch.
fn rows_csv(rows: &[Row]) -> String {
    let mut csv = String::from("epoch,step,fp_image,fp_object,median_px,pck3,pck5,pck10\n");
    for (epoch, step, f) in rows {
        let object = f.fp_object.map_or(String::new(), |v| format!("{v:.4}"));
        let _ = writeln!(
            csv,
            "{epoch},{step},{:.4},{object},{:.3},{:.2},{:.2},{:.2}",
            f.fp_image, f.median_px, f.pck3, f.pck5, f.pck10
        );
    }
    csv
}

/// The rows of heldout.csv's `text` for the epochs before `epoch`.
fn read_rows(text: &str, epoch: usize) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        let num = |i: usize| v.get(i).and_then(|s| s.parse::<f64>().ok());
        let (Some(e), Some(step)) = (v.first().and_then(|s| s.parse().ok()), v.get(1).and_then(|s| s.parse().ok()))
        else {
            return Err(format!("malformed row `{line}`"));
        };
        if e >= epoch {
            break;
        }
        let nan = f64::NAN;
        let figures = Figures {
            fp_image: num(2).unwrap_or(nan),
            fp_object: num(3),
            median_px: num(4).unwrap_or(nan),
            pck3: num(5).unwrap_or(nan),
            pck5: num(6).unwrap_or(nan),
            pck10: num(7).unwrap_or(nan),
        };
        rows.push((e, step, figures));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rows_read_back_to_the_same_text() {
        let f = |x: f64, object: Option<f64>| Figures {
            fp_image: x,
            fp_object: object,
            median_px: x * 2.0,
            pck3: 10.0,
            pck5: 20.0,
            pck10: 30.333,
        };
        let rows = vec![(0, 10, f(12.345678, Some(20.0))), (1, 20, f(3.0, None)), (2, 30, f(1.5, Some(4.0)))];
        let text = rows_csv(&rows);
        assert!(text.contains("\n1,20,3.0000,,6.000,10.00,20.00,30.33\n"), "{text}");
        let back = read_rows(&text, 2).unwrap();
        assert_eq!(back.len(), 2, "the epochs before the resumed one");
        assert_eq!(rows_csv(&back), rows_csv(&rows[..2]), "the same text after a round trip");
        assert!(read_rows("header\nx,y\n", 5).unwrap_err().contains("malformed"));
    }
}
