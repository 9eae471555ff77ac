//! ParaView collection files (`.pvd`): the list of snapshot files of a run with their
//! simulation times, so ParaView opens the whole series as one time-dependent data set.
//!
//! The format written is
//! ```text
//! <?xml version="1.0"?>
//! <VTKFile type="Collection" version="0.1">
//!   <Collection>
//!     <DataSet timestep="1.5e-3" group="" part="0" file="snap_000001.vtu"/>
//!   </Collection>
//! </VTKFile>
//! ```
//! File names are relative to the directory of the `.pvd` file. [`Collection::read`]
//! parses this format back, so a resumed run can append to the series of the run it
//! continues instead of losing the earlier snapshots.

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use super::write_atomically;

/// The snapshots of a run: `(time, file name relative to the .pvd)`, in the order
/// they were added.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Collection {
    entries: Vec<(f64, String)>,
}

impl Collection {
    /// An empty collection.
    pub fn new() -> Self {
        Collection::default()
    }

    /// Adds the snapshot `file` (relative to the `.pvd`'s directory) at simulation `time`.
    pub fn push(&mut self, time: f64, file: impl Into<String>) {
        self.entries.push((time, file.into()));
    }

    /// The snapshots as `(time, file)` pairs, in insertion order.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Drops the snapshots later than `time`. A run resumed from a checkpoint at
    /// `time` calls this first, so snapshots written after the checkpoint by the
    /// interrupted run do not appear twice (or out of order) in the series.
    pub fn truncate_after(&mut self, time: f64) {
        self.entries.retain(|(t, _)| *t <= time);
    }

    /// Writes the collection to `path` atomically (see [`write_atomically`]).
    ///
    /// Times are written in Rust's shortest round-trip form, so [`Collection::read`]
    /// gives back exactly the same `f64`s.
    ///
    /// # Errors
    /// `InvalidInput` for a non-finite time (ParaView cannot order it); otherwise any
    /// file-system error. No partial file is left behind.
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let text = self.to_xml()?;
        write_atomically(path, |out| out.write_all(text.as_bytes()))
    }

    fn to_xml(&self) -> io::Result<String> {
        let mut text = String::from(concat!(
            "<?xml version=\"1.0\"?>\n",
            "<VTKFile type=\"Collection\" version=\"0.1\">\n",
            "  <Collection>\n"
        ));
        for (time, file) in &self.entries {
            if !time.is_finite() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("snapshot {file:?} has a non-finite time {time}"),
                ));
            }
            // Writing to a String cannot fail.
            let _ = writeln!(
                text,
                "    <DataSet timestep=\"{time:e}\" group=\"\" part=\"0\" file=\"{}\"/>",
                super::xml_escape(file)
            );
        }
        text.push_str("  </Collection>\n</VTKFile>\n");
        Ok(text)
    }

    /// Reads a `.pvd` file as written by [`Collection::write`].
    ///
    /// This is a small parser for that format, not a general XML parser; it accepts
    /// any attribute order and quoting, extra attributes, whitespace and comments, so
    /// a file re-saved by another tool still reads.
    ///
    /// # Errors
    /// Any error opening or reading the file; `InvalidData` if it is not a VTK
    /// collection or a `DataSet` lacks a finite `timestep` or a `file`.
    pub fn read(path: &Path) -> io::Result<Collection> {
        let text = std::fs::read_to_string(path)?;
        parse(&text).map_err(|msg| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: {msg}", path.display()),
            )
        })
    }
}

fn parse(text: &str) -> Result<Collection, String> {
    let text = strip_comments(text)?;
    let mut collection = Collection::new();
    let mut seen_root = false;
    let mut rest = text.as_str();
    while let Some(start) = rest.find('<') {
        rest = &rest[start + 1..];
        let name_len = rest
            .find(|c: char| c.is_whitespace() || c == '/' || c == '>')
            .unwrap_or(rest.len());
        let (name, after) = rest.split_at(name_len);
        match name {
            "VTKFile" => {
                let (attrs, tail) = attributes(after)?;
                if lookup(&attrs, "type") != Some("Collection") {
                    return Err("not a VTK collection (VTKFile type is not \"Collection\")".into());
                }
                seen_root = true;
                rest = tail;
            }
            "DataSet" => {
                let (attrs, tail) = attributes(after)?;
                collection.entries.push(data_set(&attrs)?);
                rest = tail;
            }
            _ => rest = after,
        }
    }
    if !seen_root {
        return Err("no <VTKFile type=\"Collection\"> element".into());
    }
    Ok(collection)
}

fn data_set(attrs: &[(String, String)]) -> Result<(f64, String), String> {
    let time_text = lookup(attrs, "timestep").ok_or("a DataSet has no timestep")?;
    let time: f64 = time_text
        .trim()
        .parse()
        .map_err(|_| format!("timestep {time_text:?} is not a number"))?;
    if !time.is_finite() {
        return Err(format!("timestep {time_text:?} is not finite"));
    }
    let file = lookup(attrs, "file").ok_or("a DataSet has no file")?;
    Ok((time, file.to_string()))
}

fn lookup<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// `(name, unescaped value)` pairs of one tag.
type Attrs = Vec<(String, String)>;

/// Parses `name="value"` pairs up to the end of the tag; returns them and the text
/// after the tag.
fn attributes(mut s: &str) -> Result<(Attrs, &str), String> {
    let mut attrs = Vec::new();
    loop {
        s = s.trim_start();
        if let Some(tail) = s.strip_prefix("/>").or_else(|| s.strip_prefix('>')) {
            return Ok((attrs, tail));
        }
        let eq = s.find('=').ok_or("unterminated tag")?;
        let key = s[..eq].trim();
        if key.is_empty() || key.contains(['<', '>', '/']) {
            return Err(format!("malformed attribute near {:?}", truncated(s)));
        }
        let value_part = s[eq + 1..].trim_start();
        let quote = value_part
            .chars()
            .next()
            .filter(|c| *c == '"' || *c == '\'')
            .ok_or_else(|| format!("unquoted value of attribute {key:?}"))?;
        let body = &value_part[1..];
        let end = body
            .find(quote)
            .ok_or_else(|| format!("unterminated value of attribute {key:?}"))?;
        attrs.push((key.to_string(), unescape(&body[..end])?));
        s = &body[end + 1..];
    }
}

fn truncated(s: &str) -> String {
    s.chars().take(30).collect()
}

fn strip_comments(text: &str) -> Result<String, String> {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("<!--") {
        out.push_str(&rest[..start]);
        let end = rest[start..].find("-->").ok_or("unterminated comment")?;
        rest = &rest[start + end + 3..];
    }
    out.push_str(rest);
    Ok(out)
}

fn unescape(s: &str) -> Result<String, String> {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(amp) = rest.find('&') {
        out.push_str(&rest[..amp]);
        let semi = rest[amp..]
            .find(';')
            .ok_or_else(|| format!("unterminated entity in {s:?}"))?;
        let entity = &rest[amp + 1..amp + semi];
        out.push(entity_char(entity).ok_or_else(|| format!("unknown entity &{entity}; in {s:?}"))?);
        rest = &rest[amp + semi + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

fn entity_char(entity: &str) -> Option<char> {
    let code = match entity {
        "amp" => return Some('&'),
        "lt" => return Some('<'),
        "gt" => return Some('>'),
        "quot" => return Some('"'),
        "apos" => return Some('\''),
        _ => {
            if let Some(hex) = entity
                .strip_prefix("#x")
                .or_else(|| entity.strip_prefix("#X"))
            {
                u32::from_str_radix(hex, 16).ok()?
            } else {
                entity.strip_prefix('#')?.parse().ok()?
            }
        }
    };
    char::from_u32(code)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::path::PathBuf;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sphdiff-pvd-{}-{}", std::process::id(), name));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn awkward() -> Collection {
        let mut c = Collection::new();
        c.push(0.0, "snap_0.vtu");
        c.push(0.1 + 0.2, "a b/snap 1.vtu");
        c.push(1.0 / 3.0, "x&y<z>\"'.vtu");
        c.push(1e-300, "tiny.vtu");
        c.push(6.02e23, "big.vtu");
        c.push(-2.5, "negative.vtu");
        c
    }

    #[test]
    fn round_trip_is_exact_and_leaves_no_temporary() {
        let dir = scratch_dir("roundtrip");
        let path = dir.join("run.pvd");
        let c = awkward();
        c.write(&path).unwrap();
        let back = Collection::read(&path).unwrap();
        assert_eq!(back.entries().len(), c.entries().len());
        for ((t0, f0), (t1, f1)) in c.entries().iter().zip(back.entries()) {
            assert_eq!(t0.to_bits(), t1.to_bits(), "time {t0} read back as {t1}");
            assert_eq!(f0, f1);
        }
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["run.pvd"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn written_format_is_the_documented_one() {
        let mut c = Collection::new();
        c.push(0.5, "s.vtu");
        let xml = c.to_xml().unwrap();
        assert!(xml.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\""));
        assert!(
            xml.contains(r#"<DataSet timestep="5e-1" group="" part="0" file="s.vtu"/>"#),
            "{xml}"
        );
    }

    #[test]
    fn resume_appends_to_what_was_read() {
        let dir = scratch_dir("resume");
        let path = dir.join("run.pvd");
        let mut c = Collection::new();
        c.push(0.0, "s0.vtu");
        c.push(1.0, "s1.vtu");
        c.push(2.0, "s2.vtu");
        c.write(&path).unwrap();
        let mut resumed = Collection::read(&path).unwrap();
        resumed.truncate_after(1.0);
        resumed.push(1.5, "s1b.vtu");
        resumed.write(&path).unwrap();
        let back = Collection::read(&path).unwrap();
        let files: Vec<&str> = back.entries().iter().map(|(_, f)| f.as_str()).collect();
        assert_eq!(files, ["s0.vtu", "s1.vtu", "s1b.vtu"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_files_written_by_other_tools() {
        let text = "<?xml version='1.0'?>\n<!-- <DataSet timestep=\"9\" file=\"no\"/> -->\n\
            <VTKFile byte_order=\"LittleEndian\" version=\"0.1\" type=\"Collection\">\n\
            <Collection>\n<DataSet part='0' file='a.vtu' timestep=' 1.25 ' group=''/>\n\
            <DataSet\n  timestep=\"2\"\n  file=\"b&#x26;c&#38;.vtu\"\n/>\n\
            </Collection></VTKFile>";
        let c = parse(text).unwrap();
        let expected = [(1.25, "a.vtu".to_string()), (2.0, "b&c&.vtu".to_string())];
        assert_eq!(c.entries(), expected);
    }

    #[test]
    fn malformed_files_are_invalid_data() {
        let dir = scratch_dir("malformed");
        let cases = [
            "<VTKFile type=\"UnstructuredGrid\"></VTKFile>",
            "<VTKFile type=\"Collection\"><Collection><DataSet file=\"a\"/>",
            "<VTKFile type=\"Collection\"><DataSet timestep=\"x\" file=\"a\"/>",
            "<VTKFile type=\"Collection\"><DataSet timestep=\"NaN\" file=\"a\"/>",
            "<VTKFile type=\"Collection\"><DataSet timestep=\"1\"/>",
            "<VTKFile type=\"Collection\"><DataSet timestep=\"1\" file=\"a",
            "<VTKFile type=\"Collection\"><DataSet timestep=\"1\" file=\"&bogus;\"/>",
            "",
        ];
        for (i, text) in cases.iter().enumerate() {
            let path = dir.join(format!("{i}.pvd"));
            fs::write(&path, text).unwrap();
            let err = Collection::read(&path).unwrap_err();
            assert_eq!(err.kind(), io::ErrorKind::InvalidData, "case {i}: {err}");
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn non_finite_time_is_rejected_before_writing() {
        let dir = scratch_dir("nonfinite");
        let mut c = Collection::new();
        c.push(f64::NAN, "a.vtu");
        let err = c.write(&dir.join("run.pvd")).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 0);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_file_and_unwritable_directory_are_errors() {
        let dir = scratch_dir("errors");
        let err = Collection::read(&dir.join("absent.pvd")).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        fs::write(dir.join("file"), "x").unwrap();
        assert!(awkward().write(&dir.join("file").join("run.pvd")).is_err());
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["file"]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
