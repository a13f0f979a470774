//! Study figures rendered in memory (SVG text, PNG bytes) with plotters and the bundled font of
//! [`evaluate`](crate::evaluate): a filled-contour map of a response surface over two factors, and
//! a line chart of responses against one factor. No file I/O.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::error::DoeError;
use crate::evaluate::{FAMILY, ensure_font};

fn render_err<E: std::fmt::Debug>(e: E) -> DoeError {
    DoeError::Render(format!("{e:?}"))
}

/// A filled-contour map of `f(x, y)` over a box, with the design points and the optimum marked.
pub struct ContourPlot<'a> {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// x range (natural units).
    pub x_range: (f64, f64),
    /// y range (natural units).
    pub y_range: (f64, f64),
    /// The surface, in natural units.
    pub f: &'a (dyn Fn(f64, f64) -> f64 + Sync),
    /// Design points (natural units).
    pub points: Vec<(f64, f64)>,
    /// The optimum (natural units).
    pub optimum: Option<(f64, f64)>,
    /// Number of colour bands. Default 12.
    pub bands: usize,
}

/// A line chart: one polyline with markers per series.
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// (name, points) per series.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

const SIZE: (u32, u32) = (900, 700);
const GRID: usize = 120;

/// Blue (low) → yellow → red (high).
fn ramp(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let stops =
        [(49.0, 54.0, 149.0), (116.0, 173.0, 209.0), (254.0, 224.0, 144.0), (244.0, 109.0, 67.0), (165.0, 0.0, 38.0)];
    let s = t * (stops.len() - 1) as f64;
    let i = (s.floor() as usize).min(stops.len() - 2);
    let u = s - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let l = |x: f64, y: f64| (x + (y - x) * u).round() as u8;
    RGBColor(l(a.0, b.0), l(a.1, b.1), l(a.2, b.2))
}

fn draw_contour<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, p: &ContourPlot) -> Result<(), DoeError> {
    root.fill(&WHITE).map_err(render_err)?;
    let bands = p.bands.max(2);
    let (x0, x1) = p.x_range;
    let (y0, y1) = p.y_range;
    let cell = |i: usize, n: usize, a: f64, b: f64| a + (b - a) * (i as f64 + 0.5) / n as f64;
    let values: Vec<f64> =
        (0..GRID * GRID).map(|k| (p.f)(cell(k % GRID, GRID, x0, x1), cell(k / GRID, GRID, y0, y1))).collect();
    let (vmin, vmax) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    let span = if vmax > vmin { vmax - vmin } else { 1.0 };
    let band = |v: f64| (((v - vmin) / span * bands as f64).floor() as usize).min(bands - 1);
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w as i32 - 170);
    let font = (FAMILY, 16).into_font();
    let mut chart = ChartBuilder::on(&main)
        .caption(&p.title, (FAMILY, 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(render_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style(font.clone())
        .axis_desc_style(font.clone())
        .draw()
        .map_err(render_err)?;
    let dx = (x1 - x0) / GRID as f64;
    let dy = (y1 - y0) / GRID as f64;
    chart
        .draw_series((0..GRID * GRID).map(|k| {
            let (i, j) = (k % GRID, k / GRID);
            let c = ramp((band(values[k]) as f64 + 0.5) / bands as f64);
            let (a, b) = (x0 + dx * i as f64, y0 + dy * j as f64);
            Rectangle::new([(a, b), (a + dx, b + dy)], c.filled())
        }))
        .map_err(render_err)?;
    chart
        .draw_series(p.points.iter().map(|&(x, y)| Circle::new((x, y), 5, BLACK.stroke_width(2))))
        .map_err(render_err)?
        .label("design points")
        .legend(|(x, y)| Circle::new((x, y), 5, BLACK.stroke_width(2)));
    if let Some((x, y)) = p.optimum {
        chart.draw_series(std::iter::once(Cross::new((x, y), 9, WHITE.stroke_width(4)))).map_err(render_err)?;
        chart
            .draw_series(std::iter::once(Cross::new((x, y), 8, BLACK.stroke_width(2))))
            .map_err(render_err)?
            .label("optimum")
            .legend(|(x, y)| Cross::new((x, y), 6, BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font.clone())
        .draw()
        .map_err(render_err)?;
    // colour bar with the band limits
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(57)
        .margin_right(8)
        .y_label_area_size(110)
        .build_cartesian_2d(0.0..1.0, vmin..(vmin + span))
        .map_err(render_err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(bands + 1)
        .y_label_formatter(&|v| format!("{v:.3e}"))
        .label_style((FAMILY, 13).into_font())
        .draw()
        .map_err(render_err)?;
    cb.draw_series((0..bands).map(|b| {
        let lo = vmin + span * b as f64 / bands as f64;
        let hi = vmin + span * (b + 1) as f64 / bands as f64;
        Rectangle::new([(0.0, lo), (1.0, hi)], ramp((b as f64 + 0.5) / bands as f64).filled())
    }))
    .map_err(render_err)?;
    Ok(())
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(0, 0, 0),
];

fn draw_lines<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, p: &LinePlot) -> Result<(), DoeError> {
    root.fill(&WHITE).map_err(render_err)?;
    let all: Vec<(f64, f64)> =
        p.series.iter().flat_map(|s| s.1.iter().copied()).filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    if all.is_empty() {
        return Err(DoeError::Render("line plot has no finite points".into()));
    }
    let (mut xa, mut xb, mut ya, mut yb) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |(a, b, c, d), (x, y)| {
            (a.min(*x), b.max(*x), c.min(*y), d.max(*y))
        });
    if xb <= xa {
        xa -= 1.0;
        xb += 1.0;
    }
    let pad = if yb > ya { 0.08 * (yb - ya) } else { 0.5 * ya.abs().max(1.0) };
    ya = (ya - pad).min(if ya >= 0.0 { 0.0 } else { ya - pad });
    yb += pad;
    let font = (FAMILY, 16).into_font();
    let mut chart = ChartBuilder::on(root)
        .caption(&p.title, (FAMILY, 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(xa..xb, ya..yb)
        .map_err(render_err)?;
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .y_label_formatter(&|v| format!("{v:.3e}"))
        .label_style(font.clone())
        .axis_desc_style(font.clone())
        .draw()
        .map_err(render_err)?;
    for (i, (name, pts)) in p.series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(std::iter::once(PathElement::new(pts.clone(), c.stroke_width(2))))
            .map_err(render_err)?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&xy| Circle::new(xy, 4, c.filled()))).map_err(render_err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font)
        .draw()
        .map_err(render_err)?;
    Ok(())
}

fn svg_of(draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), DoeError>) -> Result<String, DoeError> {
    ensure_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root)?;
        root.present().map_err(render_err)?;
    }
    Ok(svg)
}

fn png_of(draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), DoeError>) -> Result<Vec<u8>, DoeError> {
    ensure_font();
    let (w, h) = SIZE;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(render_err)?;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(render_err)?;
        writer.write_image_data(&rgb).map_err(render_err)?;
    }
    Ok(out)
}

impl ContourPlot<'_> {
    /// SVG document.
    pub fn svg(&self) -> Result<String, DoeError> {
        svg_of(|r| draw_contour(r, self))
    }
    /// PNG bytes (8-bit RGB).
    pub fn png(&self) -> Result<Vec<u8>, DoeError> {
        png_of(|r| draw_contour(r, self))
    }
}

impl LinePlot {
    /// SVG document.
    pub fn svg(&self) -> Result<String, DoeError> {
        svg_of(|r| draw_lines(r, self))
    }
    /// PNG bytes (8-bit RGB).
    pub fn png(&self) -> Result<Vec<u8>, DoeError> {
        png_of(|r| draw_lines(r, self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contour_and_lines_render() {
        let f = |x: f64, y: f64| x * x + y;
        let c = ContourPlot {
            title: "surface".into(),
            x_label: "D1 (m)".into(),
            y_label: "D2 (m)".into(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 2.0),
            f: &f,
            points: vec![(0.0, 0.0), (1.0, 2.0)],
            optimum: Some((0.0, 0.0)),
            bands: 10,
        };
        let svg = c.svg().unwrap();
        assert!(svg.contains("<svg") && svg.contains("D1 (m)") && svg.contains("optimum"));
        let png = c.png().unwrap();
        let mut r = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), SIZE);
        let l = LinePlot {
            title: "fluctuation".into(),
            x_label: "rpm".into(),
            y_label: "N·m".into(),
            series: vec![
                ("eq36".into(), vec![(30.0, 1.0), (50.0, 2.0)]),
                ("constant".into(), vec![(30.0, 0.5), (50.0, 3.0)]),
            ],
        };
        let svg = l.svg().unwrap();
        assert!(svg.contains("eq36") && svg.contains("constant"));
        assert!(!l.png().unwrap().is_empty());
        assert!(LinePlot { series: vec![], ..l }.svg().is_err());
    }
}
