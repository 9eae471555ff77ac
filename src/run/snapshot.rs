//! Snapshot writing: one `.vtu` per output time and the `.pvd` series that lists them.

use crate::error::{Error, Result};
use crate::output::pvd::Collection;
use crate::output::vtk::{write_vtu_at, Compression, Field, FieldData};
use crate::scene::Scene;
use crate::setup::Prepared;
use crate::step::Diffusion;
use std::path::{Path, PathBuf};

/// The output paths of snapshot `index`.
pub fn snapshot_name(scene: &Scene, index: usize) -> String {
    format!("{}_{index:05}.vtu", scene.name)
}

/// The `.pvd` series of a scene's snapshots in `dir`.
pub fn pvd_path(scene: &Scene, dir: &Path) -> PathBuf {
    dir.join(format!("{}.pvd", scene.name))
}

/// The checkpoint a run keeps in `dir` (for `--resume`).
pub fn checkpoint_path(scene: &Scene, dir: &Path) -> PathBuf {
    dir.join(format!("{}.checkpoint", scene.name))
}

/// The series a checkpoint at `time` continues: the scene's `.pvd` in `dir` up to `time`,
/// or why it cannot be continued (the file gone, or a snapshot it lists missing), as a
/// sentence for `--resume`'s refusal: one that is gone or short of a file would be written
/// on as if whole.
pub fn resumable_series(
    scene: &Scene,
    dir: &Path,
    time: f64,
) -> std::result::Result<Collection, String> {
    let path = pvd_path(scene, dir);
    let fresh_start = "start afresh with --force, or restore it";
    let mut series = Collection::read(&path).map_err(|e| {
        format!(
            "cannot read the series {} that the checkpoint continues ({e}); {fresh_start}",
            path.display()
        )
    })?;
    series.truncate_after(time);
    if let Some((_, file)) = series
        .entries()
        .iter()
        .find(|(_, f)| !dir.join(f).is_file())
    {
        return Err(format!(
            "the series {} lists {file}, which is not in {}; {fresh_start}",
            path.display(),
            dir.display()
        ));
    }
    if let Some((_, file)) = series
        .entries()
        .iter()
        .find(|(_, f)| !ends_whole(&dir.join(f)))
    {
        return Err(format!(
            "the series {} lists {file}, which is cut short (it does not end with </VTKFile>); {fresh_start}",
            path.display(),
        ));
    }
    Ok(series)
}

/// Whether the file ends as every snapshot does (`</VTKFile>` and a newline): one read of
/// its last bytes. A snapshot is written whole and renamed into place, so only damage after
/// the run (a disk that filled during a copy) cuts one short.
fn ends_whole(path: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    const END: &[u8] = b"</VTKFile>";
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let len = f.metadata().map_or(0, |m| m.len());
    let tail = 64.min(len);
    let mut last = Vec::new();
    f.seek(SeekFrom::Start(len - tail)).is_ok()
        && f.read_to_end(&mut last).is_ok()
        && last.trim_ascii_end().ends_with(END)
}

/// The files in `dir` that a run of `scene` writes (its snapshots, `.pvd`, checkpoint and
/// `summary.json`) and nothing else: what `--force` removes and what the disk check counts
/// as room.
pub fn earlier_outputs(scene: &Scene, dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let prefix = format!("{}_", scene.name);
    let own = |name: &str| {
        name == "summary.json"
            || dir.join(name) == checkpoint_path(scene, dir)
            || dir.join(name) == pvd_path(scene, dir)
            || (name.starts_with(&prefix) && name.ends_with(".vtu"))
    };
    let mut files: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            // A write killed before its rename leaves `.NAME.tmp` (output::write_atomically):
            // the run's own, so --force removes it.
            let temporary = name
                .strip_prefix('.')
                .and_then(|n| n.strip_suffix(".tmp"))
                .is_some_and(own);
            own(&name) || temporary
        })
        .map(|e| e.path())
        .collect();
    files.sort();
    files
}

/// Writes a run's snapshots and keeps its `.pvd` current after each one, so an interrupted
/// run leaves a series ParaView opens.
pub(super) struct Writer<'a> {
    pub scene: &'a Scene,
    pub dir: &'a Path,
    pub pvd: Collection,
    /// Snapshots written (the next one's index).
    pub count: usize,
}

impl Writer<'_> {
    /// Writes the snapshot of `t` at `time`: the particles' own fields, the last rates, the
    /// exact solution and error where the problem has one, and K.
    pub fn write(&mut self, p: &Prepared, sys: &Diffusion, t: &[f64], time: f64) -> Result<()> {
        let set = &p.set;
        let n = set.len();
        let points: Vec<[f64; 3]> = (0..n).map(|a| set.position(a)).collect();
        let scalar = |name: &str, v: &[f64]| Field::new(name, FieldData::Scalar(v.to_vec()));
        let mut fields = vec![
            scalar("T", t),
            scalar("rho", &set.rho),
            scalar("h", &set.h),
            scalar("m", &set.mass),
            scalar("omega", &set.omega),
            // An integer array, so ParaView's selections and meshio/pyvista read it as an id.
            Field::new(
                "id",
                FieldData::Integer(set.id.iter().map(|&i| i as i64).collect()),
            ),
        ];
        let rho_cv = self.scene.exact_rho_cv();
        let model = self.scene.model;
        let primary = sys.primary(t);
        for (name, values) in sys.model_fields(t)? {
            fields.push(scalar(name, &values));
        }
        let exact: Option<Vec<f64>> = (0..n)
            .map(|a| {
                self.scene.problem.exact(
                    set.position(a),
                    time,
                    &set.domain,
                    &self.scene.conductivity,
                    rho_cv,
                )
            })
            .collect();
        if let Some(ex) = exact {
            let err: Vec<f64> = primary.iter().zip(&ex).map(|(a, b)| a - b).collect();
            let exact_name = match model {
                crate::physics::Model::Heat => "T_exact",
                crate::physics::Model::Radiation(_) => "E_exact",
                crate::physics::Model::Dust(_) => "epsilon_exact",
            };
            fields.push(scalar(exact_name, &ex));
            fields.push(scalar("error", &err));
        }
        if sys.rates.du_dt.len() == n {
            fields.push(scalar("du_dt", &sys.rates.du_dt));
        }
        if sys.rates.gradient.len() == n {
            fields.push(Field::new(
                "grad_T",
                FieldData::Vector(sys.rates.gradient.clone()),
            ));
        }
        if let Ok(k) = sys.conductivity_at(t) {
            let full = k
                .tensor()
                .iter()
                .map(crate::conductivity::Sym3::to_matrix)
                .collect();
            fields.push(Field::new("K", FieldData::Tensor(full)));
        }
        let name = snapshot_name(self.scene, self.count);
        let compression = if self.scene.compress {
            Compression::Zlib
        } else {
            Compression::None
        };
        let path = self.dir.join(&name);
        write_vtu_at(&path, &points, &fields, compression, Some(time))
            .map_err(|e| Error::Io(format!("writing {}: {e}", path.display())))?;
        self.pvd.push(time, name);
        let pvd = pvd_path(self.scene, self.dir);
        self.pvd
            .write(&pvd)
            .map_err(|e| Error::Io(format!("writing {}: {e}", pvd.display())))?;
        self.count += 1;
        Ok(())
    }
}
