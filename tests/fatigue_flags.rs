//! `drilltwin fatigue --input` driven from flags alone (issue #21): residue rules, class-based
//! counting and the rainflow matrix, the S–N forms, plain load files, time checks, units in the
//! console, raw-column mode, empty results and the duration convention. Every expected value is
//! counted or computed by hand in the test (never taken from our own output).

use arrow_array::{Array, Float64Array, Int64Array, RecordBatch, StringArray};
use drilltwin::dataset::{Dataset, Manifest};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Output;

use crate::util::Workdir;

/// The ASTM E1049-85 §5.4.4 example history (Fig./Table of the standard).
const E1049: [f64; 9] = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
fn table(wd: &Workdir, ds: &str) -> RecordBatch {
    Dataset::open(&wd.join(&format!("out/{ds}"))).unwrap().read_table().unwrap()
}
fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
}
fn i64s(b: &RecordBatch, name: &str) -> Vec<i64> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<Int64Array>().unwrap().values().to_vec()
}
fn strs(b: &RecordBatch, name: &str) -> Vec<String> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<StringArray>().unwrap();
    (0..a.len()).map(|i| a.value(i).to_string()).collect()
}
fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Σ count by range (Pa → MPa, rounded to 1e-6 MPa) of `user_cycles`.
fn counts_by_range_mpa(wd: &Workdir) -> Vec<(f64, f64)> {
    let c = table(wd, "user_cycles");
    let mut m: BTreeMap<i64, f64> = BTreeMap::new();
    for (r, n) in f64s(&c, "range_pa").iter().zip(f64s(&c, "count")) {
        *m.entry((r / 1e6 * 1e6).round() as i64).or_insert(0.0) += n;
    }
    m.into_iter().map(|(r, n)| (r as f64 / 1e6, n)).collect()
}

/// A headerless whitespace file `k value` (the "t x" files of data loggers).
fn write_tx(wd: &Workdir, name: &str, values: &[f64]) {
    let s: String = values.iter().enumerate().map(|(k, v)| format!("{k} {v}\n")).collect();
    wd.write(name, &s);
}

/// N·S^m = K with m = 3, K = 1e12, S the range in MPa: D = Σ count·Δσ³/1e12 by hand.
const NSMK: [&str; 10] =
    ["--sn-curve", "nsmk", "--sn-m", "3", "--sn-k", "1e12", "--sn-measure", "range", "--sn-unit", "MPa"];

fn run(wd: &Workdir, file: &str, extra: &[&str]) -> Output {
    let mut a = vec!["fatigue", "--input", file, "--column", "2", "--unit", "MPa", "--time-column", "1"];
    a.extend(extra);
    wd.drilltwin(&a)
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "exit {:?}\n{}\n{}", o.status.code(), stdout(o), stderr(o));
    stdout(o)
}

#[test]
fn e1049_example_from_a_headerless_text_file() {
    let wd = Workdir::new();
    write_tx(&wd, "e1049.txt", &E1049);
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none"]);
    let s = ok(&run(&wd, "e1049.txt", &a));
    // ASTM E1049-85: ranges 3 (0.5), 4 (1.5), 6 (0.5), 8 (1.0), 9 (0.5) — 4 cycles in 7 records.
    assert_eq!(counts_by_range_mpa(&wd), vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
    assert!(s.contains("4 counted (7 records)"), "{s}");
    assert!(s.contains("no header row"), "{s}");
    // D = (0.5·27 + 1.5·64 + 0.5·216 + 1·512 + 0.5·729)/1e12 = 1094e-12.
    let d = table(&wd, "user_damage");
    assert!(rel(f64s(&d, "damage")[0], 1094e-12) < 1e-12, "{:?}", f64s(&d, "damage"));
    assert_eq!(strs(&d, "equivalent_method"), ["column"], "a raw column is not a signed von Mises history");
    assert_eq!(strs(&d, "location"), ["user"]);
    let st = table(&wd, "user_settings");
    assert_eq!(strs(&st, "residue"), ["half"]);
    assert_eq!(strs(&st, "history_unit"), ["MPa"]);
    assert_eq!(strs(&st, "duration_convention"), ["samples"]);
    assert_eq!(strs(&st, "sn_measure"), ["range"]);
}

#[test]
fn residue_half_ignore_repeat_against_a_hand_count() {
    let wd = Workdir::new();
    write_tx(&wd, "e1049.txt", &E1049);
    let go = |residue: &str| {
        let mut a = NSMK.to_vec();
        a.extend(["--mean-stress", "none", "--residue", residue]);
        ok(&run(&wd, "e1049.txt", &a));
        (counts_by_range_mpa(&wd), f64s(&table(&wd, "user_damage"), "damage")[0])
    };
    let (c, d) = go("half");
    assert_eq!(c, vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
    assert!(rel(d, 1094e-12) < 1e-12);
    // Ignore: the only loop that closes in the pass is −1 → 3 (range 4): D = 64e-12.
    let (c, d) = go("ignore");
    assert_eq!(c, vec![(4.0, 1.0)]);
    assert!(rel(d, 64e-12) < 1e-12);
    // Repeat, by hand: residue −2, 1, −3, 5, −4, 4, −2 laid twice closes 1/−2 (3), 4/−3 (7) and
    // −4/5 (9); with the loop −1/3 (4): full cycles 3, 4, 7, 9, D = (27 + 64 + 343 + 729)e-12.
    let (c, d) = go("repeat");
    assert_eq!(c, vec![(3.0, 1.0), (4.0, 1.0), (7.0, 1.0), (9.0, 1.0)]);
    assert!(rel(d, 1163e-12) < 1e-12);
    assert_eq!(strs(&table(&wd, "user_settings"), "residue"), ["repeat"]);

    // The same from a location file, and `closed` counting cannot be combined with another residue.
    wd.write(
        "loc.toml",
        "[locations.bar]\nmean_stress = \"none\"\nresidue = \"repeat\"\n\
         [locations.bar.sn_curve]\nkind = \"nsmk\"\nm = 3.0\nk = 1e12\nmeasure = \"range\"\nunit = \"MPa\"\n",
    );
    ok(&run(&wd, "e1049.txt", &["--location", "loc.toml"]));
    assert_eq!(counts_by_range_mpa(&wd), vec![(3.0, 1.0), (4.0, 1.0), (7.0, 1.0), (9.0, 1.0)]);
    let o = run(&wd, "e1049.txt", &["--location", "loc.toml", "--counting", "closed", "--residue", "ignore"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("loc.toml") && stderr(&o).contains("always repeats the residue"), "{}", stderr(&o));
}

#[test]
fn class_binned_counts_and_the_rainflow_matrix_by_hand() {
    let wd = Workdir::new();
    write_tx(&wd, "h.txt", &[0.2, 7.9, 2.1, 5.2, 0.4, 9.6]);
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none", "--classes", "5", "--class-width", "2", "--class-lower", "0MPa"]);
    let s = ok(&run(&wd, "h.txt", &a));
    // Hand count. Classes of 2 MPa from 0: 0.2 → 0, 7.9 → 3, 2.1 → 1, 5.2 → 2, 0.4 → 0, 9.6 → 4
    // (midpoints 1, 7, 3, 5, 1, 9). ASTM on 0, 3, 1, 2, 0, 4: at 0 the loop 1→2 closes (full,
    // 1 class); 0→3 then holds the start point (half); at 4, 3→0 holds the start point (half);
    // 0→4 is left at the end (half). In MPa: 2 (1.0), 6 (0.5 + 0.5), 8 (0.5).
    assert_eq!(counts_by_range_mpa(&wd), vec![(2.0, 1.0), (6.0, 1.0), (8.0, 0.5)]);
    assert!(s.contains("classes     5 of 2.0000 MPa"), "{s}");
    // D = (1·2³ + 1·6³ + 0.5·8³)/1e12 = (8 + 216 + 256)e-12 = 480e-12.
    let d = f64s(&table(&wd, "user_damage"), "damage")[0];
    assert!(rel(d, 480e-12) < 1e-12, "{d}");
    // From–to cells (from class, to class, count): 0→3 (0.5, 1→7 MPa), 0→4 (0.5, 1→9),
    // 1→2 (1.0, 3→5), 3→0 (0.5, 7→1); range–mean: (6, 4) twice, (8, 5), (2, 4).
    let m = table(&wd, "user_rainflow_matrix");
    assert_eq!(i64s(&m, "from_class"), [0, 0, 1, 3]);
    assert_eq!(i64s(&m, "to_class"), [3, 4, 2, 0]);
    assert_eq!(f64s(&m, "count"), [0.5, 0.5, 1.0, 0.5]);
    assert_eq!(f64s(&m, "from_pa"), [1e6, 1e6, 3e6, 7e6]);
    assert_eq!(f64s(&m, "to_pa"), [7e6, 9e6, 5e6, 1e6]);
    assert_eq!(f64s(&m, "range_pa"), [6e6, 8e6, 2e6, 6e6]);
    assert_eq!(f64s(&m, "mean_pa"), [4e6, 5e6, 4e6, 4e6]);
    let cell_d = f64s(&m, "damage");
    for (got, want) in cell_d.iter().zip([108e-12, 256e-12, 8e-12, 108e-12]) {
        assert!(rel(*got, want) < 1e-12, "{cell_d:?}");
    }
    let st = table(&wd, "user_settings");
    assert_eq!(i64s(&st, "class_count"), [5]);
    assert_eq!(f64s(&st, "class_width_pa"), [2e6]);

    // Hysteresis of one class width. 3, 14, 12, 16, 45, 38, 41, 2 MPa on classes of 10 from 0 are
    // 0, 1, 1, 1, 4, 3, 4, 0: the 4 → 3 → 4 dip is a full cycle of 10 MPa, and 0 → 4 → 0 gives
    // 40 MPa (two halves). A hysteresis of 10 MPa drops the one-class dip.
    write_tx(&wd, "g.txt", &[3.0, 14.0, 12.0, 16.0, 45.0, 38.0, 41.0, 2.0]);
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none", "--classes", "5", "--class-width", "10", "--class-lower", "0"]);
    ok(&run(&wd, "g.txt", &a));
    assert_eq!(counts_by_range_mpa(&wd), vec![(10.0, 1.0), (40.0, 1.0)]);
    a.extend(["--hysteresis", "10"]);
    ok(&run(&wd, "g.txt", &a));
    assert_eq!(counts_by_range_mpa(&wd), vec![(40.0, 1.0)]);

    // A sample outside the grid is an error naming its line (no clipping).
    write_tx(&wd, "o.txt", &[1.0, 5.0, 12.0, 3.0]);
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none", "--classes", "5", "--class-width", "2", "--class-lower", "0"]);
    std::fs::remove_dir_all(wd.join("out")).unwrap();
    let o = run(&wd, "o.txt", &a);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("o.txt line 3 (data row 2, from 0)") && e.contains("outside the class grid"), "{e}");
    assert!(!wd.join("out").exists());
}

#[test]
fn three_forms_of_one_curve_give_the_same_life() {
    // One curve written three ways. Basquin S_a = a·N^b, a = 910.2 MPa, b = −0.1141. By hand:
    // N = (S/a)^(1/b) = a^m·S^−m with m = −1/b, so N·S^m = K with K = a^m (S amplitude, MPa);
    // N = 1/(ε·S^β) with β = m, ε = 1/K; on ranges S_r = 2·S_a: N·S_r^m = 2^m·K.
    let (a, b) = (910.2f64, -0.1141f64);
    let m = -1.0 / b;
    let k = a.powf(m);
    let wd = Workdir::new();
    let h: Vec<f64> = E1049.iter().map(|x| 50.0 * x).collect();
    write_tx(&wd, "h.txt", &h);
    // Expected: amplitudes 75 (0.5), 100 (1.5), 150 (0.5), 200 (1.0), 225 (0.5) MPa, D = Σ n/N.
    let d: f64 = [(75.0, 0.5), (100.0, 1.5), (150.0, 0.5), (200.0, 1.0), (225.0, 0.5)]
        .iter()
        .map(|(s, n)| n / (s / a).powf(1.0 / b))
        .sum();
    let (ms, bs, ks, es, k2s) = (
        format!("{m:.17e}"),
        format!("{b}"),
        format!("{k:.17e}"),
        format!("{:.17e}", 1.0 / k),
        format!("{:.17e}", 2f64.powf(m) * k),
    );
    let forms: Vec<Vec<&str>> = vec![
        vec![
            "--sn-curve",
            "basquin",
            "--sn-a",
            "910.2",
            "--sn-b",
            &bs,
            "--sn-measure",
            "amplitude",
            "--sn-unit",
            "MPa",
        ],
        vec!["--sn-curve", "nsmk", "--sn-m", &ms, "--sn-k", &ks, "--sn-measure", "amplitude", "--sn-unit", "MPa"],
        vec![
            "--sn-curve",
            "inverse_power",
            "--sn-epsilon",
            &es,
            "--sn-beta",
            &ms,
            "--sn-measure",
            "amplitude",
            "--sn-unit",
            "MPa",
        ],
        vec!["--sn-curve", "nsmk", "--sn-m", &ms, "--sn-k", &k2s, "--sn-measure", "range", "--sn-unit", "MPa"],
    ];
    for f in forms {
        let mut a = f.clone();
        a.extend(["--mean-stress", "none"]);
        ok(&run(&wd, "h.txt", &a));
        let got = f64s(&table(&wd, "user_damage"), "damage")[0];
        assert!(rel(got, d) < 1e-9, "{f:?}: {got} vs hand {d}");
    }
    // In a location file, K of the same curve with S in Pa is K·(10⁶)^m.
    wd.write(
        "loc.toml",
        &format!(
            "[locations.x]\nmean_stress = \"none\"\n[locations.x.sn_curve]\nkind = \"nsmk\"\nm = {m:.17e}\n\
             k = {:.17e}\nmeasure = \"amplitude\"\nunit = \"Pa\"\n",
            k * 1e6f64.powf(m)
        ),
    );
    ok(&run(&wd, "h.txt", &["--location", "loc.toml"]));
    assert!(rel(f64s(&table(&wd, "user_damage"), "damage")[0], d) < 1e-9);
    // A constant of another form, or a missing unit, is an error, not ignored.
    let o = run(
        &wd,
        "h.txt",
        &[
            "--sn-curve",
            "nsmk",
            "--sn-m",
            "3",
            "--sn-k",
            "1e12",
            "--sn-a",
            "9",
            "--sn-measure",
            "range",
            "--sn-unit",
            "MPa",
            "--mean-stress",
            "none",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--sn-a does not belong to --sn-curve nsmk"), "{}", stderr(&o));
    let o = run(
        &wd,
        "h.txt",
        &["--sn-curve", "nsmk", "--sn-m", "3", "--sn-k", "1e12", "--sn-measure", "range", "--mean-stress", "none"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--sn-unit"), "{}", stderr(&o));
}

/// Runs a bad input and checks: exit 2, the message names the file and `expect`, no `out`.
fn bad(wd: &Workdir, name: &str, content: &[u8], extra: &[&str], expect: &[&str]) {
    let _ = std::fs::remove_dir_all(wd.join("out"));
    std::fs::write(wd.join(name), content).unwrap();
    let mut a = vec!["fatigue", "--input", name, "--column", "x", "--unit", "MPa", "--time-column", "t"];
    a.extend(NSMK);
    a.extend(["--mean-stress", "none"]);
    a.extend(extra);
    let o = wd.drilltwin(&a);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {e}");
    assert!(e.contains(name), "{name}: message must name the file: {e}");
    for x in expect {
        assert!(e.contains(x), "{name}: expected `{x}` in: {e}");
    }
    assert!(!wd.join("out").exists(), "{name}: no output folder on a bad input");
}

#[test]
fn bad_inputs_exit_2_name_file_and_row_and_write_nothing() {
    let wd = Workdir::new();
    bad(&wd, "text.csv", b"t,x\n0,1\n1,abc\n2,0\n", &[], &["line 3 (data row 1, from 0)", "column `x`", "text `abc`"]);
    bad(&wd, "nan.csv", b"t,x\n0,1\n1,NaN\n2,0\n", &[], &["line 3", "`NaN` (not finite)"]);
    bad(&wd, "empty.csv", b"t,x\n0,1\n1,\n2,0\n", &[], &["line 3", "an empty cell"]);
    bad(
        &wd,
        "back.csv",
        b"t,x\n0,1\n1,2\n0.5,3\n2,0\n",
        &[],
        &["line 4 (data row 2, from 0)", "earlier than 1", "line 3"],
    );
    bad(
        &wd,
        "dup.csv",
        b"t,x\n0,1\n1,2\n1,3\n2,0\n",
        &[],
        &["line 4", "repeats the time of line 3", "--drop-duplicate-times"],
    );
    bad(&wd, "blank.csv", b"t,x\n0,1\n\n1,2\n2,0\n", &[], &["line 3 is blank", "--skip-blank-lines"]);
    bad(&wd, "ragged.csv", b"t,x\n0,1\n1\n2,0\n", &[], &["line 3", "1 field where the header row has 2"]);
    bad(&wd, "tabs.dat", b"t x\n0 1\n1 2 3\n", &[], &["line 3", "3 fields"]);
    bad(&wd, "binary.bin", &[0xff, 0xfe, 0x00, 0x41], &[], &["neither Parquet", "invalid UTF-8"]);
    bad(&wd, "nocol.csv", b"t,y\n0,1\n1,2\n", &[], &["no column `x`", "available columns"]);
    // Parquet: a null value names its row.
    let batch = RecordBatch::try_from_iter(vec![
        ("t", std::sync::Arc::new(Float64Array::from(vec![0.0, 1.0, 2.0, 3.0])) as _),
        ("x", std::sync::Arc::new(Float64Array::from(vec![Some(1.0), Some(2.0), None, Some(0.0)])) as _),
    ])
    .unwrap();
    let mut buf = Vec::new();
    let mut w = parquet::arrow::ArrowWriter::try_new(&mut buf, batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    bad(&wd, "null.parquet", &buf, &[], &["row 2 (from 0)", "a null (missing value)"]);
}

#[test]
fn repeated_times_and_blank_lines_can_be_dropped_and_are_reported() {
    let wd = Workdir::new();
    wd.write("d.csv", "t,x\n0,-2\n1,1\n1,7\n2,-3\n\n3,5\n");
    let mut a = vec!["fatigue", "--input", "d.csv", "--column", "x", "--unit", "MPa", "--time-column", "t"];
    a.extend(NSMK);
    a.extend(["--mean-stress", "none", "--drop-duplicate-times", "--skip-blank-lines"]);
    let o = wd.drilltwin(&a);
    ok(&o);
    let e = stderr(&o);
    assert!(e.contains("dropped 1 row with a repeated time (first at line 4 (data row 2, from 0))"), "{e}");
    assert!(e.contains("skipped 1 blank line inside the data (line 6)"), "{e}");
    // Kept: −2, 1, −3, 5 → ranges 3, 4, 8 as half cycles (the 7 at the repeated time is dropped).
    assert_eq!(counts_by_range_mpa(&wd), vec![(3.0, 0.5), (4.0, 0.5), (8.0, 0.5)]);
    assert!(stdout(&o).contains("samples     4 over"), "{}", stdout(&o));
}

#[test]
fn headerless_csv_keeps_its_first_sample_and_parquet_is_read_by_content() {
    let wd = Workdir::new();
    // The first line is data: before, `+0` became a column name and the sample was lost.
    wd.write("h.csv", "0,+0\n1,100\n2,-50\n3,80\n4,0\n");
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none"]);
    let s = ok(&run(&wd, "h.csv", &a));
    assert!(s.contains("samples     5 over") && s.contains("CSV, no header row"), "{s}");
    // 0, 100, −50, 80, 0: 0→100 (half, holds the start), 100→−50 (half), −50→80 (half), 80→0 (half).
    assert_eq!(counts_by_range_mpa(&wd), vec![(80.0, 0.5), (100.0, 0.5), (130.0, 0.5), (150.0, 0.5)]);
    assert_eq!(f64s(&table(&wd, "user_cycles"), "start_t_s")[0], 0.0);
    // --no-header on a file with a header reports the header's text as a bad value (the time
    // column `1` is read first: `t`).
    let mut b = a.clone();
    b.push("--no-header");
    wd.write("hh.csv", "t,x\n0,1\n");
    let o = run(&wd, "hh.csv", &b);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("line 1 (data row 0, from 0)") && stderr(&o).contains("text `t`"), "{}", stderr(&o));

    // Parquet under a text extension, and CSV under a Parquet extension.
    let batch = RecordBatch::try_from_iter(vec![
        ("1", std::sync::Arc::new(Float64Array::from((0..9).map(f64::from).collect::<Vec<_>>())) as _),
        ("2", std::sync::Arc::new(Float64Array::from(E1049.to_vec())) as _),
    ])
    .unwrap();
    let f = std::fs::File::create(wd.join("p.dat")).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    let s = ok(&run(&wd, "p.dat", &a));
    assert!(s.contains("(Parquet, 9 rows)"), "{s}");
    assert_eq!(counts_by_range_mpa(&wd), vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
    let csv: String = E1049.iter().enumerate().map(|(k, v)| format!("{k},{v}\n")).collect();
    wd.write("c.parquet", &csv);
    let s = ok(&run(&wd, "c.parquet", &a));
    assert!(s.contains("(CSV, no header row (columns 1–2), 9 rows)"), "{s}");
    assert_eq!(counts_by_range_mpa(&wd), vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
}

#[test]
fn raw_column_needs_no_route_and_no_s_ut_unless_the_correction_uses_it() {
    let wd = Workdir::new();
    write_tx(&wd, "h.txt", &E1049.map(|x| 50.0 * x));
    wd.write(
        "bar.toml",
        "[locations.bar]\nmean_stress = \"none\"\n\
         [locations.bar.sn_curve]\nkind = \"nsmk\"\nm = 3.0\nk = 1e12\nmeasure = \"range\"\nunit = \"MPa\"\n",
    );
    ok(&run(&wd, "h.txt", &["--location", "bar.toml"]));
    // Six loads need a route; the stage needs one too.
    let o = wd.drilltwin(&["fatigue", "--input", "h.txt", "--sample-rate-hz", "1", "--location", "bar.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("need a stress route"), "{}", stderr(&o));
    wd.write("p.toml", "[pipeline]\nname = \"t\"\n[stages.fatigue]\nlocations = \"bar.toml\"\n");
    let o = wd.drilltwin(&["fatigue", "--pipeline", "p.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bar.toml") && stderr(&o).contains("no stress route"), "{}", stderr(&o));
    // Gerber needs S_ut: the error names the key and the flag.
    let o = run(&wd, "h.txt", &["--location", "bar.toml", "--mean-stress", "gerber"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("ultimate_strength_pa") && e.contains("--ultimate-strength"), "{e}");
    // With S_ut = 690 MPa: Gerber by hand on the E1049 ×50 cycles (range, mean) in MPa.
    ok(&run(&wd, "h.txt", &["--location", "bar.toml", "--mean-stress", "gerber", "--ultimate-strength", "690MPa"]));
    let cycles: [(f64, f64, f64); 7] = [
        // (count, range, mean) of E1049 (REFERENCE.md §5) × 50 MPa.
        (0.5, 150.0, -25.0),
        (0.5, 200.0, -50.0),
        (1.0, 200.0, 50.0),
        (0.5, 400.0, 50.0),
        (0.5, 450.0, 25.0),
        (0.5, 400.0, 0.0),
        (0.5, 300.0, 50.0),
    ];
    // No credit for compressive means; σ_ar = σ_a/(1 − (σ_m/S_ut)²); on ranges 2·σ_ar.
    let d: f64 = cycles.iter().map(|(n, r, m)| n * (r / (1.0 - (m.max(0.0) / 690.0f64).powi(2))).powi(3) / 1e12).sum();
    assert!(rel(f64s(&table(&wd, "user_damage"), "damage")[0], d) < 1e-12);
    assert_eq!(f64s(&table(&wd, "user_settings"), "ultimate_strength_pa"), [690e6]);
}

#[test]
fn console_is_in_the_input_unit_with_si_beside_and_warns_on_unit_slips() {
    let wd = Workdir::new();
    // A small history in Pa with a curve in Pa: nothing may print as 0.0 MPa.
    wd.write("small.csv", "t,x\n0,0\n1,3.2\n2,-3.2\n3,0\n");
    let o = wd.drilltwin(&[
        "fatigue",
        "--input",
        "small.csv",
        "--column",
        "x",
        "--unit",
        "Pa",
        "--time-column",
        "t",
        "--sn-curve",
        "basquin",
        "--sn-a",
        "5",
        "--sn-b",
        "-0.1",
        "--sn-measure",
        "amplitude",
        "--sn-unit",
        "Pa",
        "--mean-stress",
        "none",
    ]);
    let s = ok(&o);
    assert!(s.contains("max range 6.4000 Pa") && s.contains("a = 5.000 Pa"), "{s}");
    assert!(!s.contains("0.0 MPa") && !s.contains("MPa"), "{s}");
    assert!(strs(&table(&wd, "user_damage"), "sn_curve")[0].contains("a=5.000 Pa"));
    // MPa history: MPa first, Pa beside.
    write_tx(&wd, "e.txt", &E1049);
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none"]);
    assert!(ok(&run(&wd, "e.txt", &a)).contains("max range 9.0000 MPa (9.0000e6 Pa)"));
    // S_ut typed in MPa where Pa is expected: a warning (the run goes on: no correction uses it).
    wd.write(
        "slip.toml",
        "[locations.s]\nmean_stress = \"none\"\nultimate_strength_pa = 690\n\
         [locations.s.sn_curve]\nkind = \"basquin\"\na = 1.2e9\nb = -0.09\nmeasure = \"amplitude\"\n",
    );
    let o = run(&wd, "e.txt", &["--location", "slip.toml"]);
    ok(&o);
    assert!(
        stderr(&o).contains("warning: ultimate_strength_pa = 690 Pa is below the largest stress"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("was it given in MPa"));
    // A Basquin a in Pa for a history in MPa: N < 1 for the largest cycle.
    let o = run(
        &wd,
        "e.txt",
        &[
            "--sn-curve",
            "basquin",
            "--sn-a",
            "1200",
            "--sn-b",
            "-0.09",
            "--sn-measure",
            "amplitude",
            "--sn-unit",
            "Pa",
            "--mean-stress",
            "none",
        ],
    );
    ok(&o);
    assert!(stderr(&o).contains("(< 1) for the largest amplitude"), "{}", stderr(&o));
}

#[test]
fn a_constant_series_keeps_the_schema_and_prints_no_negative_zero() {
    let wd = Workdir::new();
    wd.write("c.csv", "t,x\n0,5\n1,5\n2,5\n");
    let mut a = vec!["fatigue", "--input", "c.csv", "--column", "x", "--unit", "MPa", "--time-column", "t"];
    a.extend(NSMK);
    a.extend(["--mean-stress", "none"]);
    let s = ok(&wd.drilltwin(&a));
    assert!(s.contains("cycles      0 counted (0 records)"), "{s}");
    assert!(!s.contains("-0"), "{s}");
    assert!(s.contains("life        infinite (no cycle counted"), "{s}");
    assert!(!s.contains("endurance limit"), "the curve has no knee: {s}");
    for ds in ["user_cycles", "user_rainflow_matrix"] {
        let m = Manifest::read(&wd.join(&format!("out/{ds}"))).unwrap();
        assert_eq!((m.rows, m.files.len()), (0, 1), "{ds}: one zero-row file");
        let t = table(&wd, ds);
        assert_eq!(t.num_rows(), 0);
        assert!(t.schema().field_with_name("range_pa").is_ok(), "{ds} keeps its schema");
    }
    let d = table(&wd, "user_damage");
    assert_eq!(f64s(&d, "cycles")[0].to_bits(), 0f64.to_bits(), "cycles is +0, not -0");
    assert_eq!(f64s(&d, "life_h"), [f64::INFINITY]);
    // With a knee and cycles below it the message names the endurance limit; with no knee and no
    // damage (SWT with the formula applied to compressive means: never in tension) it does not.
    write_tx(&wd, "e.txt", &E1049);
    let mut k = NSMK.to_vec();
    k.extend(["--knee-cycles", "1e7", "--tail", "cutoff", "--mean-stress", "none"]);
    let s = ok(&run(&wd, "e.txt", &k));
    // Knee: Δσ = (1e12/1e7)^(1/3) = 46.416 MPa, above every range (≤ 9 MPa).
    assert!(s.contains("every cycle is below the endurance limit, 46.416 MPa"), "{s}");
    write_tx(&wd, "neg.txt", &E1049.map(|x| x - 10.0));
    let mut w = NSMK.to_vec();
    w.extend(["--mean-stress", "swt", "--compressive-mean", "formula"]);
    let s = ok(&run(&wd, "neg.txt", &w));
    assert!(s.contains("infinite (the counted cycles do no damage") && !s.contains("endurance"), "{s}");
}

#[test]
fn duration_convention_samples_or_span() {
    let wd = Workdir::new();
    write_tx(&wd, "e.txt", &E1049);
    let mut a = NSMK.to_vec();
    a.extend(["--mean-stress", "none"]);
    // 9 samples 1 s apart: samples × mean spacing = 9 s; t_last − t_first = 8 s.
    let s = ok(&run(&wd, "e.txt", &a));
    assert!(s.contains("9 over 9.000000 s (duration = samples × mean spacing)"), "{s}");
    let d = table(&wd, "user_damage");
    assert_eq!(f64s(&d, "duration_s"), [9.0]);
    assert!(rel(f64s(&d, "damage_per_h")[0], 1094e-12 * 3600.0 / 9.0) < 1e-12);
    a.extend(["--duration", "span"]);
    let s = ok(&run(&wd, "e.txt", &a));
    assert!(s.contains("9 over 8.000000 s (duration = t_last − t_first)"), "{s}");
    let d = table(&wd, "user_damage");
    assert_eq!(f64s(&d, "duration_s"), [8.0]);
    assert!(rel(f64s(&d, "damage_per_h")[0], 1094e-12 * 3600.0 / 8.0) < 1e-12);
    assert_eq!(strs(&table(&wd, "user_settings"), "duration_convention"), ["span"]);
    // From a location file.
    wd.write(
        "loc.toml",
        "[locations.bar]\nmean_stress = \"none\"\nduration = \"span\"\n\
         [locations.bar.sn_curve]\nkind = \"nsmk\"\nm = 3.0\nk = 1e12\nmeasure = \"range\"\nunit = \"MPa\"\n",
    );
    ok(&run(&wd, "e.txt", &["--location", "loc.toml"]));
    assert_eq!(f64s(&table(&wd, "user_damage"), "duration_s"), [8.0]);
}

#[test]
fn flags_and_location_file_give_the_same_result() {
    let wd = Workdir::new();
    write_tx(&wd, "h.txt", &[0.2, 7.9, 2.1, 5.2, 0.4, 9.6]);
    let mut a = NSMK.to_vec();
    a.extend([
        "--mean-stress",
        "none",
        "--classes",
        "5",
        "--class-width",
        "2",
        "--class-lower",
        "0",
        "--residue",
        "repeat",
        "--hysteresis",
        "1",
        "--duration",
        "span",
    ]);
    ok(&run(&wd, "h.txt", &a));
    let by_flags = (tree(&wd.join("out/user_cycles")), tree(&wd.join("out/user_rainflow_matrix")));
    let flags_damage = f64s(&table(&wd, "user_damage"), "damage_per_h")[0];
    std::fs::remove_dir_all(wd.join("out")).unwrap();
    wd.write(
        "loc.toml",
        "[locations.user]\nmean_stress = \"none\"\nresidue = \"repeat\"\ngate_pa = 1e6\nduration = \"span\"\n\
         [locations.user.classes]\ncount = 5\nwidth_pa = 2e6\nlower_pa = 0.0\n\
         [locations.user.sn_curve]\nkind = \"nsmk\"\nm = 3.0\nk = 1e12\nmeasure = \"range\"\nunit = \"MPa\"\n",
    );
    ok(&run(&wd, "h.txt", &["--location", "loc.toml"]));
    assert_eq!((tree(&wd.join("out/user_cycles")), tree(&wd.join("out/user_rainflow_matrix"))), by_flags);
    assert_eq!(f64s(&table(&wd, "user_damage"), "damage_per_h")[0], flags_damage);
}

fn tree(p: &Path) -> Vec<(String, Vec<u8>)> {
    crate::util::tree_bytes(p)
}

#[test]
fn ensure_file_writes_a_zero_row_file_only_where_nothing_was_written() {
    use arrow_schema::{DataType, Schema};
    use drilltwin::dataset::units::si_field;
    use drilltwin::dataset::{DatasetWriter, Provenance};
    let wd = Workdir::new();
    let schema = std::sync::Arc::new(Schema::new(vec![si_field("range_pa", DataType::Float64, "range")]));
    let prov = Provenance::new("fatigue", serde_json::json!({}), vec![]);
    let mut w = DatasetWriter::create(wd.path(), "d", schema.clone(), &["label"], prov).unwrap();
    let b = RecordBatch::try_new(schema, vec![std::sync::Arc::new(Float64Array::from(vec![1.0, 2.0]))]).unwrap();
    w.write(&["a"], &b).unwrap();
    w.ensure_file(&["a"]).unwrap();
    w.ensure_file(&["b"]).unwrap();
    let m = w.commit().unwrap();
    let files: Vec<(&str, u64)> = m.files.iter().map(|f| (f.path.as_str(), f.rows)).collect();
    assert_eq!(files, vec![("label=a/part-00000.parquet", 2), ("label=b/part-00000.parquet", 0)]);
    let t = Dataset::open(&wd.join("d")).unwrap().read_table().unwrap();
    assert_eq!(f64s(&t, "range_pa"), [1.0, 2.0]);
    assert!(wd.join("d").join("label=b/part-00000.parquet").is_file());
}
