//! The HTML run report: structure without a browser (every section, images
//! inline as data URIs, nothing fetched from the network), graceful absence,
//! and tolerance of the life datasets' columns. The browser check is
//! tests/browser/check_report.sh.

use arrow_array::{Float64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use drilltwin::report::{NOT_PRODUCED, SECTIONS, render_report};
use std::sync::Arc;

use crate::util::Workdir;

/// Checks what any report must satisfy and returns the number of `<img>` elements.
pub fn check_structure(html: &str) -> usize {
    assert!(html.starts_with("<!DOCTYPE html>"), "{}", &html[..html.len().min(80)]);
    assert!(html.trim_end().ends_with("</html>"));
    for (id, heading) in SECTIONS {
        assert!(html.contains(&format!("<section id=\"{id}\">")), "section {id} missing");
        assert!(html.contains(heading.split(':').next().unwrap()), "heading of {id} missing");
    }
    // Self-contained: no network references of any kind, no external scripts or styles.
    for bad in ["http://", "https://", "<script src", "<link", "@import", "url(", "<iframe"] {
        assert!(!html.contains(bad), "report contains {bad:?}");
    }
    let mut images = 0;
    for (i, _) in html.match_indices("<img ") {
        let tag = &html[i..i + html[i..].find('>').unwrap()];
        let src = tag.split("src=\"").nth(1).unwrap_or_else(|| panic!("img without src: {tag:.80}"));
        assert!(
            src.starts_with("data:image/svg+xml;base64,") || src.starts_with("data:image/png;base64,"),
            "image not inline: {src:.60}"
        );
        images += 1;
    }
    images
}

#[test]
fn an_empty_output_root_gives_every_section_saying_not_produced() {
    let wd = Workdir::new();
    let html = render_report(wd.path()).unwrap();
    assert_eq!(check_structure(&html), 0);
    for (id, _) in SECTIONS {
        let start = html.find(&format!("<section id=\"{id}\">")).unwrap();
        let body = &html[start..start + html[start..].find("</section>").unwrap()];
        assert!(body.contains(NOT_PRODUCED), "section {id} does not say it was not produced: {body}");
    }
}

#[test]
fn component_life_is_ranked_by_remaining_life_whatever_its_other_columns() {
    let wd = Workdir::new();
    let dir = wd.join("out/component_life");
    std::fs::create_dir_all(&dir).unwrap();
    let schema = Arc::new(Schema::new(vec![
        Field::new("component_id", DataType::Utf8, false),
        Field::new("some_future_column", DataType::Utf8, false),
        Field::new("remaining_life_h", DataType::Float64, false),
    ]));
    let b = RecordBatch::try_new(
        schema.clone(),
        vec![
            Arc::new(StringArray::from(vec!["pipe_long", "bit_sub_short", "idle_forever"])),
            Arc::new(StringArray::from(vec!["a", "b", "c"])),
            Arc::new(Float64Array::from(vec![500.0, 20.0, f64::INFINITY])),
        ],
    )
    .unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(
        std::fs::File::create(dir.join("part-00000.parquet")).unwrap(),
        schema,
        None,
    )
    .unwrap();
    w.write(&b).unwrap();
    w.close().unwrap();
    let html = render_report(&wd.join("out")).unwrap();
    check_structure(&html);
    let life = &html[html.find("<section id=\"life\">").unwrap()..];
    let life = &life[..life.find("</section>").unwrap()];
    assert!(life.contains("some_future_column"), "{life}");
    let pos = |s: &str| life.find(s).unwrap_or_else(|| panic!("{s} missing: {life}"));
    assert!(pos("bit_sub_short") < pos("pipe_long") && pos("pipe_long") < pos("idle_forever"), "{life}");
    assert!(life.contains("∞"));
    // The other sections still say their datasets are absent.
    assert!(html[..html.find("<section id=\"life\">").unwrap()].contains(NOT_PRODUCED));
}

#[test]
fn a_corrupt_run_record_is_an_error_naming_the_file() {
    let wd = Workdir::new();
    wd.write("_run.json", "{ not json");
    let e = render_report(wd.path()).unwrap_err().to_string();
    assert!(e.contains("_run.json") && e.contains("not JSON"), "{e}");
}
