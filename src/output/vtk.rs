//! Particle snapshots as VTK XML UnstructuredGrid files (`.vtu`).
//!
//! Each particle is a point and a `VTK_VERTEX` cell of its own: ParaView shows a
//! point set without cells in no representation but "Points", and filters such as
//! "Glyph" or "Delaunay" expect cells. Every field is point data, stored as Float64
//! so that values read back are bit-identical to the simulation's (integer fields, such
//! as particle ids, as Int64). The snapshot's time goes in the dataset's field data as
//! `TimeValue`, the array VTK's readers take as the time of a file opened on its own.
//!
//! Uncompressed snapshots put every array raw in one appended block (`super::vtu_raw`, no
//! base64). Compressed ones are produced by `vtkio` 0.7 with arrays inline, base64-encoded
//! binary (`format="binary"`, UInt64 headers, little endian), zlib-compressed block by
//! block (`compressor="vtkZLibDataCompressor"`), which VTK and ParaView read. (vtkio 0.6
//! wrote compressed headers that VTK rejects; hence the pinned 0.7.)

use std::io::{self, Write};
use std::path::Path;

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};
use vtkio::xml::Compressor;

use super::write_atomically;

/// zlib level used for [`Compression::Zlib`]. Level 1 because floating-point particle
/// data compresses little better at higher levels, while writing gets several times
/// slower (about 8.5 s for 10⁶ particles at level 1 already).
const ZLIB_LEVEL: u32 = 1;

/// Values of one per-particle field, one entry per point.
#[derive(Clone, Debug, PartialEq)]
pub enum FieldData {
    /// One value per particle (e.g. temperature, density).
    Scalar(Vec<f64>),
    /// One 3-vector per particle, components x, y, z (e.g. a heat flux).
    Vector(Vec<[f64; 3]>),
    /// One 3×3 tensor per particle in row-major order `xx, xy, xz, yx, …, zz`
    /// (VTK's order, e.g. the conductivity tensor).
    Tensor(Vec<[f64; 9]>),
    /// One integer per particle (e.g. its id), written as Int64.
    Integer(Vec<i64>),
}

impl FieldData {
    /// Number of entries (particles), not of components.
    pub fn len(&self) -> usize {
        match self {
            FieldData::Scalar(v) => v.len(),
            FieldData::Vector(v) => v.len(),
            FieldData::Tensor(v) => v.len(),
            FieldData::Integer(v) => v.len(),
        }
    }

    /// Whether the field has no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of components per entry as written to VTK: 1, 3 or 9.
    pub fn num_components(&self) -> usize {
        match self {
            FieldData::Scalar(_) | FieldData::Integer(_) => 1,
            FieldData::Vector(_) => 3,
            FieldData::Tensor(_) => 9,
        }
    }
}

/// A named point-data field of a snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Array name shown in ParaView; must be non-empty and unique within a snapshot.
    pub name: String,
    /// The values, one entry per point.
    pub data: FieldData,
}

impl Field {
    /// A field named `name` with values `data`.
    pub fn new(name: impl Into<String>, data: FieldData) -> Self {
        Field {
            name: name.into(),
            data,
        }
    }
}

/// How the binary arrays of a `.vtu` file are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// Raw bytes appended after the XML (`super::vtu_raw`): fastest to write (about 0.46 s
    /// and 153 MB for 10⁶ particles and the fields of `../shared/ENGINEERING.md`'s test,
    /// against 1.65 s and 204 MB as vtkio's base64).
    #[default]
    None,
    /// zlib (level 1) then base64, by vtkio: 3–5× smaller than raw and 12–18× slower to
    /// write (BENCHMARKS.md §15).
    Zlib,
}

/// Writes one snapshot as a VTK XML UnstructuredGrid file at `path` (normally `*.vtu`).
///
/// `points` are the particle positions (use `z = 0` in 2D); each becomes a
/// `VTK_VERTEX` cell. Every field becomes point data with 1, 3 or 9 components.
/// The file is written atomically (see [`write_atomically`]).
///
/// # Errors
/// `InvalidInput`, before anything is written, if a field's length differs from the
/// number of points (the message names the field), if a field name is empty or
/// repeated, or if there are no points. Otherwise any file-system error, e.g. for a directory that does not
/// exist or cannot be written; no partial file is left behind.
pub fn write_vtu(
    path: &Path,
    points: &[[f64; 3]],
    fields: &[Field],
    compression: Compression,
) -> io::Result<()> {
    write_vtu_at(path, points, fields, compression, None)
}

/// As [`write_vtu`], with the snapshot's simulated `time` (if given) written as the
/// dataset's `TimeValue` field data, so a `.vtu` opened alone in ParaView has its time.
///
/// # Errors
/// As [`write_vtu`]; also `InvalidInput` for a time that is not finite.
pub fn write_vtu_at(
    path: &Path,
    points: &[[f64; 3]],
    fields: &[Field],
    compression: Compression,
    time: Option<f64>,
) -> io::Result<()> {
    validate(points.len(), fields)?;
    if let Some(t) = time.filter(|t| !t.is_finite()) {
        return Err(invalid_input(format!("snapshot time {t} is not finite")));
    }
    if compression == Compression::None {
        return write_atomically(path, |out| super::vtu_raw::write(out, points, fields, time));
    }
    let xml = build_model(points, fields)
        .try_into_xml_format(Compressor::ZLib, ZLIB_LEVEL)
        .map_err(vtkio_error)?;
    write_atomically(path, |out| {
        let mut sink = Sink::new(out, time.map(time_value_xml));
        let result = xml.write(&mut sink);
        sink.finish(result)
    })
}

fn validate(num_points: usize, fields: &[Field]) -> io::Result<()> {
    if num_points == 0 {
        // vtkio omits `NumberOfPoints` for an empty piece, and VTK then refuses the
        // whole file: better a clear error here than a series ParaView cannot open.
        return Err(invalid_input(
            "a snapshot needs at least one point (VTK cannot read the empty file vtkio writes)"
                .to_string(),
        ));
    }
    for (i, field) in fields.iter().enumerate() {
        if field.name.is_empty() {
            return Err(invalid_input(format!("field #{i} has an empty name")));
        }
        if fields[..i].iter().any(|f| f.name == field.name) {
            return Err(invalid_input(format!(
                "field name `{}` is used twice",
                field.name
            )));
        }
        if field.data.len() != num_points {
            return Err(invalid_input(format!(
                "field `{}` has {} entries but there are {} points",
                field.name,
                field.data.len(),
                num_points
            )));
        }
    }
    Ok(())
}

fn invalid_input(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

fn vtkio_error(err: impl std::fmt::Display) -> io::Error {
    io::Error::other(format!("vtkio could not encode the snapshot: {err}"))
}

fn build_model(points: &[[f64; 3]], fields: &[Field]) -> Vtk {
    let n = points.len() as u64;
    let cells = Cells {
        // Cell i is the single point i; XML offsets mark the end of each cell.
        cell_verts: VertexNumbers::XML {
            connectivity: (0..n).collect(),
            offsets: (1..=n).collect(),
        },
        types: vec![CellType::Vertex; points.len()],
    };
    let coordinates: Vec<f64> = points.iter().flatten().copied().collect();
    let piece = UnstructuredGridPiece {
        points: coordinates.into(),
        cells,
        data: Attributes {
            point: fields.iter().map(attribute).collect(),
            cell: Vec::new(),
        },
    };
    Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        // Fixed, so files are identical whatever machine wrote them.
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    }
}

/// Scalars, vectors and tensors are tagged as such, so ParaView picks the first of
/// each kind as the active array (e.g. for colouring) without user action.
fn attribute(field: &Field) -> Attribute {
    let name = field.name.as_str();
    match &field.data {
        FieldData::Scalar(v) => Attribute::scalars(name, 1).with_data(v.clone()),
        FieldData::Vector(v) => Attribute::vectors(name).with_data(flat(v)),
        FieldData::Tensor(v) => Attribute::tensors(name).with_data(flat(v)),
        FieldData::Integer(v) => Attribute::generic(name, 1).with_data(v.clone()),
    }
}

/// vtkio writes no dataset-level field data, so the sink puts this element right after the
/// dataset's opening tag (where the VTK XML format has it). `{:?}` prints the shortest
/// decimal that reads back as the same f64.
fn time_value_xml(time: f64) -> Vec<u8> {
    format!(
        "<FieldData><DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{time:?}</DataArray></FieldData>"
    )
    .into_bytes()
}

/// The tag after which [`time_value_xml`] goes.
const DATASET_TAG: &[u8] = b"<UnstructuredGrid>";

fn flat<const N: usize>(values: &[[f64; N]]) -> Vec<f64> {
    values.iter().flatten().copied().collect()
}

/// Writer handed to vtkio. vtkio's serializer calls `write` (not `write_all`) and
/// ignores short writes, and it turns io errors into an opaque formatting error. The
/// sink always writes everything and keeps the first io error, so the caller gets
/// e.g. `StorageFull` instead of "fmt error", and a short write cannot truncate data.
///
/// With field data to insert, the sink holds back the first bytes until the dataset's
/// opening tag has gone past (a few hundred bytes), then writes through.
struct Sink<'a> {
    inner: &'a mut dyn Write,
    error: Option<io::Error>,
    /// (bytes held back, the element to insert after [`DATASET_TAG`]) until it is inserted.
    insert: Option<(Vec<u8>, Vec<u8>)>,
}

impl<'a> Sink<'a> {
    fn new(inner: &'a mut dyn Write, insert: Option<Vec<u8>>) -> Self {
        Sink {
            inner,
            error: None,
            insert: insert.map(|x| (Vec::new(), x)),
        }
    }

    /// Passes `buf` on, inserting the pending element once the tag is in the held bytes.
    fn pass(&mut self, buf: &[u8]) -> io::Result<()> {
        let Some((held, element)) = &mut self.insert else {
            return self.inner.write_all(buf);
        };
        held.extend_from_slice(buf);
        let Some(at) = held
            .windows(DATASET_TAG.len())
            .position(|w| w == DATASET_TAG)
        else {
            return Ok(());
        };
        let split = at + DATASET_TAG.len();
        let (held, element) = (std::mem::take(held), std::mem::take(element));
        self.insert = None;
        self.inner.write_all(&held[..split])?;
        self.inner.write_all(&element)?;
        self.inner.write_all(&held[split..])
    }

    fn record(&mut self, err: io::Error) -> io::Error {
        let copy = io::Error::new(err.kind(), err.to_string());
        self.error.get_or_insert(err);
        copy
    }

    /// The first io error if there was one (even if vtkio reported success, as its
    /// final buffer flush on drop discards errors), else vtkio's own result.
    fn finish<E: std::fmt::Display>(self, result: Result<(), E>) -> io::Result<()> {
        if self.error.is_none() && result.is_ok() && self.insert.is_some() {
            return Err(io::Error::other(
                "vtkio wrote no <UnstructuredGrid> tag to put the snapshot time after",
            ));
        }
        match self.error {
            Some(err) => Err(err),
            None => result.map_err(vtkio_error),
        }
    }
}

impl Write for Sink<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.error.is_some() {
            return Err(io::Error::other("an earlier write failed"));
        }
        match self.pass(buf) {
            Ok(()) => Ok(buf.len()),
            Err(err) => Err(self.record(err)),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match self.inner.flush() {
            Ok(()) => Ok(()),
            Err(err) => Err(self.record(err)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    use crate::output::scratch::{dir as scratch_dir, entries as dir_entries};

    fn sample(n: usize) -> (Vec<[f64; 3]>, Vec<Field>) {
        let points: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, 0.5, -1.0 / 3.0]).collect();
        let fields = vec![
            Field::new("T", FieldData::Scalar((0..n).map(|i| i as f64).collect())),
            Field::new("q", FieldData::Vector(vec![[1.0, 2.0, 3.0]; n])),
            Field::new("D", FieldData::Tensor(vec![[0.25; 9]; n])),
        ];
        (points, fields)
    }

    #[test]
    fn writes_both_compressions_and_no_temporary() {
        let dir = scratch_dir("ok");
        let (points, fields) = sample(5);
        for (name, compression) in [("a.vtu", Compression::None), ("b.vtu", Compression::Zlib)] {
            write_vtu(&dir.join(name), &points, &fields, compression).unwrap();
            // The uncompressed file's arrays are raw bytes after the XML.
            let text = String::from_utf8_lossy(&fs::read(dir.join(name)).unwrap()).into_owned();
            assert!(text.contains(r#"type="UnstructuredGrid""#), "{text}");
            let raw = text.contains(r#"<AppendedData encoding="raw">"#);
            assert_eq!(raw, compression == Compression::None);
            assert!(text.contains(r#"NumberOfPoints="5""#), "{text}");
            assert!(text.contains(r#"NumberOfComponents="9""#), "{text}");
            assert!(text.contains(r#"type="Float64""#), "{text}");
            let zlib = text.contains("vtkZLibDataCompressor");
            assert_eq!(zlib, compression == Compression::Zlib);
        }
        assert_eq!(dir_entries(&dir), ["a.vtu", "b.vtu"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn length_mismatch_is_invalid_input_naming_the_field() {
        let dir = scratch_dir("mismatch");
        let (points, mut fields) = sample(4);
        fields[1] = Field::new("flux", FieldData::Vector(vec![[0.0; 3]; 3]));
        let path = dir.join("x.vtu");
        let err = write_vtu(&path, &points, &fields, Compression::None).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("`flux`"), "{err}");
        assert!(dir_entries(&dir).is_empty(), "nothing may be written");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn empty_or_repeated_names_are_invalid_input() {
        let (points, mut fields) = sample(2);
        fields[2].name = "T".into();
        let path = Path::new("/nonexistent/never-written.vtu");
        let err = write_vtu(path, &points, &fields, Compression::None).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("`T`"), "{err}");
        fields[2].name.clear();
        let err = write_vtu(path, &points, &fields, Compression::None).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn no_points_is_invalid_input() {
        let path = Path::new("/nonexistent/never-written.vtu");
        let fields = [Field::new("T", FieldData::Scalar(Vec::new()))];
        let err = write_vtu(path, &[], &fields, Compression::Zlib).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn unwritable_directory_is_an_error_not_a_panic() {
        let dir = scratch_dir("unwritable");
        let file = dir.join("regular-file");
        fs::write(&file, "x").unwrap();
        let (points, fields) = sample(3);
        for compression in [Compression::None, Compression::Zlib] {
            let path = file.join("snap.vtu");
            assert!(write_vtu(&path, &points, &fields, compression).is_err());
        }
        assert_eq!(dir_entries(&dir), ["regular-file"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn failed_write_leaves_old_file_and_no_temporary() {
        let dir = scratch_dir("fail");
        let path = dir.join("snap.vtu");
        let (points, fields) = sample(3);
        write_vtu(&path, &points, &fields, Compression::None).unwrap();
        let before = fs::read(&path).unwrap();
        // A directory in the way of the temporary makes opening it fail.
        fs::create_dir(dir.join(".snap.vtu.tmp")).unwrap();
        assert!(write_vtu(&path, &points, &fields, Compression::Zlib).is_err());
        assert_eq!(fs::read(&path).unwrap(), before);
        fs::remove_dir(dir.join(".snap.vtu.tmp")).unwrap();
        assert_eq!(dir_entries(&dir), ["snap.vtu"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sink_reports_the_underlying_io_error() {
        struct Full;
        impl Write for Full {
            fn write(&mut self, _: &[u8]) -> io::Result<usize> {
                Err(io::Error::new(io::ErrorKind::StorageFull, "disk full"))
            }
            fn flush(&mut self) -> io::Result<()> {
                Ok(())
            }
        }
        let (points, fields) = sample(3);
        let xml = build_model(&points, &fields)
            .try_into_xml_format(Compressor::None, 0)
            .unwrap();
        let mut full = Full;
        let mut sink = Sink::new(&mut full, None);
        let result = xml.write(&mut sink);
        let err = sink.finish(result).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::StorageFull);
    }
}
