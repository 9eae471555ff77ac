//! The uncompressed `.vtu`, written here rather than by vtkio: every array in one appended
//! block of raw little-endian bytes (`<AppendedData encoding="raw">`, UInt64 headers), which
//! VTK and ParaView read (`tests/vtk.rs` reads it back with VTK's own reader). vtkio 0.7 writes arrays only inline as base64 text, which
//! took 3.6× as long and a third more bytes for 10⁶ particles (`../shared/ENGINEERING.md`;
//! BENCHMARKS.md §15 measures a run's snapshots), and held each array as values, bytes and
//! text at once. Here the arrays stream from the fields through a small buffer.

use std::io::{self, Write};

use super::vtk::{Field, FieldData};

/// Bytes converted per write: small enough to stay in cache, large enough that the writes
/// are few.
const BUFFER_BYTES: usize = 1 << 16;

/// One array of the appended block.
struct Array<'a> {
    name: &'a str,
    /// VTK's type name.
    kind: &'static str,
    components: usize,
    /// Bytes of data (without the 8-byte header).
    bytes: usize,
    values: Values<'a>,
}

/// Where an array's values come from.
enum Values<'a> {
    Floats(&'a [f64]),
    Ints(&'a [i64]),
    /// 0, 1, …, n − 1 (each point its own cell's connectivity) or 1, …, n (the offsets).
    Count {
        from: u64,
        n: usize,
    },
    /// n bytes of VTK_VERTEX (1).
    Vertices(usize),
}

/// Writes the snapshot to `out` (the caller validated the fields against the points).
pub(super) fn write(
    out: &mut dyn Write,
    points: &[[f64; 3]],
    fields: &[Field],
    time: Option<f64>,
) -> io::Result<()> {
    let n = points.len();
    let field_arrays = fields.iter().map(|f| {
        let (kind, values) = match &f.data {
            FieldData::Scalar(v) => ("Float64", Values::Floats(v)),
            FieldData::Vector(v) => ("Float64", Values::Floats(v.as_flattened())),
            FieldData::Tensor(v) => ("Float64", Values::Floats(v.as_flattened())),
            FieldData::Integer(v) => ("Int64", Values::Ints(v)),
        };
        let components = f.data.num_components();
        Array {
            name: &f.name,
            kind,
            components,
            bytes: 8 * components * n,
            values,
        }
    });
    let geometry = [
        Array {
            name: "Points",
            kind: "Float64",
            components: 3,
            bytes: 24 * n,
            values: Values::Floats(points.as_flattened()),
        },
        Array {
            name: "connectivity",
            kind: "UInt64",
            components: 1,
            bytes: 8 * n,
            values: Values::Count { from: 0, n },
        },
        Array {
            name: "offsets",
            kind: "UInt64",
            components: 1,
            bytes: 8 * n,
            values: Values::Count { from: 1, n },
        },
        Array {
            name: "types",
            kind: "UInt8",
            components: 1,
            bytes: n,
            values: Values::Vertices(n),
        },
    ];
    let arrays: Vec<Array> = field_arrays.chain(geometry).collect();
    let mut offset = 0usize;
    let mut tags = Vec::with_capacity(arrays.len());
    for a in &arrays {
        let components = if a.components > 1 {
            format!(" NumberOfComponents=\"{}\"", a.components)
        } else {
            String::new()
        };
        tags.push(format!(
            "<DataArray type=\"{}\" Name=\"{}\"{components} format=\"appended\" offset=\"{offset}\"/>",
            a.kind,
            escape(a.name)
        ));
        offset += 8 + a.bytes;
    }
    let (field_tags, geometry_tags) = tags.split_at(fields.len());
    // The first scalar, vector and tensor are the active ones, so ParaView colours by T and
    // shows the flux and K without being asked.
    let first = |kind: fn(&FieldData) -> bool| {
        fields
            .iter()
            .find(|f| kind(&f.data))
            .map(|f| escape(&f.name))
    };
    let mut active = String::new();
    for (attribute, name) in [
        ("Scalars", first(|d| matches!(d, FieldData::Scalar(_)))),
        ("Vectors", first(|d| matches!(d, FieldData::Vector(_)))),
        ("Tensors", first(|d| matches!(d, FieldData::Tensor(_)))),
    ] {
        if let Some(name) = name {
            active += &format!(" {attribute}=\"{name}\"");
        }
    }
    let mut head = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n",
    );
    if let Some(t) = time {
        // `{:?}` prints the shortest decimal that reads back as the same f64.
        head += &format!(
            "<FieldData><DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{t:?}</DataArray></FieldData>\n"
        );
    }
    head += &format!("<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n<PointData{active}>\n");
    for t in field_tags {
        head += t;
        head.push('\n');
    }
    head += &format!(
        "</PointData>\n<Points>\n{}\n</Points>\n<Cells>\n{}\n{}\n{}\n</Cells>\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_",
        geometry_tags[0], geometry_tags[1], geometry_tags[2], geometry_tags[3]
    );
    out.write_all(head.as_bytes())?;
    let mut buf = Vec::with_capacity(BUFFER_BYTES);
    for a in &arrays {
        out.write_all(&(a.bytes as u64).to_le_bytes())?;
        match a.values {
            Values::Floats(v) => stream(out, &mut buf, v.iter().map(|x| x.to_le_bytes()))?,
            Values::Ints(v) => stream(out, &mut buf, v.iter().map(|x| x.to_le_bytes()))?,
            Values::Count { from, n } => {
                stream(out, &mut buf, (from..from + n as u64).map(u64::to_le_bytes))?
            }
            Values::Vertices(n) => stream(out, &mut buf, (0..n).map(|_| [1u8]))?,
        }
    }
    out.write_all(b"\n</AppendedData>\n</VTKFile>\n")
}

/// Writes the values' bytes, a buffer at a time.
fn stream<const B: usize>(
    out: &mut dyn Write,
    buf: &mut Vec<u8>,
    values: impl Iterator<Item = [u8; B]>,
) -> io::Result<()> {
    buf.clear();
    for bytes in values {
        buf.extend_from_slice(&bytes);
        if buf.len() >= BUFFER_BYTES {
            out.write_all(buf)?;
            buf.clear();
        }
    }
    out.write_all(buf)
}

/// `s` as an XML attribute value: a particle file's column may be named anything.
fn escape(s: &str) -> String {
    let mut e = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => e += "&amp;",
            '<' => e += "&lt;",
            '>' => e += "&gt;",
            '"' => e += "&quot;",
            '\'' => e += "&apos;",
            c => e.push(c),
        }
    }
    e
}
