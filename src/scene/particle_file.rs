//! Particle files: positions, masses and optionally T, one particle per line.

/// Particles read from a file: one particle per line, columns x [y [z]] m [T], separated by
/// spaces, tabs or commas; blank lines and lines starting with `#` are skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleFile {
    /// Where it was read from.
    pub path: String,
    /// Positions.
    pub positions: Vec<[f64; 3]>,
    /// Masses.
    pub mass: Vec<f64>,
    /// T, when the file has that column.
    pub temperature: Option<Vec<f64>>,
}

impl ParticleFile {
    /// Reads and validates a particle file for a `dim`-dimensional `domain` (lo, hi per axis);
    /// a first row of column names must name the columns in their order (`x y m T`).
    pub fn read(
        path: &std::path::Path,
        dim: usize,
        domain: &[[f64; 2]],
    ) -> Result<ParticleFile, String> {
        let bytes =
            std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let (line, column) = super::utf8_place(e.as_bytes(), e.utf8_error().valid_up_to());
            format!(
                "{}:{line}: is not UTF-8 text: byte {column} of this line is not valid UTF-8",
                path.display()
            )
        })?;
        // A byte-order mark (as Windows editors save UTF-8) is not part of the first line: it
        // made the header `\u{feff}x y m T` read as out of order, with the mark invisible.
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let name = path.display().to_string();
        let (mut positions, mut mass, mut temps) = (Vec::new(), Vec::new(), Vec::new());
        let mut columns = None;
        // The column order, for the header and the messages.
        let axes = [" y", " y z"][..dim - 1].concat();
        let expected: Vec<&str> = ["x", "y", "z"][..dim]
            .iter()
            .copied()
            .chain(["m", "T"])
            .collect();
        let mut lines = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|f| !f.is_empty())
                .collect();
            // A first row of names is a header. The columns are read by position, so names
            // in another order (`x y T m` read the masses as T) are refused, not ignored.
            if columns.is_none() && fields[0].parse::<f64>().is_err() {
                let n = fields.len();
                let in_order = (n == dim + 1 || n == dim + 2)
                    && fields
                        .iter()
                        .zip(&expected)
                        .all(|(f, e)| f.eq_ignore_ascii_case(e));
                if !in_order {
                    return Err(format!(
                        "{name}:{}: the header `{}` is not the column order x{axes} m [T] (the columns are read by position)",
                        i + 1,
                        fields.join(" ")
                    ));
                }
                columns = Some(n);
                continue;
            }
            let n = *columns.get_or_insert(fields.len());
            if n != dim + 1 && n != dim + 2 {
                return Err(format!(
                    "{name}:{}: expected {} or {} columns (x{axes} m [T]), found {n}",
                    i + 1,
                    dim + 1,
                    dim + 2
                ));
            }
            if fields.len() != n {
                return Err(format!("{name}:{}: {} columns where the file's first row has {n} (truncated or malformed line)", i + 1, fields.len()));
            }
            let mut v = Vec::with_capacity(n);
            for f in &fields {
                let x: f64 = f
                    .parse()
                    .map_err(|_| format!("{name}:{}: `{f}` is not a number", i + 1))?;
                if !x.is_finite() {
                    return Err(format!("{name}:{}: `{f}` is not finite", i + 1));
                }
                v.push(x);
            }
            let mut p = [0.0; 3];
            for k in 0..dim {
                let [lo, hi] = domain[k];
                if v[k] < lo || v[k] >= hi {
                    return Err(format!(
                        "{name}:{}: coordinate {k} = {} is outside the box [{lo}, {hi})",
                        i + 1,
                        v[k]
                    ));
                }
                p[k] = v[k];
            }
            if v[dim] <= 0.0 {
                return Err(format!(
                    "{name}:{}: mass {} must be positive",
                    i + 1,
                    v[dim]
                ));
            }
            positions.push(p);
            mass.push(v[dim]);
            if n == dim + 2 {
                temps.push(v[dim + 1]);
            }
            lines.push(i + 1);
        }
        if positions.is_empty() {
            return Err(format!("{name}: no particles"));
        }
        let mut order: Vec<usize> = (0..positions.len()).collect();
        order.sort_by(|&a, &b| positions[a].partial_cmp(&positions[b]).expect("finite"));
        for w in order.windows(2) {
            if positions[w[0]] == positions[w[1]] {
                return Err(format!(
                    "{name}: lines {} and {} have the same position {:?}",
                    lines[w[0]],
                    lines[w[1]],
                    &positions[w[0]][..dim]
                ));
            }
        }
        let temperature = (!temps.is_empty()).then_some(temps);
        Ok(ParticleFile {
            path: name,
            positions,
            mass,
            temperature,
        })
    }
}
