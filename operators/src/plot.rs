//! PNG charts (plotters, bitmap backend): line charts for loss curves and metric curves, bar
//! charts comparing the variants of a sweep.
//! Charts are drawn into memory and written atomically.

use std::path::Path;

use descry_graph::rundir::write_atomic;
use plotters::prelude::*;

/// One named curve.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// (x, y) points in drawing order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

/// Curves drawn against a second y axis on the right, as lines with a marker at each point.
#[derive(Clone, Debug, Default)]
pub struct RightAxis {
    /// Label of the axis.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
}

/// A chart of one or more curves over a shared x axis.
#[derive(Clone, Debug, Default)]
pub struct LineChart {
    /// Caption above the chart.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// More curves on a second y axis (none when empty).
    pub right: Option<RightAxis>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

impl LineChart {
    /// Draws the chart `width`×`height` and writes it to `path` as PNG.
    pub fn write_png(&self, path: &Path, width: u32, height: u32) -> Result<(), String> {
        let rgb = self.render(width, height).map_err(|e| draw_error(path, e.as_ref()))?;
        encode_png(path, width, height, rgb)
    }

    /// The chart as packed RGB pixels.
    pub fn render(&self, width: u32, height: u32) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
        let mut buf = vec![255u8; (width * height * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
            root.fill(&WHITE)?;
            let right = self.right.as_ref().filter(|r| !r.series.is_empty());
            let (x0, x1, y0, y1) = bounds(&self.series);
            // One x range for both axes: the union of the two sets of curves'.
            let (rx0, rx1, ry0, ry1) = right.map_or((x0, x1, 0.0, 1.0), |r| bounds(&r.series));
            let (x0, x1) = if right.is_some() { (x0.min(rx0), x1.max(rx1)) } else { (x0, x1) };
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .right_y_label_area_size(if right.is_some() { 64 } else { 0 })
                .build_cartesian_2d(x0..x1, y0..y1)?
                .set_secondary_coord(x0..x1, ry0..ry1);
            chart.configure_mesh().x_desc(&self.x_label).y_desc(&self.y_label).draw()?;
            for (k, s) in self.series.iter().enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let pts = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite());
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(&s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            }
            if let Some(r) = right {
                chart.configure_secondary_axes().y_desc(&r.y_label).draw()?;
                for (k, s) in r.series.iter().enumerate() {
                    let color = PALETTE[(self.series.len() + k) % PALETTE.len()];
                    let pts: Vec<(f64, f64)> =
                        s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
                    chart.draw_secondary_series(LineSeries::new(pts.clone(), color.stroke_width(1)))?;
                    chart
                        .draw_secondary_series(pts.into_iter().map(|p| Circle::new(p, 4, color.filled())))?
                        .label(&s.name)
                        .legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
                }
            }
            if self.series.len() + right.map_or(0, |r| r.series.len()) > 1 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()?;
            }
            root.present()?;
        }
        Ok(buf)
    }
}

/// The x and y ranges of `series`' finite points, y padded by 5 % (a unit range when there
/// are none).
fn bounds(series: &[Series]) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    (x0, x1, y0 - pad, y1 + pad)
}

/// One bar: a label, a value and an optional ± spread (drawn as a whisker).
#[derive(Clone, Debug)]
pub struct Bar {
    /// Label beside the bar.
    pub label: String,
    /// Length of the bar.
    pub value: f64,
    /// Half-length of the whisker (e.g. a standard deviation).
    pub spread: Option<f64>,
}

/// Horizontal bars, first bar on top (a sweep's variants, best first).
#[derive(Clone, Debug)]
pub struct BarChart {
    /// Caption above the chart.
    pub title: String,
    /// Label of the value axis.
    pub x_label: String,
    /// The bars.
    pub bars: Vec<Bar>,
}

fn draw_error(path: &Path, e: &dyn std::error::Error) -> String {
    format!("cannot draw chart `{}`: {e} (text needs a TrueType font, e.g. Debian's fonts-dejavu-core)", path.display())
}

fn encode_png(path: &Path, width: u32, height: u32, rgb: Vec<u8>) -> Result<(), String> {
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or("chart buffer has the wrong size")?;
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| format!("cannot encode `{}`: {e}", path.display()))?;
    write_atomic(path, &bytes).map_err(|e| format!("cannot write `{}`: {e}", path.display()))
}

impl BarChart {
    /// Draws the chart `width` wide (height from the number of bars) and writes it as PNG.
    pub fn write_png(&self, path: &Path, width: u32) -> Result<(), String> {
        let height = 90 + 34 * self.bars.len().max(1) as u32;
        let rgb = self.render(width, height).map_err(|e| draw_error(path, e.as_ref()))?;
        encode_png(path, width, height, rgb)
    }

    /// The chart as packed RGB pixels.
    pub fn render(&self, width: u32, height: u32) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
        let mut buf = vec![255u8; (width * height * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
            root.fill(&WHITE)?;
            let n = self.bars.len().max(1);
            let top = self
                .bars
                .iter()
                .map(|b| b.value + b.spread.unwrap_or(0.0))
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max)
                .max(1e-9)
                * 1.1;
            let label_w = self.bars.iter().map(|b| b.label.chars().count()).max().unwrap_or(4) as u32 * 8 + 16;
            let labels: Vec<String> = self.bars.iter().map(|b| b.label.clone()).collect();
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(label_w.min(width / 2))
                .build_cartesian_2d(0.0..top, 0.0..n as f64)?;
            chart
                .configure_mesh()
                .x_desc(&self.x_label)
                .disable_y_mesh()
                .y_labels(n * 2 + 1)
                .y_label_formatter(&|y| {
                    // Labels sit at bar centres (k + 0.5 from the top).
                    let k = n as f64 - y - 0.5;
                    if (k - k.round()).abs() < 1e-6 && k >= 0.0 {
                        labels.get(k.round() as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .draw()?;
            for (k, b) in self.bars.iter().enumerate() {
                if !b.value.is_finite() {
                    continue;
                }
                let y1 = n as f64 - k as f64 - 0.15;
                let y0 = y1 - 0.7;
                let color = PALETTE[k % PALETTE.len()];
                chart.draw_series(std::iter::once(Rectangle::new([(0.0, y0), (b.value, y1)], color.filled())))?;
                if let Some(s) = b.spread.filter(|s| s.is_finite() && *s > 0.0) {
                    let y = (y0 + y1) / 2.0;
                    let whisker = vec![((b.value - s).max(0.0), y), (b.value + s, y)];
                    chart.draw_series(std::iter::once(PathElement::new(whisker, BLACK.stroke_width(2))))?;
                }
            }
            root.present()?;
        }
        Ok(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_curves_into_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let chart = LineChart {
            title: "t".into(),
            x_label: "step".into(),
            y_label: "loss".into(),
            series: vec![
                Series { name: "a".into(), points: (0..50).map(|i| (i as f64, 1.0 / (1.0 + i as f64))).collect() },
                Series { name: "b".into(), points: vec![(0.0, 0.2), (49.0, f64::NAN), (49.0, 0.1)] },
            ],
            right: Some(RightAxis {
                y_label: "percent".into(),
                series: vec![Series { name: "c".into(), points: vec![(10.0, 40.0), (30.0, 20.0)] }],
            }),
        };
        let path = dir.path().join("c.png");
        chart.write_png(&path, 320, 200).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (320, 200));
        let blue = img.pixels().filter(|p| p.0 == [31, 119, 180]).count();
        assert!(blue > 50, "the first curve is drawn in its colour ({blue} pixels)");
        let third = img.pixels().filter(|p| p.0 == [44, 160, 44]).count();
        assert!(third > 40, "the right axis' curve is drawn with its markers ({third} pixels)");
    }

    #[test]
    fn draws_bars_with_whiskers() {
        let dir = tempfile::tempdir().unwrap();
        let chart = BarChart {
            title: "sweep".into(),
            x_label: "false positives (%)".into(),
            bars: vec![
                Bar { label: "v000 flow.tvl1".into(), value: 2.0, spread: Some(0.5) },
                Bar { label: "v001 flow.dis".into(), value: 4.0, spread: None },
            ],
        };
        let path = dir.path().join("b.png");
        chart.write_png(&path, 480).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (480, 90 + 2 * 34));
        let first = img.pixels().filter(|p| p.0 == [31, 119, 180]).count();
        let second = img.pixels().filter(|p| p.0 == [255, 127, 14]).count();
        assert!(second > first && first > 100, "bar areas follow the values ({first}, {second})");
    }
}
