//! PNG charts (plotters, bitmap backend): line charts for loss curves and metric curves.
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

/// A chart of one or more curves over a shared x axis.
#[derive(Clone, Debug)]
pub struct LineChart {
    /// Caption above the chart.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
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
        let rgb = self.render(width, height).map_err(|e| {
            format!(
                "cannot draw chart `{}`: {e} (text needs a TrueType font, e.g. Debian's fonts-dejavu-core)",
                path.display()
            )
        })?;
        let img = image::RgbImage::from_raw(width, height, rgb).ok_or("chart buffer has the wrong size")?;
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .map_err(|e| format!("cannot encode `{}`: {e}", path.display()))?;
        write_atomic(path, &bytes).map_err(|e| format!("cannot write `{}`: {e}", path.display()))
    }

    /// The chart as packed RGB pixels.
    pub fn render(&self, width: u32, height: u32) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
        let mut buf = vec![255u8; (width * height * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
            root.fill(&WHITE)?;
            let finite =
                || self.series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite());
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for &(x, y) in finite() {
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
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))?;
            chart.configure_mesh().x_desc(&self.x_label).y_desc(&self.y_label).draw()?;
            for (k, s) in self.series.iter().enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let pts = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite());
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(&s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            }
            if self.series.len() > 1 {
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
        };
        let path = dir.path().join("c.png");
        chart.write_png(&path, 320, 200).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (320, 200));
        let blue = img.pixels().filter(|p| p.0 == [31, 119, 180]).count();
        assert!(blue > 50, "the first curve is drawn in its colour ({blue} pixels)");
    }
}
