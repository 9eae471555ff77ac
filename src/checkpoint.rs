//! Checkpoints for `sphdiff run --resume`: everything a run needs to continue exactly where its
//! last complete snapshot left off. The particles are not stored: the same scene rebuilds the
//! same particles bit for bit (seeded lattice, deterministic density and neighbour search), and
//! a fingerprint of the scene refuses a checkpoint written by a different one.
//!
//! Format (little endian): the magic `SPHDIFF-CHECKPOINT`, a version (u32), the fingerprint
//! (u64), the counters and figures below, the field length (u64) and the field, the warnings
//! (a count, then each one's length and UTF-8 bytes), the scene's fields ([`SceneFields`]: a
//! count, then each name and preview as strings and the value's hash), and last an FNV-1a
//! checksum (u64) of every byte before it. Written atomically after each snapshot, so a killed run always
//! leaves a consistent last one; the checksum refuses a file damaged afterwards (one flipped
//! bit in the field would otherwise resume silently into another run).

use crate::error::{Error, Result};
use crate::step::timestep::Spectrum;
use std::path::Path;

const MAGIC: &[u8] = b"SPHDIFF-CHECKPOINT";
const VERSION: u32 = 7;

/// The state of a run at a snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Fingerprint of the scene that wrote it.
    pub fingerprint: u64,
    /// Simulated time.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Snapshots written so far.
    pub snapshots: u64,
    /// Rate evaluations so far.
    pub evaluations: u64,
    /// Implicit stepper: Krylov and Picard iterations so far.
    pub linear_iterations: u64,
    /// Monotone runs: what the limiter did so far.
    pub limiter: crate::operator::LimiterCount,
    /// The next output time.
    pub next_output: f64,
    /// The scene's `time.t_end` and `output.every` when it was written: the two keys a resume
    /// may change (not in the fingerprint), so the resumed run knows whether they did.
    pub schedule: (f64, f64),
    /// Step extremes so far.
    pub dt_min: f64,
    /// Step extremes so far.
    pub dt_max: f64,
    /// Field extremes so far.
    pub field_min: f64,
    /// Field extremes so far.
    pub field_max: f64,
    /// Field extremes at t = 0.
    pub initial_range: (f64, f64),
    /// Σ m c_v T at t = 0.
    pub energy_initial: f64,
    /// Σ m c_v |T| at t = 0.
    pub energy_abs: f64,
    /// Radiation: the largest |F|/(cE) so far (`None` for the other models).
    pub flux_ratio_max: Option<f64>,
    /// The spectrum estimate in use (so the resumed run takes the same steps).
    pub spectrum: Spectrum,
    /// The spectrum at t = 0 (for the summary).
    pub first_spectrum: Spectrum,
    /// The field, in particle order.
    pub field: Vec<f64>,
    /// The warnings the run gave so far, in order (the resumed summary lists them all).
    pub warnings: Vec<String>,
    /// The scene's fields, to name what changed when another scene resumes it.
    pub scene: SceneFields,
}

/// The scene's description with its output directory left out, so `--out` and `--resume
/// DIR` do not change it: what the fingerprint and the fields are taken of.
fn description(scene: &crate::scene::Scene) -> String {
    let mut s = scene.clone();
    s.output_dir.clear();
    // The file's name and text (comments, the path it was given by) do not change the run,
    // nor the path a particle file was reached by from the working directory (a resume from
    // another directory was refused): its contents do.
    s.origin = Default::default();
    // A resumed run may end later (or earlier, not before its checkpoint) and snapshot at
    // another interval: it continues the same physics (`run::continued_output`).
    s.t_end = 0.0;
    s.every = 0.0;
    if let Some(f) = &mut s.particle_file {
        f.path.clear();
    }
    format!("{s:?}")
}

/// A scene's top-level fields: each one's name, an FNV-1a hash of its value and the value's
/// first [`PREVIEW`] characters, so that a mismatch names what changed without the
/// checkpoint holding the values (a particle file's positions are one).
pub type SceneFields = Vec<(String, u64, String)>;

/// Characters of a field's value kept to show it.
const PREVIEW: usize = 60;

/// The fields of a scene's description `text` ([`SceneFields`]), nested ones flattened with dotted names
/// (`lattice.jitter`, `problem.amplitude`), each struct also listed by its type or variant
/// name (`problem: Sine`), so that a change names the innermost field that differs.
fn scene_fields(text: &str) -> SceneFields {
    let mut out = Vec::new();
    flatten("", text, &mut out);
    out
}

/// The scene's fingerprint (FNV-1a of its description) and its fields ([`scene_fields`]),
/// from one description: with a particle file it holds every position, so it is formatted
/// once per run.
pub fn identity(scene: &crate::scene::Scene) -> (u64, SceneFields) {
    let text = description(scene);
    (fnv1a(text.as_bytes()), scene_fields(&text))
}

fn flatten(prefix: &str, text: &str, out: &mut SceneFields) {
    for (name, value) in split_fields(text) {
        let full = format!("{prefix}{name}");
        // `Ident { … }`: a struct or a struct-like variant, listed by its name, then opened.
        // `Variant(Inner { … })` (the models): opened as `Inner { … }` under the variant.
        let value = value
            .split_once('(')
            .filter(|(h, rest)| is_variant(h) && rest.ends_with("})"))
            .map_or(value, |(_, rest)| &rest[..rest.len() - 1]);
        let head = value
            .strip_suffix('}')
            .and_then(|v| v.split_once(" {"))
            .map(|(h, _)| h)
            .filter(|h| !h.is_empty() && h.chars().all(|c| c.is_alphanumeric() || c == '_'));
        match head {
            Some(head) => {
                out.push(leaf(&full, head));
                flatten(&format!("{full}."), value, out);
            }
            None => out.push(leaf(&full, value)),
        }
    }
}

fn leaf(name: &str, value: &str) -> (String, u64, String) {
    let mut preview: String = value.chars().take(PREVIEW).collect();
    if value.chars().count() > PREVIEW {
        preview.push('…');
    }
    (name.to_string(), fnv1a(value.as_bytes()), preview)
}

/// `Name { a: 1, b: X { c: 2 }, d: "e, f" }` gives (a, 1), (b, X { c: 2 }), (d, "e, f"):
/// the top-level fields of a derived `Debug` text, split at commas outside brackets and
/// strings.
fn split_fields(text: &str) -> Vec<(&str, &str)> {
    let Some(open) = text.find('{') else {
        return Vec::new();
    };
    let inner = text[open + 1..].trim_end();
    let inner = inner.strip_suffix('}').unwrap_or(inner).trim();
    let mut out = Vec::new();
    let (mut depth, mut in_string, mut escaped, mut start) = (0i32, false, false, 0);
    let mut pieces = Vec::new();
    for (i, c) in inner.char_indices() {
        if in_string {
            match c {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '{' | '[' | '(' => depth += 1,
            '}' | ']' | ')' => depth -= 1,
            ',' if depth == 0 => {
                pieces.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    pieces.push(&inner[start..]);
    for piece in pieces {
        if let Some((name, value)) = piece.trim().split_once(": ") {
            out.push((name, value));
        }
    }
    out
}

/// The first field of `now` whose value differs from the checkpoint's `stored`, as
/// "name: old in the checkpoint, new in the scene".
pub fn first_difference(stored: &SceneFields, now: &SceneFields) -> Option<String> {
    // A model's K is derived from its own keys (dust's η = t_s c_s², radiation's D): where
    // another field differs too, that one is what the user changed.
    let differs = |(name, hash, _): &&(String, u64, String)| {
        stored
            .iter()
            .find(|(n, ..)| n == name)
            .is_none_or(|(_, h, _)| h != hash)
    };
    let derived = |name: &str| name.starts_with("conductivity");
    let primary = now
        .iter()
        .filter(differs)
        .find(|(name, ..)| !derived(name))
        .filter(|_| now.iter().filter(differs).any(|(name, ..)| derived(name)));
    let order = primary.into_iter().chain(now.iter());
    order.into_iter().find_map(
        |(name, hash, preview)| match stored.iter().find(|(n, ..)| n == name) {
            Some((_, h, _)) if h == hash => None,
            // Its values are the particles themselves: named, not previewed (both previews
            // were the same first positions).
            Some(_) if name.starts_with("particle_file") => Some(
                "particles.file: its particles (positions, masses or T) differ from those the checkpoint was written with".into(),
            ),
            Some((_, _, old)) => {
                let (key, old, new) = spelled(name, old, preview);
                Some(format!(
                    "{key}: {old} in the checkpoint, {new} in the scene"
                ))
            }
            None => Some(format!("{name}: not in the checkpoint")),
        },
    )
}

/// The scene-file key of a [`crate::scene::Scene`] field (as [`identity`] names it) where the
/// two are spelled differently: `monotone` is `operator.monotone`, `lattice.n` is
/// `particles.n`, `stepper.theta` is `time.theta`; other names as they are.
fn scene_key(field: &str) -> String {
    let (head, rest) = field.split_once('.').unwrap_or((field, ""));
    // The preset's parameters are `[initial]` keys; ρ₀ is `[physics]`'; the radiation and
    // dust models' fields are `[physics]` keys under their scene names.
    match (head, rest) {
        ("problem", "initial") => return "initial.expression".into(),
        ("problem", "product") => return "initial.form".into(),
        ("problem", r) if !r.is_empty() => return format!("initial.{r}"),
        ("lattice", "rho0") => return "physics.rho0".into(),
        ("artificial", _) => return "operator.artificial_conductivity".into(),
        ("model", r) if !r.is_empty() => {
            let key = match r.rsplit('.').next().unwrap_or(r) {
                "kappa0" => "kappa",
                "rho_exponent" => "kappa_rho_exponent",
                "t_exponent" => "kappa_t_exponent",
                "stopping" => "stopping_time",
                other => other,
            };
            return format!("physics.{key}");
        }
        _ => {}
    }
    // A nested field already under its section's name (`conductivity.kappa_parallel`); the
    // bare field is how K is given (k, kappa_parallel, tensor, …), the section itself.
    if head == "conductivity" {
        return if rest.is_empty() {
            "conductivity (how K is given)".into()
        } else {
            field.into()
        };
    }
    let section = match head {
        "operator" | "kernel" if rest.is_empty() => return format!("{head}.name"),
        "output_dir" => return "output.dir".into(),
        "lattice" if !rest.is_empty() => return format!("particles.{rest}"),
        "stepper" if !rest.is_empty() => return format!("time.{rest}"),
        "path" | "monotone" | "limiter_passes" | "checkerboard_damping" | "cache" => "operator",
        "hfact" => "kernel",
        "conductivity" | "mean" | "artificial" => "conductivity",
        "rho0" | "c_v" | "model" => "physics",
        "stepper" | "t_end" | "safety" | "dt" => "time",
        "every" | "compress" => "output",
        "lattice" => "particles",
        _ => return field.into(),
    };
    format!("{section}.{field}")
}

/// A changed field's key and its two values as a scene file spells them: an explicit
/// stepper's integrator is `time.integrator`, and an optional value is the value or "not
/// given" (the Debug text's `Some(0.2)` and `None`).
fn spelled(field: &str, old: &str, new: &str) -> (String, String, String) {
    let inner = |v: &str, head: &str| {
        v.strip_prefix(head)
            .and_then(|v| v.strip_suffix(')'))
            .map(str::to_string)
    };
    if field == "stepper" {
        if let (Some(a), Some(b)) = (inner(old, "Explicit("), inner(new, "Explicit(")) {
            return ("time.integrator".into(), scene_value(&a), scene_value(&b));
        }
    }
    // An option's `None` is a key not given; radiation's limiter has a variant of that name.
    let show = |v: &str| match v {
        "None" if !field.ends_with("limiter") => "not given".to_string(),
        _ => inner(v, "Some(").map_or_else(|| scene_value(v), |v| scene_value(&v)),
    };
    (scene_key(field), show(old), show(new))
}

/// A field's value as a scene file spells it where the Debug text differs: a unit enum
/// (`TwoFirstDerivatives`, `M4`, `Auto`) as its snake-case string (`"two_first_derivatives"`,
/// `"m4"`, `"auto"`), a variant with a payload (`Explicit(Rk2)`) as its name and the payload's.
fn scene_value(value: &str) -> String {
    if let Some((head, rest)) = value.split_once('(') {
        if let Some(payload) = rest.strip_suffix(')') {
            if is_variant(head) {
                return format!("{} ({})", scene_value(head), scene_value(payload));
            }
        }
    }
    if !is_variant(value) {
        return value.into();
    }
    // The integrator's name is one word in the scene file.
    if value == "SspRk42" {
        return "\"ssprk42\"".into();
    }
    let mut out = String::new();
    for (i, c) in value.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    format!("\"{out}\"")
}

/// Whether `word` reads as an enum variant's Debug name: a capital, then letters and digits.
fn is_variant(word: &str) -> bool {
    word.chars().next().is_some_and(|c| c.is_ascii_uppercase())
        && word.chars().all(|c| c.is_ascii_alphanumeric())
}

/// 64-bit FNV-1a: the scene's fingerprint and the file's checksum.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn spectrum_bytes(s: &Spectrum, out: &mut Vec<u8>) {
    for x in [s.lambda_min, s.lambda_max, s.radius] {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.extend_from_slice(&(s.evaluations as u64).to_le_bytes());
}

impl Checkpoint {
    /// Writes it atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut b = Vec::with_capacity(200 + 8 * self.field.len());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&self.fingerprint.to_le_bytes());
        b.extend_from_slice(&self.time.to_le_bytes());
        for x in [
            self.steps,
            self.snapshots,
            self.evaluations,
            self.linear_iterations,
            self.limiter.pairs,
            self.limiter.limited,
        ] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for x in [
            self.next_output,
            self.dt_min,
            self.dt_max,
            self.field_min,
            self.field_max,
            self.initial_range.0,
            self.initial_range.1,
            self.energy_initial,
            self.energy_abs,
            // NaN stands for "none": a ratio |F|/(cE) is never NaN once recorded.
            self.flux_ratio_max.unwrap_or(f64::NAN),
            self.schedule.0,
            self.schedule.1,
        ] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        spectrum_bytes(&self.spectrum, &mut b);
        spectrum_bytes(&self.first_spectrum, &mut b);
        b.extend_from_slice(&(self.field.len() as u64).to_le_bytes());
        for x in &self.field {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(&(self.warnings.len() as u64).to_le_bytes());
        for w in &self.warnings {
            b.extend_from_slice(&(w.len() as u64).to_le_bytes());
            b.extend_from_slice(w.as_bytes());
        }
        b.extend_from_slice(&(self.scene.len() as u64).to_le_bytes());
        for (name, hash, preview) in &self.scene {
            for text in [name, preview] {
                b.extend_from_slice(&(text.len() as u64).to_le_bytes());
                b.extend_from_slice(text.as_bytes());
            }
            b.extend_from_slice(&hash.to_le_bytes());
        }
        let sum = fnv1a(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        crate::output::write_atomically(path, |w| w.write_all(&b))
            .map_err(|e| Error::Io(format!("writing checkpoint {}: {e}", path.display())))
    }

    /// Reads a checkpoint, refusing anything truncated, damaged (its checksum) or of another
    /// version.
    pub fn read(path: &Path) -> Result<Checkpoint> {
        let bytes = std::fs::read(path)
            .map_err(|e| Error::Io(format!("cannot read checkpoint {}: {e}", path.display())))?;
        let bad = |what: &str| Error::CheckpointInvalid {
            path: path.to_path_buf(),
            why: what.to_string(),
        };
        if !bytes.starts_with(MAGIC) {
            return Err(bad("not a checkpoint"));
        }
        let version_at = MAGIC.len();
        let version = bytes
            .get(version_at..version_at + 4)
            .map(|v| u32::from_le_bytes(v.try_into().expect("4 bytes")))
            .ok_or_else(|| bad("truncated"))?;
        if version != VERSION {
            return Err(bad(&format!(
                "format version {version}, where this sphdiff reads {VERSION} (another release wrote it); run again without --resume"
            )));
        }
        let body = bytes.len().checked_sub(8).ok_or_else(|| bad("truncated"))?;
        let stored = u64::from_le_bytes(bytes[body..].try_into().expect("8 bytes"));
        if body < version_at + 4 || fnv1a(&bytes[..body]) != stored {
            return Err(bad(
                "its checksum does not match (the file was damaged or cut short after it was written); run again without --resume",
            ));
        }
        let mut r = Cursor {
            bytes: &bytes[..body],
            pos: version_at + 4,
        };
        let mut u = || r.u64().ok_or_else(|| bad("truncated"));
        let fingerprint = u()?;
        let time = f64::from_bits(u()?);
        let (steps, snapshots, evaluations, linear_iterations) = (u()?, u()?, u()?, u()?);
        let limiter = crate::operator::LimiterCount {
            pairs: u()?,
            limited: u()?,
        };
        let mut f = [0.0; 12];
        for x in &mut f {
            *x = f64::from_bits(u()?);
        }
        let mut spec = || -> Result<Spectrum> {
            Ok(Spectrum {
                lambda_min: f64::from_bits(u()?),
                lambda_max: f64::from_bits(u()?),
                radius: f64::from_bits(u()?),
                evaluations: u()? as usize,
            })
        };
        let spectrum = spec()?;
        let first_spectrum = spec()?;
        let n = u()? as usize;
        let mut field = Vec::with_capacity(n.min(1 << 30));
        for _ in 0..n {
            field.push(f64::from_bits(u()?));
        }
        let count = u()? as usize;
        let mut warnings = Vec::with_capacity(count.min(1 << 16));
        for _ in 0..count {
            warnings.push(
                r.string()
                    .ok_or_else(|| bad("a warning is cut or not UTF-8"))?,
            );
        }
        let count = r.u64().ok_or_else(|| bad("truncated"))? as usize;
        let mut scene = Vec::with_capacity(count.min(1 << 10));
        for _ in 0..count {
            let field = (|| {
                let (name, preview) = (r.string()?, r.string()?);
                Some((name, r.u64()?, preview))
            })();
            scene.push(field.ok_or_else(|| bad("a scene field is cut or not UTF-8"))?);
        }
        if r.pos != r.bytes.len() {
            return Err(bad("bytes after its end"));
        }
        Ok(Checkpoint {
            fingerprint,
            time,
            steps,
            snapshots,
            evaluations,
            linear_iterations,
            limiter,
            next_output: f[0],
            dt_min: f[1],
            dt_max: f[2],
            field_min: f[3],
            field_max: f[4],
            initial_range: (f[5], f[6]),
            energy_initial: f[7],
            energy_abs: f[8],
            flux_ratio_max: (!f[9].is_nan()).then_some(f[9]),
            schedule: (f[10], f[11]),
            spectrum,
            first_spectrum,
            field,
            warnings,
            scene,
        })
    }
}

/// Reads a checkpoint's bytes in order.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.bytes.get(self.pos..self.pos.checked_add(n)?)?;
        self.pos += n;
        Some(s)
    }

    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }

    /// A length and that many bytes of UTF-8.
    fn string(&mut self) -> Option<String> {
        let len = self.u64()? as usize;
        String::from_utf8(self.take(len)?.to_vec()).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_debug_text_splits_into_its_top_level_fields() {
        let text = r#"Scene { name: "a, b", dim: 2, problem: Sine { mean: 1.0, wave: [1, 1] }, t_end: 0.5 }"#;
        assert_eq!(
            split_fields(text),
            vec![
                ("name", r#""a, b""#),
                ("dim", "2"),
                ("problem", "Sine { mean: 1.0, wave: [1, 1] }"),
                ("t_end", "0.5"),
            ]
        );
    }

    #[test]
    fn the_innermost_changed_field_is_named_with_both_values() {
        let fields = scene_fields;
        let old = fields("S { a: 1, b: X { c: 2, e: [1, 2] }, d: 3 }");
        let new = fields("S { a: 1, b: X { c: 5, e: [1, 2] }, d: 4 }");
        assert_eq!(
            first_difference(&old, &new).as_deref(),
            Some("b.c: 2 in the checkpoint, 5 in the scene")
        );
        // Another variant is named as such before its fields.
        let other = fields("S { a: 1, b: Y { c: 2, e: [1, 2] }, d: 3 }");
        assert_eq!(
            first_difference(&old, &other).as_deref(),
            Some("b: \"x\" in the checkpoint, \"y\" in the scene")
        );
        assert_eq!(first_difference(&old, &old), None);
        // A scene field is named by its key in the scene file.
        let (old, new) = (
            fields("S { monotone: false, lattice: L { n: 64 } }"),
            fields("S { monotone: true, lattice: L { n: 64 } }"),
        );
        assert_eq!(
            first_difference(&old, &new).as_deref(),
            Some("operator.monotone: false in the checkpoint, true in the scene")
        );
        let new = fields("S { monotone: false, lattice: L { n: 48 } }");
        assert_eq!(
            first_difference(&old, &new).as_deref(),
            Some("particles.n: 64 in the checkpoint, 48 in the scene")
        );
    }

    #[test]
    fn changed_values_are_spelled_as_the_scene_file_spells_them() {
        let differ = |a: &str, b: &str| first_difference(&scene_fields(a), &scene_fields(b));
        let cases = [
            (
                "S { operator: TwoFirstDerivatives }",
                "S { operator: EspanolRevenga }",
                "operator.name: \"two_first_derivatives\" in the checkpoint, \"espanol_revenga\" in the scene",
            ),
            (
                "S { kernel: M4 }",
                "S { kernel: WendlandC2 }",
                "kernel.name: \"m4\" in the checkpoint, \"wendland_c2\" in the scene",
            ),
            (
                "S { stepper: Explicit(Rk2) }",
                "S { stepper: Explicit(SspRk42) }",
                "time.integrator: \"rk2\" in the checkpoint, \"ssprk42\" in the scene",
            ),
            (
                "S { dt: None }",
                "S { dt: Some(0.2) }",
                "time.dt: not given in the checkpoint, 0.2 in the scene",
            ),
            (
                "S { conductivity: FieldAligned { kappa_parallel: 0.01 } }",
                "S { conductivity: FieldAligned { kappa_parallel: 0.02 } }",
                "conductivity.kappa_parallel: 0.01 in the checkpoint, 0.02 in the scene",
            ),
        ];
        // The preset's parameters, ρ₀ and the models' fields under their scene keys; a
        // model's derived K gives way to the model key that changed; a particle file is named.
        let more = [
            (
                "S { problem: Sine { mean: 1.0 } }",
                "S { problem: Sine { mean: 2.0 } }",
                "initial.mean: 1.0 in the checkpoint, 2.0 in the scene",
            ),
            (
                "S { lattice: L { rho0: 1.0 } }",
                "S { lattice: L { rho0: 2.0 } }",
                "physics.rho0: 1.0 in the checkpoint, 2.0 in the scene",
            ),
            (
                "S { model: Radiation(Radiation { c: 1.0, opacity: Opacity { kappa0: 1.0 }, limiter: LevermorePomraning }) }",
                "S { model: Radiation(Radiation { c: 1.0, opacity: Opacity { kappa0: 2.0 }, limiter: LevermorePomraning }) }",
                "physics.kappa: 1.0 in the checkpoint, 2.0 in the scene",
            ),
            (
                "S { model: Radiation(Radiation { c: 1.0, limiter: LevermorePomraning }) }",
                "S { model: Radiation(Radiation { c: 1.0, limiter: None }) }",
                "physics.limiter: \"levermore_pomraning\" in the checkpoint, \"none\" in the scene",
            ),
            (
                "S { conductivity: Porous { eta: 1.0 }, model: Dust(Dust { c_s: 1.0 }) }",
                "S { conductivity: Porous { eta: 4.0 }, model: Dust(Dust { c_s: 2.0 }) }",
                "physics.c_s: 1.0 in the checkpoint, 2.0 in the scene",
            ),
            (
                "S { conductivity: FieldAligned { kappa_parallel: 0.01 } }",
                "S { conductivity: Isotropic(1.0) }",
                "conductivity (how K is given): \"field_aligned\" in the checkpoint, \"isotropic\" (1.0) in the scene",
            ),
            (
                "S { particle_file: Some(ParticleFile { path: \"\", mass: [1.0] }) }",
                "S { particle_file: Some(ParticleFile { path: \"\", mass: [2.0] }) }",
                "particles.file: its particles (positions, masses or T) differ from those the checkpoint was written with",
            ),
        ];
        for (old, new, want) in cases.into_iter().chain(more) {
            assert_eq!(differ(old, new).as_deref(), Some(want), "{old} → {new}");
        }
    }
}
