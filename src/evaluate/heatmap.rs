//! Confusion-matrix heatmaps rendered in memory (SVG string, PNG bytes).
//!
//! Text uses the bundled DejaVu Sans Mono (`DejaVuSansMono.ttf` next to this
//! file; Bitstream Vera licence, redistribution permitted, see
//! `DejaVuSansMono.LICENSE`) through plotters' `ab_glyph` backend, so no
//! system fonts or fontconfig are needed. Rendering does no file I/O: callers
//! write the returned bytes wherever they like.

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, FontTransform, register_font};

use super::confusion::{ConfusionMatrix, UNKNOWN};
use super::error::{EvaluateError, Result};

const FONT_BYTES: &[u8] = include_bytes!("DejaVuSansMono.ttf");
/// Family name under which the bundled font is registered.
pub(crate) const FAMILY: &str = "sans-serif";
/// Advance width of DejaVu Sans Mono, in em (used to reserve label margins).
const MONO_ADVANCE_EM: f64 = 0.602;

static REGISTER: Once = Once::new();

pub(crate) fn ensure_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TTF (checked by the tests); failure would only
        // mean text is missing, which the SVG/PNG tests would catch.
        let _ = register_font(FAMILY, FontStyle::Normal, FONT_BYTES);
    });
}

/// Heatmap layout options (plain struct: every field has a sensible default).
#[derive(Debug, Clone, PartialEq)]
pub struct HeatmapParams {
    /// Image width, px (default 1000, minimum 200).
    pub width: u32,
    /// Image height, px (default 900, minimum 200).
    pub height: u32,
    /// Title drawn at the top (default "Confusion matrix").
    pub title: String,
    /// Colour cells by the row-normalised fraction (recall view, default true)
    /// rather than by the count relative to the largest cell.
    pub normalise_rows: bool,
    /// Font size, px (default 14).
    pub font_px: u32,
}

impl Default for HeatmapParams {
    fn default() -> Self {
        Self { width: 1000, height: 900, title: "Confusion matrix".into(), normalise_rows: true, font_px: 14 }
    }
}

impl HeatmapParams {
    /// Validates sizes, naming the field.
    pub fn check(&self) -> Result<()> {
        for (param, v) in [("width", self.width), ("height", self.height)] {
            if !(200..=20_000).contains(&v) {
                return Err(EvaluateError::InvalidParam {
                    param,
                    reason: format!("must be within 200–20000 px, got {v}"),
                });
            }
        }
        if !(6..=72).contains(&self.font_px) {
            return Err(EvaluateError::InvalidParam {
                param: "font_px",
                reason: format!("must be within 6–72 px, got {}", self.font_px),
            });
        }
        Ok(())
    }
}

fn render_err<E: std::fmt::Debug>(e: E) -> EvaluateError {
    EvaluateError::Render { reason: format!("{e:?}") }
}

/// Renders the heatmap as an SVG document.
pub fn render_svg(cm: &ConfusionMatrix, params: &HeatmapParams) -> Result<String> {
    params.check()?;
    ensure_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (params.width, params.height)).into_drawing_area();
        draw(&root, cm, params)?;
        root.present().map_err(render_err)?;
    }
    Ok(svg)
}

/// Renders the heatmap as PNG bytes (8-bit RGB).
pub fn render_png(cm: &ConfusionMatrix, params: &HeatmapParams) -> Result<Vec<u8>> {
    params.check()?;
    ensure_font();
    let (w, h) = (params.width, params.height);
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root, cm, params)?;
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

/// White → dark blue ramp.
fn shade(f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(lerp(255.0, 8.0), lerp(255.0, 48.0), lerp(255.0, 107.0))
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, cm: &ConfusionMatrix, p: &HeatmapParams) -> Result<()> {
    root.fill(&WHITE).map_err(render_err)?;
    let n = cm.labels().len();
    let cols: Vec<&str> = cm.labels().iter().map(String::as_str).chain([UNKNOWN]).collect();
    let fpx = p.font_px as f64;
    let longest = cols.iter().map(|s| s.chars().count()).max().unwrap_or(1) as f64;
    let label_px = (longest * fpx * MONO_ADVANCE_EM).ceil() as i32 + 10;
    let title_px = (fpx * 2.2) as i32;
    let axis_px = (fpx * 1.6) as i32;
    let left = axis_px + label_px;
    let top = title_px + axis_px + label_px;
    let (w, h) = (p.width as i32, p.height as i32);
    let cell = ((w - left - 10) / (n as i32 + 1)).min((h - top - 10) / n as i32);
    if cell < 4 {
        return Err(EvaluateError::InvalidParam {
            param: "width",
            reason: format!(
                "{}×{} px leaves {cell} px per cell for {n} labels; enlarge the image or shorten labels",
                p.width, p.height
            ),
        });
    }
    let font = (FAMILY, p.font_px).into_font();
    let centred = TextStyle::from(font.clone()).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center));
    let white_centred = centred.clone().color(&WHITE);
    let right = TextStyle::from(font.clone()).color(&BLACK).pos(Pos::new(HPos::Right, VPos::Center));
    // Rotated 270° the text runs bottom-to-top; anchoring Left/Center puts its start at the grid.
    let vertical = TextStyle::from(font.clone().transform(FontTransform::Rotate270))
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let title =
        TextStyle::from((FAMILY, p.font_px + 4).into_font()).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center));
    let draw_text = |s: &str, xy: (i32, i32), st: &TextStyle| {
        root.draw(&Text::new(s.to_string(), xy, st.clone())).map_err(render_err)
    };

    let grid_w = cell * (n as i32 + 1);
    let grid_h = cell * n as i32;
    draw_text(&p.title, (w / 2, title_px / 2), &title)?;
    draw_text("predicted", (left + grid_w / 2, title_px + axis_px / 2), &centred)?;
    let true_axis = TextStyle::from(font.transform(FontTransform::Rotate270))
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    draw_text("true", (axis_px / 2, top + grid_h / 2), &true_axis)?;

    let max_cell = cm.counts().iter().flatten().copied().max().unwrap_or(0).max(1) as f64;
    for (c, name) in cols.iter().enumerate() {
        let x = left + c as i32 * cell + cell / 2;
        draw_text(name, (x, top - 5), &vertical)?;
    }
    for (r, name) in cm.labels().iter().enumerate() {
        let y0 = top + r as i32 * cell;
        draw_text(name, (left - 5, y0 + cell / 2), &right)?;
        let support = cm.support(r).max(1) as f64;
        for c in 0..=n {
            let x0 = left + c as i32 * cell;
            let count = cm.count(r, c);
            let f = count as f64 / if p.normalise_rows { support } else { max_cell };
            root.draw(&Rectangle::new([(x0, y0), (x0 + cell, y0 + cell)], shade(f).filled())).map_err(render_err)?;
            root.draw(&Rectangle::new([(x0, y0), (x0 + cell, y0 + cell)], RGBColor(200, 200, 200)))
                .map_err(render_err)?;
            let st = if f > 0.5 { &white_centred } else { &centred };
            draw_text(&count.to_string(), (x0 + cell / 2, y0 + cell / 2), st)?;
        }
    }
    // Separate the unknown column: it is a rejection, not a class.
    let xu = left + n as i32 * cell;
    root.draw(&PathElement::new(vec![(xu, top), (xu, top + grid_h)], BLACK.stroke_width(2))).map_err(render_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::VIBRATION_LABELS;

    fn matrix() -> ConfusionMatrix {
        let mut m = ConfusionMatrix::new(VIBRATION_LABELS).unwrap();
        for (i, l) in VIBRATION_LABELS.iter().enumerate() {
            m.add_count(l, l, 10 + i as u64).unwrap();
            m.add_count(l, VIBRATION_LABELS[(i + 1) % 10], 2).unwrap();
        }
        m.add_count("whirl_medium", UNKNOWN, 3).unwrap();
        m
    }

    #[test]
    fn svg_contains_every_label_and_counts() {
        let svg = render_svg(&matrix(), &HeatmapParams::default()).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"));
        for l in VIBRATION_LABELS.iter().chain([&UNKNOWN]) {
            // plotters writes each text element on its own line.
            assert!(svg.contains(&format!("\n{l}\n")), "missing label {l}");
        }
        for c in ["10", "19", "3", "2"] {
            assert!(svg.contains(&format!("\n{c}\n")), "missing count {c}");
        }
    }

    #[test]
    fn png_decodes_to_expected_size_and_has_ink() {
        let p = HeatmapParams { width: 640, height: 480, ..Default::default() };
        let bytes = render_png(&matrix(), &p).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (640, 480));
        // Label text is drawn in the left margin, which has no cells: black-ish pixels there mean glyphs rendered.
        let dark_in_margin = (100..400)
            .flat_map(|y| (0..60).map(move |x| (y * 640 + x) * 3))
            .filter(|&i| buf[i] < 100 && buf[i + 1] < 100 && buf[i + 2] < 100)
            .count();
        assert!(dark_in_margin > 50, "no text rendered ({dark_in_margin} dark px)");
    }

    #[test]
    fn empty_and_tiny_matrices_render() {
        let m = ConfusionMatrix::new(["only"]).unwrap();
        let svg = render_svg(&m, &HeatmapParams::default()).unwrap();
        assert!(svg.contains("\nonly\n") && svg.contains("\n0\n"));
        assert!(!render_png(&m, &HeatmapParams::default()).unwrap().is_empty());
    }

    #[test]
    fn invalid_size() {
        let p = HeatmapParams { width: 10, ..Default::default() };
        assert!(matches!(render_svg(&matrix(), &p), Err(EvaluateError::InvalidParam { param: "width", .. })));
        let p = HeatmapParams { font_px: 200, ..Default::default() };
        assert!(matches!(render_png(&matrix(), &p), Err(EvaluateError::InvalidParam { param: "font_px", .. })));
    }
}
