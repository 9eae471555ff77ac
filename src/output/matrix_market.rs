//! Matrix Market files (`.mtx`, NIST's exchange format that SciPy's `mmread`, PETSc, MATLAB
//! and Julia read): a sparse matrix as `coordinate real general`, a vector as
//! `array real general` (a vector or the positions: dense). Indices are 1-based; values are written in Rust's
//! shortest round-trip form, so a reader gets the same f64 bit for bit. Written atomically.

use super::write_atomically;
use crate::assemble::Csc;
use std::io::{self, Write};
use std::path::Path;

/// Writes `a` to `path` in coordinate form, column by column; `comment` lines (each written
/// after `%`) say what the matrix is.
pub fn write_sparse(path: &Path, a: &Csc, comment: &[&str]) -> io::Result<()> {
    write_atomically(path, |w| {
        let mut w = io::BufWriter::new(w);
        writeln!(w, "%%MatrixMarket matrix coordinate real general")?;
        for c in comment {
            writeln!(w, "% {c}")?;
        }
        writeln!(w, "{} {} {}", a.nrows(), a.ncols(), a.nnz())?;
        for j in 0..a.ncols() {
            let (rows, values) = a.column(j);
            for (i, v) in rows.iter().zip(values) {
                writeln!(w, "{} {} {v:e}", i + 1, j + 1)?;
            }
        }
        w.flush()
    })
}

/// Writes `v` to `path` as an n × 1 dense array.
pub fn write_vector(path: &Path, v: &[f64], comment: &[&str]) -> io::Result<()> {
    write_dense(path, v.len(), 1, |i, _| v[i], comment)
}

/// Writes the `rows` × `cols` matrix whose entry (i, j) is `at(i, j)` to `path` as a dense
/// array (column by column, as the format orders it): a reader gets a dense matrix, zeros
/// included, where coordinate form would give it a sparse one.
pub fn write_dense(
    path: &Path,
    rows: usize,
    cols: usize,
    at: impl Fn(usize, usize) -> f64,
    comment: &[&str],
) -> io::Result<()> {
    write_atomically(path, |w| {
        let mut w = io::BufWriter::new(w);
        writeln!(w, "%%MatrixMarket matrix array real general")?;
        for c in comment {
            writeln!(w, "% {c}")?;
        }
        writeln!(w, "{rows} {cols}")?;
        for j in 0..cols {
            for i in 0..rows {
                writeln!(w, "{:e}", at(i, j))?;
            }
        }
        w.flush()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::scratch;

    #[test]
    fn writes_one_based_coordinates_column_by_column_and_round_trip_values() {
        let dir = scratch::dir("mtx");
        let a =
            Csc::from_triplets(2, 3, &[(0, 0, 1.5), (1, 2, -1.0 / 3.0), (0, 2, 2e-300)]).unwrap();
        write_sparse(&dir.join("a.mtx"), &a, &["test"]).unwrap();
        let text = std::fs::read_to_string(dir.join("a.mtx")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "%%MatrixMarket matrix coordinate real general");
        assert_eq!(lines[1], "% test");
        assert_eq!(lines[2], "2 3 3");
        assert_eq!(lines[3], "1 1 1.5e0");
        // Column 3 holds rows 1 and 2, in row order.
        assert_eq!(lines[4], "1 3 2e-300");
        let v: f64 = lines[5].split(' ').nth(2).unwrap().parse().unwrap();
        assert_eq!(lines[5].split(' ').take(2).collect::<Vec<_>>(), ["2", "3"]);
        assert_eq!(
            v,
            -1.0 / 3.0,
            "shortest round-trip form reads back bit for bit"
        );
        write_vector(&dir.join("v.mtx"), &[0.1, -2.0], &[]).unwrap();
        let text = std::fs::read_to_string(dir.join("v.mtx")).unwrap();
        assert_eq!(
            text,
            "%%MatrixMarket matrix array real general\n2 1\n1e-1\n-2e0\n"
        );
        // Column-major, zeros written: (0, 0) = 1, (1, 0) = 0, (0, 1) = 2, (1, 1) = 3.
        write_dense(
            &dir.join("d.mtx"),
            2,
            2,
            |i, j| [[1.0, 2.0], [0.0, 3.0]][i][j],
            &[],
        )
        .unwrap();
        let text = std::fs::read_to_string(dir.join("d.mtx")).unwrap();
        assert_eq!(
            text,
            "%%MatrixMarket matrix array real general\n2 2\n1e0\n0e0\n2e0\n3e0\n"
        );
    }
}
