//! Scenes as variants of a base scene file, for the kinds that run one problem many ways
//! (`tradeoff`, `scene_sweep`): a variant is `{ label, set = { "section.key" = value, … },
//! unset = ["section.key", …] }`, applied to the file's TOML before the scene is validated, so
//! every variant is exactly a scene a user could write.

use super::Case;
use std::path::{Path, PathBuf};

/// `params.scene` read as a TOML table, and its path.
pub(super) fn base_scene(case: &Case, root: &Path) -> Result<(PathBuf, toml::Table), String> {
    let path = super::params::scene_path(case, root)?;
    let source = std::fs::read_to_string(&path)
        .map_err(|e| format!("case `{}`: cannot read {}: {e}", case.name, path.display()))?;
    let table = source
        .parse()
        .map_err(|e| format!("case `{}`: {}: {e}", case.name, path.display()))?;
    Ok((path, table))
}

/// The scene of variant `v` (`{ label, set, unset }`) of the base scene, with `extra` settings
/// applied after the variant's: its label, a description of its settings, and the validated
/// scene.
pub(super) fn scene_variant(
    base: &toml::Table,
    path: &Path,
    v: &toml::Value,
    extra: &[(&str, toml::Value)],
) -> Result<(String, String, crate::scene::Scene), String> {
    let (label, set, unset) = variant(v)?;
    let mut scene = base.clone();
    let mut settings = Vec::new();
    for key in unset {
        let removed = key.split_once('.').and_then(|(section, name)| {
            scene
                .get_mut(section)
                .and_then(|t| t.as_table_mut())
                .and_then(|t| t.remove(name))
        });
        if removed.is_none() {
            return Err(format!("{label}: unset `{key}` is not in the scene"));
        }
        settings.push(format!("no {key}"));
    }
    let extra = extra.iter().map(|(k, v)| (k.to_string(), v.clone()));
    for (key, value) in set.into_iter().chain(extra) {
        set_key(&mut scene, &key, value.clone()).map_err(|e| format!("{label}: {e}"))?;
        settings.push(format!("{key} = {value}"));
    }
    let source = toml::to_string(&scene).map_err(|e| e.to_string())?;
    let file = format!("{} [{label}]", path.display());
    let sc = crate::scene::parse(&file, &source).map_err(|e| e.to_string())?;
    let settings = if settings.is_empty() {
        "(the base scene)".to_string()
    } else {
        settings.join(", ")
    };
    Ok((label, settings, sc))
}

/// Sets `section.key` of a scene's table (creating the section).
fn set_key(scene: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let (section, name) = key
        .split_once('.')
        .ok_or_else(|| format!("`{key}` is not `section.key`"))?;
    let table = scene
        .entry(section)
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .ok_or_else(|| format!("`{section}` is not a section"))?;
    table.insert(name.to_string(), value);
    Ok(())
}

/// A variant's label, overrides and removals.
fn variant(v: &toml::Value) -> Result<(String, toml::Table, Vec<String>), String> {
    let t = v
        .as_table()
        .ok_or("each variant is a { label, set, unset } table")?;
    let label = t
        .get("label")
        .and_then(|l| l.as_str())
        .filter(|l| !l.is_empty() && l.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        .ok_or("each variant needs a label of letters, digits and _ (it names its metrics)")?;
    let set = match t.get("set") {
        None => toml::Table::new(),
        Some(s) => s.as_table().ok_or("`set` must be a table")?.clone(),
    };
    let unset = match t.get("unset") {
        None => Vec::new(),
        Some(u) => u
            .as_array()
            .and_then(|a| a.iter().map(|x| x.as_str().map(str::to_string)).collect())
            .ok_or("`unset` must be an array of \"section.key\" strings")?,
    };
    if let Some(k) = t
        .keys()
        .find(|k| !["label", "set", "unset"].contains(&k.as_str()))
    {
        return Err(format!(
            "unknown key `{k}` (a variant has label, set and unset)"
        ));
    }
    Ok((label.to_string(), set, unset))
}
