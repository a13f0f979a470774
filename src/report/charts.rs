//! Line charts for the report, rendered to SVG strings with plotters and the
//! bundled font of the evaluate module (no system fonts needed).

use plotters::prelude::*;

use super::error::{ReportError, Result};
use crate::evaluate::{FONT_FAMILY, ensure_font};

/// Colours for successive series (colour-blind-safe Okabe–Ito palette).
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];

/// One named series of `(x, y)` points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points in drawing order.
    pub points: Vec<(f64, f64)>,
}

fn chart_err(chart: &str) -> impl Fn(String) -> ReportError + '_ {
    move |reason| ReportError::Chart { chart: chart.to_string(), reason }
}

/// Keeps at most `max` points, evenly spaced, so embedded SVGs stay small.
pub fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 2 {
        return points.to_vec();
    }
    let step = (points.len() - 1) as f64 / (max - 1) as f64;
    (0..max).map(|i| points[((i as f64 * step).round() as usize).min(points.len() - 1)]).collect()
}

/// Range of the finite values with a 5 % margin; a flat or empty series gets a unit range.
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// A line chart with a legend.
pub fn line_chart(title: &str, x_desc: &str, y_desc: &str, series: &[Series], size: (u32, u32)) -> Result<String> {
    ensure_font();
    let err = chart_err(title);
    let (x0, x1) = padded_range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = padded_range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(format!("{e:?}")))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_FAMILY, 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(format!("{e:?}")))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style((FONT_FAMILY, 12))
            .axis_desc_style((FONT_FAMILY, 13))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| err(format!("{e:?}")))?;
        for (i, s) in series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            chart
                // One path per series (plotters' `line_series` feature is not enabled).
                .draw_series(std::iter::once(PathElement::new(
                    s.points.iter().copied().filter(|p| p.1.is_finite()).collect::<Vec<_>>(),
                    colour,
                )))
                .map_err(|e| err(format!("{e:?}")))?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .label_font((FONT_FAMILY, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(format!("{e:?}")))?;
        root.present().map_err(|e| err(format!("{e:?}")))?;
    }
    Ok(svg)
}

/// Values per category for several series: categories down the y axis (first
/// on top, names read horizontally), values on a log10 x axis; values ≤ 0 or
/// non-finite are left out (they have no logarithm).
pub fn log_category_chart(
    title: &str,
    categories: &[String],
    x_desc: &str,
    series: &[(String, Vec<f64>)],
    size: (u32, u32),
) -> Result<String> {
    ensure_font();
    let err = chart_err(title);
    let positive = || series.iter().flat_map(|s| s.1.iter().copied()).filter(|v| v.is_finite() && *v > 0.0);
    let lo = positive().fold(f64::INFINITY, f64::min);
    let hi = positive().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() { (lo / 3.0, hi * 3.0) } else { (1e-12, 1.0) };
    let n = categories.len() as i32;
    // Category k is drawn at y = n - 1 - k so that the first one is on top.
    let name_at =
        |y: &i32| usize::try_from(n - 1 - *y).ok().and_then(|k| categories.get(k)).cloned().unwrap_or_default();
    let longest = categories.iter().map(|c| c.chars().count()).max().unwrap_or(1) as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(format!("{e:?}")))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_FAMILY, 16))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(15 + longest * 8)
            .build_cartesian_2d((lo..hi).log_scale(), -1..n)
            .map_err(|e| err(format!("{e:?}")))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_labels(categories.len() + 2)
            .y_label_formatter(&name_at)
            .x_label_formatter(&|v: &f64| format!("{v:.0e}"))
            .label_style((FONT_FAMILY, 12))
            .axis_desc_style((FONT_FAMILY, 13))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| err(format!("{e:?}")))?;
        for (k, (name, values)) in series.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let points: Vec<(f64, i32)> = values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite() && **v > 0.0)
                .map(|(i, v)| (*v, n - 1 - i as i32))
                .collect();
            chart
                .draw_series(points.iter().map(|p| Circle::new(*p, 4, colour.filled())))
                .map_err(|e| err(format!("{e:?}")))?
                .label(name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
        }
        chart
            .configure_series_labels()
            .label_font((FONT_FAMILY, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(format!("{e:?}")))?;
        root.present().map_err(|e| err(format!("{e:?}")))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimate_keeps_ends_and_count() {
        let pts: Vec<(f64, f64)> = (0..1001).map(|i| (i as f64, 0.0)).collect();
        let d = decimate(&pts, 11);
        assert_eq!(d.len(), 11);
        assert_eq!(d[0].0, 0.0);
        assert_eq!(d[10].0, 1000.0);
        assert_eq!(d[5].0, 500.0);
        assert_eq!(decimate(&pts[..5], 11).len(), 5);
    }

    #[test]
    fn charts_are_svg_with_their_legend() {
        let s = vec![
            Series { name: "surface".into(), points: vec![(0.0, 1.0), (1.0, 2.0)] },
            Series { name: "bit".into(), points: vec![(0.0, 0.5), (1.0, f64::NAN)] },
        ];
        let svg = line_chart("speeds", "t (s)", "rad/s", &s, (600, 300)).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        assert!(svg.contains("surface") && svg.contains("bit") && svg.contains("speeds"));
        let cats = vec!["normal".to_string(), "whirl_low".to_string()];
        let svg =
            log_category_chart("rates", &cats, "1/h", &[("bit_sub".into(), vec![0.0, 1e-6])], (600, 400)).unwrap();
        assert!(svg.contains("whirl_low") && svg.contains("bit_sub"));
    }
}
