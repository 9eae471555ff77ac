//! Simulation output for visualisation: particle snapshots as VTK XML `.vtu` files
//! ([`vtk`]) and a ParaView `.pvd` collection that ties the snapshots to simulation
//! times ([`pvd`]).
//!
//! Every file is written atomically ([`write_atomically`]): a run killed mid-write
//! leaves either the previous version of a file or the new one, never a truncated
//! file that would make ParaView fail on the whole series.

pub mod matrix_market;
pub mod pvd;
pub mod vtk;
mod vtu_raw;

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `path` atomically: `write` fills a temporary file `.NAME.tmp` in the same
/// directory, which is flushed, fsynced and then renamed over `path`.
///
/// The temporary lives in the same directory because `rename` is only atomic within
/// one file system. On any error (from `write` or from the file system) the temporary
/// is removed, `path` keeps its previous content (if any) and the error is returned.
/// A stale temporary from a crashed run is simply overwritten.
///
/// # Errors
/// `InvalidInput` if `path` has no file name; otherwise whatever the file system or
/// `write` reports (e.g. `NotFound` or `NotADirectory` for a missing parent directory).
pub fn write_atomically<F>(path: &Path, write: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let tmp = temporary_path(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&tmp)?;
    match fill_and_sync(file, write).and_then(|()| fs::rename(&tmp, path)) {
        Ok(()) => {
            sync_parent_dir(path);
            Ok(())
        }
        Err(err) => {
            // Best effort: the original error is the one worth reporting.
            let _ = fs::remove_file(&tmp);
            Err(err)
        }
    }
}

/// `.NAME.tmp` beside `path`: hidden, so a half-written snapshot never shows up in a
/// file browser or a `*.vtu` glob.
fn temporary_path(path: &Path) -> io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("output path {} has no file name", path.display()),
        )
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(".tmp");
    Ok(path.with_file_name(tmp_name))
}

fn fill_and_sync<F>(file: File, write: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let mut out = BufWriter::new(file);
    write(&mut out)?;
    // `into_inner` flushes and reports a failed flush; dropping a BufWriter would
    // swallow that error (e.g. a full disk on the last buffer).
    let file = out.into_inner().map_err(io::IntoInnerError::into_error)?;
    // Data must be on disk before the rename makes it visible under the final name,
    // otherwise a power loss can leave a renamed but empty file.
    file.sync_all()
}

/// Makes the rename itself durable. Best effort: some file systems refuse to fsync a
/// directory, and the file content is already safe at this point.
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if let Ok(dir) = File::open(parent) {
            let _ = dir.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

/// Text safe in an XML attribute or element (the `.pvd`'s file names, the JUnit report's
/// messages); characters XML 1.0 cannot hold at all (control characters other than tab,
/// newline, carriage return) become U+FFFD, and a newline in an attribute is kept as `&#10;`.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\t' | '\r' => out.push(c),
            c if (c as u32) < 0x20 => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// Scratch directories for the output modules' unit tests.
#[cfg(test)]
pub(crate) mod scratch {
    use std::fs;
    use std::path::{Path, PathBuf};

    /// A fresh, empty directory named by the test and the process.
    pub(crate) fn dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("sphdiff-output-{}-{}", std::process::id(), name));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The sorted names in `dir`.
    pub(crate) fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

#[cfg(test)]
mod tests {
    use super::scratch::{dir as scratch_dir, entries};
    use super::*;

    #[test]
    fn success_replaces_file_and_leaves_no_temporary() {
        let dir = scratch_dir("atomic-ok");
        let path = dir.join("a.txt");
        fs::write(&path, "old").unwrap();
        write_atomically(&path, |w| w.write_all(b"new")).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(entries(&dir), ["a.txt"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn failure_keeps_old_content_and_leaves_no_temporary() {
        let dir = scratch_dir("atomic-fail");
        let path = dir.join("a.txt");
        fs::write(&path, "old").unwrap();
        let err = write_atomically(&path, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("simulated failure"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "simulated failure");
        assert_eq!(fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(entries(&dir), ["a.txt"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_temporary_is_overwritten() {
        let dir = scratch_dir("atomic-stale");
        let path = dir.join("a.txt");
        fs::write(dir.join(".a.txt.tmp"), "left over by a crash, longer").unwrap();
        write_atomically(&path, |w| w.write_all(b"new")).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(entries(&dir), ["a.txt"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rename_onto_directory_fails_cleanly() {
        let dir = scratch_dir("atomic-dir");
        let path = dir.join("taken");
        fs::create_dir(&path).unwrap();
        fs::write(path.join("keep"), "x").unwrap();
        assert!(write_atomically(&path, |w| w.write_all(b"new")).is_err());
        assert_eq!(entries(&dir), ["taken"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn path_without_file_name_is_invalid_input() {
        let err = write_atomically(Path::new("/"), |_| Ok(())).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }
}
