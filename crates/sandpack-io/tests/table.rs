//! Tables: CSV rows must read back to the same f64 bit patterns (shortest round-trip
//! printing) and a row of the wrong length is an error naming the file and row, with no file
//! written. JSON is pretty-printed and parses back to the same value.

use std::path::PathBuf;

use sandpack_io::table::*;

fn path(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("table");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn csv_round_trip_exact() {
    let rows = vec![
        vec![0.0, 1e-20, 0.1 + 0.2],
        vec![1000.0, -1.0 / 3.0, 6.02214076e23],
        vec![f64::NAN, 5e-324, 123456789.0],
    ];
    let p = path("t.csv");
    write_csv(&p, &["step", "strain", "q (Pa)"], &rows).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "step,strain,q (Pa)");
    assert!(
        text.contains("\n1000,"),
        "integers print as integers: {text}"
    );
    for (line, row) in lines.zip(&rows) {
        let back: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        for (a, b) in back.iter().zip(row) {
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        }
    }
}

#[test]
fn csv_row_length_checked() {
    let p = path("bad.csv");
    let e = write_csv(&p, &["a", "b"], &[vec![1.0, 2.0], vec![3.0]]).unwrap_err();
    assert!(
        e.to_string().contains("bad.csv") && e.to_string().contains("row 1"),
        "{e}"
    );
    assert!(!p.exists());
}

#[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
struct Row {
    name: String,
    k: f64,
    n: u32,
}

#[test]
fn records_and_json() {
    let rows = vec![
        Row {
            name: "a, quoted".into(),
            k: 1e-12,
            n: 3,
        },
        Row {
            name: "b".into(),
            k: 0.1 + 0.2,
            n: 4,
        },
    ];
    let p = path("r.csv");
    write_csv_records(&p, &rows).unwrap();
    let mut rd = csv::Reader::from_path(&p).unwrap();
    let back: Vec<Row> = rd.deserialize().map(|r| r.unwrap()).collect();
    assert_eq!(back, rows);

    let p = path("r.json");
    write_json(&p, &rows).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("\n  {"), "pretty-printed");
    let back: Vec<Row> = serde_json::from_str(&text).unwrap();
    assert_eq!(back, rows);
}
