//! End-to-end check of the VTK output: snapshots written by `output::vtk` and a
//! series written by `output::pvd` are read back by VTK itself (the reader ParaView
//! uses) through `tests/read_vtk.py`, and compared with what was written.
//!
//! The Python interpreter is `$SPHDIFF_PYTHON`, else `<repo>/.venv/bin/python`
//! (made by `.ci/run`). Without either the test is skipped with a loud message,
//! except under CI (`CI` set), where a missing reader is a failure.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use sph_diffusion::output::pvd::Collection;
use sph_diffusion::output::vtk::{write_vtu_at, Compression, Field, FieldData};

/// One snapshot: what is written, and hence what VTK must read back.
struct Snapshot {
    time: f64,
    file: String,
    points: Vec<[f64; 3]>,
    fields: Vec<Field>,
}

/// Deterministic pseudo-random numbers (SplitMix64), so failures are reproducible.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Values over many magnitudes, with a few awkward ones mixed in, so that a
    /// lossy path (Float32, decimal text, wrong byte order) cannot go unnoticed.
    fn value(&mut self) -> f64 {
        const SPECIAL: [f64; 6] = [0.0, -0.0, 1.0 / 3.0, 5e-324, f64::MIN_POSITIVE, -1e300];
        let r = self.next_u64();
        if r & 0xF == 0 {
            SPECIAL[(r >> 8) as usize % SPECIAL.len()]
        } else {
            let exponent = (r >> 8) % 61;
            self.unit() * 10f64.powi(exponent as i32 - 30)
        }
    }
}

fn make_snapshot(seed: u64, n: usize, time: f64, file: &str) -> Snapshot {
    let mut rng = Rng(seed);
    let points = (0..n)
        .map(|_| [rng.unit(), rng.unit(), rng.unit() * 1e-3])
        .collect();
    let scalar: Vec<f64> = (0..n).map(|_| rng.value()).collect();
    let vector: Vec<[f64; 3]> = (0..n).map(|_| [(); 3].map(|()| rng.value())).collect();
    // Deliberately non-symmetric: component order must survive, not just the values.
    let tensor: Vec<[f64; 9]> = (0..n).map(|_| [(); 9].map(|()| rng.value())).collect();
    Snapshot {
        time,
        file: file.to_string(),
        points,
        fields: vec![
            Field::new("temperature", FieldData::Scalar(scalar)),
            Field::new("heat flux", FieldData::Vector(vector)),
            // A particle file's column may be named anything: the XML must escape it.
            Field::new(
                "a<b & \"c\" 'd'",
                FieldData::Scalar((0..n).map(|i| i as f64 * 0.5).collect()),
            ),
            Field::new("D_ij", FieldData::Tensor(tensor)),
            // Ids up to 2^53 and beyond, negative too: an integer array must stay exact.
            Field::new(
                "id",
                FieldData::Integer(
                    (0..n)
                        .map(|i| (rng.next_u64() as i64) >> (i % 11))
                        .collect(),
                ),
            ),
        ],
    }
}

fn write_snapshot(dir: &Path, s: &Snapshot, compression: Compression) {
    write_vtu_at(
        &dir.join(&s.file),
        &s.points,
        &s.fields,
        compression,
        Some(s.time),
    )
    .unwrap_or_else(|e| panic!("writing {}: {e}", s.file));
}

fn json_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Rust's `{:?}` of a finite f64 is its shortest round-trip form and valid JSON.
fn json_numbers(values: impl IntoIterator<Item = f64>) -> String {
    let items: Vec<String> = values.into_iter().map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(","))
}

fn field_json(field: &Field) -> String {
    let (kind, values) = match &field.data {
        FieldData::Scalar(v) => ("Float64", json_numbers(v.iter().copied())),
        FieldData::Vector(v) => ("Float64", json_numbers(v.iter().flatten().copied())),
        FieldData::Tensor(v) => ("Float64", json_numbers(v.iter().flatten().copied())),
        FieldData::Integer(v) => {
            let items: Vec<String> = v.iter().map(|i| i.to_string()).collect();
            ("Int64", format!("[{}]", items.join(",")))
        }
    };
    format!(
        "{}: {{\"components\": {}, \"type\": \"{kind}\", \"values\": {values}}}",
        json_string(&field.name),
        field.data.num_components()
    )
}

fn expectations_json(snapshots: &[Snapshot]) -> String {
    let mut out = String::from("{\"snapshots\": [\n");
    for (i, s) in snapshots.iter().enumerate() {
        let points: Vec<String> = s.points.iter().map(|p| json_numbers(*p)).collect();
        let fields: Vec<String> = s.fields.iter().map(field_json).collect();
        let separator = if i + 1 < snapshots.len() { "," } else { "" };
        let _ = writeln!(
            out,
            "  {{\"time\": {:?}, \"file\": {}, \"points\": [{}], \"fields\": {{{}}}}}{separator}",
            s.time,
            json_string(&s.file),
            points.join(","),
            fields.join(", ")
        );
    }
    out.push_str("]}\n");
    out
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("vtk-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `tests/read_vtk.py` on `pvd` against `snapshots`; panics with its message on
/// any mismatch.
fn check_with_vtk(pvd: &Path, snapshots: &[Snapshot]) {
    let Some(python) = common::python::ci_python("VTK and numpy") else {
        return;
    };
    let expected = pvd.with_extension("expected.json");
    fs::write(&expected, expectations_json(snapshots)).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_vtk.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(pvd)
        .arg(&expected)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python.display()));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "VTK read-back failed ({}):\n{stdout}{stderr}",
        output.status
    );
    println!("{}", stdout.trim_end());
}

/// Three snapshots of ~50 particles; the .pvd is written after two, read back as a
/// resumed run would, extended by the third and written again.
fn series_round_trip(name: &str, compression: Compression) {
    let dir = fresh_dir(name);
    let snapshots = [
        make_snapshot(1, 47, 0.0, "snap_0000.vtu"),
        make_snapshot(2, 50, 0.1 + 0.2, "snap 0001.vtu"),
        make_snapshot(3, 53, 1.0 / 3.0, "snap&0002.vtu"),
    ];
    let pvd = dir.join("series.pvd");

    let mut collection = Collection::new();
    for s in &snapshots[..2] {
        write_snapshot(&dir, s, compression);
        collection.push(s.time, s.file.clone());
    }
    collection.write(&pvd).unwrap();

    let mut resumed = Collection::read(&pvd).unwrap();
    assert_eq!(resumed, collection);
    write_snapshot(&dir, &snapshots[2], compression);
    resumed.push(snapshots[2].time, snapshots[2].file.clone());
    resumed.write(&pvd).unwrap();

    let mut names: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut expected: Vec<String> = snapshots.iter().map(|s| s.file.clone()).collect();
    expected.push("series.pvd".into());
    expected.sort();
    assert_eq!(names, expected, "no temporary files may be left behind");

    check_with_vtk(&pvd, &snapshots);
}

#[test]
fn uncompressed_series_reads_back_in_vtk() {
    series_round_trip("none", Compression::None);
}

#[test]
fn zlib_series_reads_back_in_vtk() {
    series_round_trip("zlib", Compression::Zlib);
}

/// zlib arrays are cut into 32 KiB blocks: 4096 points make the connectivity,
/// offsets and scalar arrays exactly one block and the points and vectors exactly
/// three, 5000 points need a partial last block, and a single point is the minimum.
/// The raw writer streams through a 64 KiB buffer: 8192 points fill it exactly with a
/// scalar array, and the 9-component tensor of 5000 points crosses it five times.
#[test]
fn block_boundaries_read_back_in_vtk() {
    for compression in [Compression::Zlib, Compression::None] {
        block_boundaries(compression);
    }
}

fn block_boundaries(compression: Compression) {
    let dir = fresh_dir(&format!("blocks-{compression:?}"));
    let snapshots = [
        make_snapshot(4, 4096, 0.0, "exact.vtu"),
        make_snapshot(5, 5000, 1.0, "partial.vtu"),
        make_snapshot(6, 1, 2.0, "single.vtu"),
        make_snapshot(7, 8192, 3.0, "buffer.vtu"),
    ];
    let mut collection = Collection::new();
    for s in &snapshots {
        write_snapshot(&dir, s, compression);
        collection.push(s.time, s.file.clone());
    }
    let pvd = dir.join("blocks.pvd");
    collection.write(&pvd).unwrap();
    check_with_vtk(&pvd, &snapshots);
}
