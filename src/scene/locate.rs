//! Where in a scene file a key is: the line an error points at, and the `section.key` a
//! TOML parse error names.

use super::SceneError;

/// Finds the 1-based line of `key` inside `[section]` (top level when `section` is empty).
pub fn line_of(source: &str, section: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in source.lines().enumerate() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix('[') {
            // `[section]   # comment` is valid TOML: the name ends at the first `]`.
            current = rest.split(']').next().unwrap_or("").trim().to_string();
            if key.is_empty() && current == section {
                return Some(i + 1);
            }
            continue;
        }
        if current == section && !key.is_empty() {
            if let Some(rest) = t.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// The `[section]` in force at 1-based line `line` (empty at the top level).
fn section_at(source: &str, line: usize) -> String {
    let mut current = String::new();
    for t in source.lines().take(line).map(str::trim) {
        if let Some(rest) = t.strip_prefix('[') {
            current = rest.split(']').next().unwrap_or("").trim().to_string();
        }
    }
    current
}

/// Builds errors that point into one file.
pub(crate) struct Reporter<'a> {
    pub file: &'a str,
    pub source: &'a str,
}

impl Reporter<'_> {
    pub(crate) fn err(&self, section: &str, key: &str, message: impl Into<String>) -> SceneError {
        let line = line_of(self.source, section, key).or_else(|| line_of(self.source, section, ""));
        SceneError {
            file: self.file.to_string(),
            line,
            key: if section.is_empty() {
                key.to_string()
            } else {
                format!("{section}.{key}")
            },
            message: message.into(),
        }
    }
}

/// serde's words for a wrong type in a scene's words: "expected struct ParticlesSection"
/// names a Rust type, "expected i64" a Rust integer; a whole number written as a float
/// (`n = 1e2`) gets the number to write.
fn plain(msg: &str) -> String {
    let mut out = msg.to_string();
    if let Some(at) = out.find("expected struct ") {
        let rest = &out[at + "expected struct ".len()..];
        let end = rest
            .find(|c: char| !c.is_alphanumeric())
            .unwrap_or(rest.len());
        let tail = rest[end..].to_string();
        out = format!("{}expected a table of keys{tail}", &out[..at]);
    }
    for (rust, words) in [
        ("expected i64", "expected a whole number"),
        ("expected u64", "expected a whole number ≥ 0"),
        ("expected usize", "expected a whole number ≥ 0"),
        ("expected f64", "expected a number"),
    ] {
        out = out.replace(rust, words);
    }
    // `floating point `100.0`, expected a whole number`: say which one to write.
    if out.contains("expected a whole number") {
        if let Some(v) = out
            .split("floating point `")
            .nth(1)
            .and_then(|r| r.split('`').next())
            .and_then(|v| v.parse::<f64>().ok())
            .filter(|v| v.fract() == 0.0 && v.abs() < 9e15)
        {
            out.push_str(&format!(" (write {})", v as i64));
        }
    }
    out
}

/// The scene error for a TOML parse error of `source` (read from `file`): the line of the
/// span, and the key as `section.key`.
pub(crate) fn toml_error(file: &str, source: &str, e: &toml::de::Error) -> SceneError {
    let offset = e.span().map(|s| s.start.min(source.len()));
    let line = offset.map(|o| source[..o].matches('\n').count() + 1);
    let msg = plain(&e.message().replace('\n', " "));
    // Name the key as `section.key`: an unknown field is quoted in the message; for a
    // wrong type the span points into the value, whose line starts with the key.
    let quoted = msg
        .split('`')
        .nth(1)
        .filter(|_| msg.contains("unknown field") || msg.contains("missing field"));
    let key_on_line = line.and_then(|l| {
        let text = source.lines().nth(l - 1)?;
        let (k, _) = text.split_once('=')?;
        let k = k.trim();
        (!k.is_empty() && !k.starts_with('[')).then(|| k.to_string())
    });
    let key = match (quoted, key_on_line) {
        (Some(q), _) => Some(q.to_string()),
        (None, k) => k,
    };
    let section = line.map(|l| section_at(source, l)).unwrap_or_default();
    // An unknown `[section]` is named once, as a section (it was `radiation.radiation: unknown
    // field`): the error's line is its header.
    let header = line.and_then(|l| source.lines().nth(l - 1)).map(str::trim);
    if let (Some(q), Some(h)) = (quoted, header) {
        if h == format!("[{q}]") && msg.contains("unknown field") {
            return SceneError {
                file: file.to_string(),
                line,
                key: q.to_string(),
                message: msg.replacen("unknown field", "unknown section", 1),
            };
        }
    }
    let key = match key {
        Some(k) if !section.is_empty() && !msg.contains("missing field") => {
            format!("{section}.{k}")
        }
        Some(k) => k,
        None => "(syntax)".to_string(),
    };
    SceneError {
        file: file.to_string(),
        line,
        key,
        message: msg,
    }
}

#[cfg(test)]
mod tests {
    use super::plain;

    #[test]
    fn serde_type_names_read_as_scene_words() {
        assert_eq!(
            plain("invalid type: integer `3`, expected struct ParticlesSection"),
            "invalid type: integer `3`, expected a table of keys"
        );
        assert_eq!(
            plain("invalid type: floating point `100.0`, expected i64"),
            "invalid type: floating point `100.0`, expected a whole number (write 100)"
        );
        assert_eq!(
            plain("invalid type: string \"x\", expected f64"),
            "invalid type: string \"x\", expected a number"
        );
        assert_eq!(
            plain("invalid value: integer `-1`, expected u64"),
            "invalid value: integer `-1`, expected a whole number ≥ 0"
        );
    }
}
