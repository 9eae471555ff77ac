//! Reading a case's `params` table: every error names the case and the field, and a bad case
//! file is an `Err`, never a panic.

use super::Case;
use crate::kernel::KernelName;
use crate::operator::OperatorName;
use crate::particles::Lattice;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;

/// A case's `params` table, which remembers the keys its kind read: a key that nothing
/// reads is a misspelling or a parameter of another kind, and a case with one is an error
/// (`jiter = 0.1` ran a jittered case on a perfect lattice, and its gate failed as if the
/// physics had).
#[derive(Debug, Default, serde::Deserialize)]
#[serde(transparent)]
pub struct Params {
    table: BTreeMap<String, toml::Value>,
    #[serde(skip)]
    read: Mutex<BTreeSet<String>>,
}

impl Clone for Params {
    fn clone(&self) -> Self {
        Params {
            table: self.table.clone(),
            read: Mutex::default(),
        }
    }
}

impl Params {
    /// `params.key`, noted as read.
    pub fn get(&self, key: &str) -> Option<&toml::Value> {
        self.note(key);
        self.table.get(key)
    }

    /// Whether `params.key` is given, noted as read.
    pub fn contains_key(&self, key: &str) -> bool {
        self.note(key);
        self.table.contains_key(key)
    }

    fn note(&self, key: &str) {
        self.read
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key.to_string());
    }

    /// The keys given that nothing has read so far, in order.
    pub fn unread(&self) -> Vec<&str> {
        let read = self.read.lock().unwrap_or_else(|e| e.into_inner());
        self.table
            .keys()
            .filter(|k| !read.contains(k.as_str()))
            .map(String::as_str)
            .collect()
    }

    /// The keys read so far that the table does not give (the kind's other parameters),
    /// in order.
    pub fn read_but_absent(&self) -> Vec<String> {
        let read = self.read.lock().unwrap_or_else(|e| e.into_inner());
        read.iter()
            .filter(|k| !self.table.contains_key(k.as_str()))
            .cloned()
            .collect()
    }
}

/// The error of a case that gave parameters its kind did not read, or `None`.
pub fn unread_error(case: &Case) -> Option<String> {
    let unread = case.params.unread();
    if unread.is_empty() {
        return None;
    }
    let names: Vec<String> = unread.iter().map(|k| format!("params.{k}")).collect();
    let others = case.params.read_but_absent();
    Some(format!(
        "case `{}` (kind `{}`) does not read {}: a misspelt key, or a parameter of another kind; its results are not what the file asks{}",
        case.name,
        case.kind,
        names.join(", "),
        if others.is_empty() {
            String::new()
        } else {
            format!(" (the kind also reads: {})", others.join(", "))
        }
    ))
}

/// The raw value of `params.key`.
pub fn param<'a>(case: &'a Case, key: &str) -> Result<&'a toml::Value, String> {
    case.params
        .get(key)
        .ok_or_else(|| format!("case `{}` needs params.{key}", case.name))
}

fn bad(case: &Case, key: &str, what: &str) -> String {
    format!("case `{}`: params.{key} must be {what}", case.name)
}

/// `params.key` as a non-empty array of `{ label, set }` tables (curves, variants).
pub fn tables<'a>(case: &'a Case, key: &str) -> Result<&'a Vec<toml::Value>, String> {
    case.params
        .get(key)
        .and_then(|v| v.as_array())
        .filter(|a| !a.is_empty())
        .ok_or_else(|| bad(case, key, "a non-empty array of { label, set } tables"))
}

/// `params.key` as one of `choices` (its spelling, its value); `default` when absent.
pub fn choice<T: Copy>(
    case: &Case,
    key: &str,
    choices: &[(&str, T)],
    default: T,
) -> Result<T, String> {
    if !case.params.contains_key(key) {
        return Ok(default);
    }
    let given = text(case, key)?;
    choices
        .iter()
        .find(|(name, _)| *name == given)
        .map(|(_, value)| *value)
        .ok_or_else(|| {
            let names: Vec<String> = choices.iter().map(|(n, _)| format!("`{n}`")).collect();
            bad(case, key, &format!("{}, got `{given}`", names.join(" or ")))
        })
}

/// A string parameter.
pub fn text(case: &Case, key: &str) -> Result<String, String> {
    param(case, key)?
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| bad(case, key, "a string"))
}

/// `params.scene`, resolved against the repository `root` (the cases directory's
/// grandparent, as `verification/cases` sits in it), and said so where the file is missing.
pub fn scene_path(case: &Case, root: &std::path::Path) -> Result<std::path::PathBuf, String> {
    let given = text(case, "scene")?;
    let path = root.join(&given);
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "case `{}`: params.scene `{given}` resolves to {}, which is not a file (scene paths are relative to the repository, taken as the cases directory's grandparent, where verification/cases sits)",
            case.name,
            path.display()
        ))
    }
}

fn as_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// A number parameter (integer or float).
pub fn number(case: &Case, key: &str) -> Result<f64, String> {
    as_number(param(case, key)?).ok_or_else(|| bad(case, key, "a number"))
}

/// A number parameter with a default.
pub fn number_or(case: &Case, key: &str, default: f64) -> Result<f64, String> {
    match case.params.get(key) {
        None => Ok(default),
        Some(_) => number(case, key),
    }
}

/// A list of numbers.
pub fn numbers(case: &Case, key: &str) -> Result<Vec<f64>, String> {
    let what = "a non-empty array of numbers";
    let arr = param(case, key)?
        .as_array()
        .ok_or_else(|| bad(case, key, what))?;
    let v: Option<Vec<f64>> = arr.iter().map(as_number).collect();
    match v {
        Some(v) if !v.is_empty() && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(bad(case, key, what)),
    }
}

/// A list of strings, parsed one by one; an absent key gives `default`.
pub fn parsed_list<T>(case: &Case, key: &str, default: &[T]) -> Result<Vec<T>, String>
where
    T: std::str::FromStr<Err = String> + Clone,
{
    let Some(v) = case.params.get(key) else {
        return Ok(default.to_vec());
    };
    let arr = v
        .as_array()
        .filter(|a| !a.is_empty())
        .ok_or_else(|| bad(case, key, "a non-empty array of strings"))?;
    arr.iter()
        .map(|x| {
            x.as_str()
                .ok_or_else(|| bad(case, key, "a non-empty array of strings"))?
                .parse::<T>()
                .map_err(|e| format!("case `{}`: params.{key}: {e}", case.name))
        })
        .collect()
}

/// `params.operator` as an operator name.
pub fn operator(case: &Case) -> Result<OperatorName, String> {
    text(case, "operator")?
        .parse()
        .map_err(|e| format!("case `{}`: params.operator: {e}", case.name))
}

/// `params.kernel` as a kernel name.
pub fn kernel(case: &Case) -> Result<KernelName, String> {
    text(case, "kernel")?
        .parse()
        .map_err(|e| format!("case `{}`: params.kernel: {e}", case.name))
}

/// `params.lattice` as a lattice.
pub fn lattice(case: &Case) -> Result<Lattice, String> {
    text(case, "lattice")?
        .parse()
        .map_err(|e| format!("case `{}`: params.lattice: {e}", case.name))
}

/// An inclusive grid `params.key = [start, stop, step]`.
pub fn grid(case: &Case, key: &str) -> Result<Vec<f64>, String> {
    let v = numbers(case, key)?;
    let what = "[start, stop, step] with start ≤ stop and step > 0 (at most 10 000 points)";
    if v.len() != 3 || v[2] <= 0.0 || v[1] < v[0] || (v[1] - v[0]) / v[2] > 1e4 {
        return Err(bad(case, key, what));
    }
    let n = ((v[1] - v[0]) / v[2] + 1e-9).floor() as usize;
    // Rounded to the step's decimals so that 1.2 is 1.2 and the metric names read well.
    Ok((0..=n)
        .map(|i| ((v[0] + i as f64 * v[2]) * 1e9).round() / 1e9)
        .collect())
}
