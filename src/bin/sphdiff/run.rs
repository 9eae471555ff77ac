//! `sphdiff run`: the output directory, progress on the terminal or the log, the closing lines.

use crate::load;
use indicatif::{ProgressBar, ProgressStyle};
use sph_diffusion::run::{run, Progress, RunOptions};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub(crate) fn run_scene(
    path: &std::path::Path,
    out: Option<PathBuf>,
    force: bool,
    max_steps: Option<usize>,
    max_wall: Option<f64>,
    resume: bool,
    memory: Option<f64>,
) -> ExitCode {
    let sc = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let out_dir = out.unwrap_or_else(|| PathBuf::from(&sc.output_dir));
    // Before the admission's write probe, which would blame --out.
    if resume && !out_dir.is_dir() {
        err!(
            "error: --resume: {} {} (give the output directory of the run to continue)",
            out_dir.display(),
            if out_dir.exists() {
                "is not a directory"
            } else {
                "does not exist"
            }
        );
        return ExitCode::from(2);
    }
    // Before --force removes anything: a refused scene leaves the directory as it was.
    if let Err(e) = sph_diffusion::plan::admit(&sc, &out_dir, memory) {
        err!("error: {e}");
        return ExitCode::from(2);
    }
    // Nothing to resume is a bad flag, not a failed run (and no failure message about
    // snapshots in a directory that may not exist).
    let checkpoint = sph_diffusion::run::checkpoint_path(&sc, &out_dir);
    if resume && !checkpoint.is_file() {
        // Name the checkpoints that are there (a renamed scene looks for another name), and
        // how to start over where only this scene's leftovers are.
        let others: Vec<String> = std::fs::read_dir(&out_dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| n.ends_with(".checkpoint"))
            .collect();
        let hint = if !others.is_empty() {
            format!(
                "; {} holds {}: a checkpoint of a scene named otherwise (the name = key names it)",
                out_dir.display(),
                others.join(", ")
            )
        } else if sph_diffusion::run::earlier_outputs(&sc, &out_dir).is_empty() {
            " (run without --resume to start)".to_string()
        } else {
            " (the run stopped before its first checkpoint: start it afresh with --force)"
                .to_string()
        };
        err!(
            "error: --resume: no checkpoint {} to resume from{hint}",
            checkpoint.display()
        );
        return ExitCode::from(2);
    }
    if resume {
        // A finished run is left as it is: resuming it again would rewrite its summary with
        // the timings of a process that took no step.
        if let Ok(cp) = sph_diffusion::checkpoint::Checkpoint::read(&checkpoint) {
            let (fingerprint, _) = sph_diffusion::checkpoint::identity(&sc);
            // Only with its series whole: one that lost its .pvd or a snapshot goes on to
            // the run, which refuses it (a damaged finished run read as complete).
            let whole = sph_diffusion::run::resumable_series(&sc, &out_dir, cp.time).is_ok();
            if cp.fingerprint == fingerprint
                && cp.time >= sc.t_end * (1.0 - 1e-14)
                // A t_end before the checkpoint is refused by the run, not called complete.
                && cp.time <= sc.t_end * (1.0 + 1e-14)
                && out_dir.join("summary.json").is_file()
                && whole
            {
                out!(
                    "{}: already complete at t = {:e}, its end time; nothing to do (the snapshots and summary.json in {} are the finished run's)",
                    sc.name,
                    cp.time,
                    out_dir.display()
                );
                return ExitCode::SUCCESS;
            }
        }
    }
    // A file where the directory should be is named as such (--force cannot help).
    if out_dir.exists() && !out_dir.is_dir() {
        err!(
            "error: the output directory {} is a file, not a directory; give another --out or output.dir",
            out_dir.display()
        );
        return ExitCode::from(2);
    }
    if !resume
        && out_dir.exists()
        && std::fs::read_dir(&out_dir)
            .map(|mut d| d.next().is_some())
            .unwrap_or(true)
        && !force
    {
        // Name what is there when it is hidden: a run killed inside its first write leaves
        // only `.NAME.tmp`, and `ls` shows an empty directory.
        let own = sph_diffusion::run::earlier_outputs(&sc, &out_dir);
        let hidden: Vec<String> = own
            .iter()
            .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().to_string()))
            .filter(|n| n.starts_with('.'))
            .collect();
        let what = if hidden.is_empty() {
            String::new()
        } else {
            format!(
                " (it holds {}, left by an interrupted write of this scene)",
                hidden.join(", ")
            )
        };
        let resumable = if checkpoint.is_file() {
            format!(
                ", or --resume to continue the run whose checkpoint {} is there",
                checkpoint.display()
            )
        } else {
            String::new()
        };
        err!(
            "error: output directory {} exists and is not empty{what}; pass --force to overwrite it{resumable}",
            out_dir.display()
        );
        return ExitCode::from(2);
    }
    // One run writes a directory at a time: a --force or --resume while another run is
    // alive there deleted or overwrote its files mid-write. The directory is made here so
    // that its lock is held from the start, and removed again if the run leaves it empty.
    let created = !out_dir.exists();
    // The outermost of the directories made here (output.dir's default is out/NAME).
    let made_from = out_dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .last()
        .map(std::path::Path::to_path_buf);
    if created {
        if let Err(e) = std::fs::create_dir_all(&out_dir) {
            err!("error: cannot create {}: {e}", out_dir.display());
            return ExitCode::from(1);
        }
    }
    let _lock = match lock_directory(&out_dir) {
        Ok(lock) => lock,
        Err(why) => {
            err!("error: {why}");
            return ExitCode::from(2);
        }
    };
    if force && !resume {
        // The run removes this scene's earlier outputs (and nothing else) before its first
        // snapshot, so the new .pvd never sits beside stale snapshots of a longer run. What
        // is not this scene's stays: said, so a second .pvd beside the new one is not taken
        // for this run's.
        let own = sph_diffusion::run::earlier_outputs(&sc, &out_dir);
        let mut left: Vec<String> = std::fs::read_dir(&out_dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| !own.contains(&e.path()))
            .map(|e| e.file_name().to_string_lossy().to_string())
            .collect();
        if !left.is_empty() {
            left.sort();
            let shown = left.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
            let more = if left.len() > 5 {
                format!(" and {} more", left.len() - 5)
            } else {
                String::new()
            };
            err!(
                "warning: --force replaces this scene's earlier outputs only; {} also holds {shown}{more}, which this run neither writes nor lists",
                out_dir.display()
            );
        }
    }
    let terminal = std::io::stderr().is_terminal();
    let bar = terminal.then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:40} {percent:>3}% t = {msg} [{elapsed_precise} < {eta_precise}]",
            )
            .expect("template"),
        );
        b
    });
    let mut last_log = Instant::now();
    let mut last_fraction = 0.0;
    let mut first = true;
    let mut progress = |p: &Progress| {
        let fraction = p.time / p.t_end;
        if let Some(b) = &bar {
            if first {
                // The bar's clock (and its ETA) start with the first step, not with the setup.
                b.reset();
                first = false;
            }
            b.set_position((fraction * 1000.0) as u64);
            b.set_message(format!("{:.4e} step {} dt {:.3e}", p.time, p.steps, p.dt));
        } else if fraction - last_fraction >= 0.1
            || last_log.elapsed().as_secs_f64() > 10.0
            || fraction >= 1.0
        {
            // Setup (particles, density, spectrum) is not stepping: the rate is measured over
            // the steps of this process alone, from the time they started at.
            let done = p.time - p.time_start;
            let eta = if done > 0.0 {
                p.stepping_wall * (p.t_end - p.time) / done
            } else {
                0.0
            };
            err!(
                "t = {:.4e} / {:.4e} ({:.0}%), step {}, dt {:.3e}, wall {:.1} s, eta {:.1} s",
                p.time,
                p.t_end,
                100.0 * fraction,
                p.steps,
                p.dt,
                p.wall,
                eta
            );
            last_log = Instant::now();
            last_fraction = fraction;
        }
    };
    let mut warn = |w: &str| err!("warning: {w}");
    // The first SIGINT or SIGTERM stops the run after its step, with a checkpoint of it; a
    // second stops the process at once (losing only what the checkpoint would have kept).
    static INTERRUPT: AtomicBool = AtomicBool::new(false);
    if let Err(e) = ctrlc::set_handler(|| {
        if INTERRUPT.swap(true, Ordering::SeqCst) {
            eprintln!("\nsecond interrupt: stopping at once; --resume continues from the last checkpoint (the last snapshot's), not this step");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: stopping after this step and writing its checkpoint (interrupt again to stop at once)");
    }) {
        err!("warning: cannot catch interrupts ({e}): an interrupted run resumes from its last snapshot");
    }
    let mut opts = RunOptions {
        out_dir: out_dir.clone(),
        max_steps,
        max_wall,
        progress: &mut progress,
        warn: &mut warn,
        resume,
        memory_limit: memory,
        interrupt: Some(&INTERRUPT),
        replace_earlier: force && !resume,
    };
    let result = run(&sc, &mut opts);
    if let (true, Some(outermost)) = (result.is_err(), &made_from) {
        // Made above for the lock: a run that wrote nothing leaves no empty directory
        // (remove_dir removes only an empty one), nor the parents made with it.
        for d in out_dir.ancestors() {
            if std::fs::remove_dir(d).is_err() || d == outermost.as_path() {
                break;
            }
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(s) => {
            out!(
                "{}: {} particles, {} steps, t = {:.6e}, wall {:.2} s",
                s.name,
                s.n_particles,
                s.steps,
                s.t_end,
                s.wall_seconds
            );
            let show = |x: Option<f64>| x.map_or("null".to_string(), |v| format!("{v:.4e}"));
            out!(
                "l1 {} l2 {} linf {} field_min {} field_max {} energy drift {}",
                show(s.l1),
                show(s.l2),
                show(s.linf),
                show(s.field_min),
                show(s.field_max),
                show(s.energy_rel_drift)
            );
            if let Some(e) = s.e_leak {
                out!("e_leak {e:.4e}");
            }
            if let Some(k) = s.kappa_ratio {
                out!("kappa_ratio {k:.4e}");
            }
            if let Some(f) = s.flux_ratio_max {
                let front = s
                    .front_radius
                    .map_or(String::new(), |r| format!(" front_radius {r:.4e}"));
                out!("flux_ratio_max {f:.4e}{front}");
            }
            out!(
                "wrote {} snapshots and summary.json to {}",
                s.snapshots,
                out_dir.display()
            );
            out!(
                "series {} (open in ParaView); checkpoint {}",
                sph_diffusion::run::pvd_path(&sc, &out_dir).display(),
                sph_diffusion::run::checkpoint_path(&sc, &out_dir).display()
            );
            if s.blown_up {
                // Finite, so the run went to its end, but no diffusion gets there: a CI gate on
                // the exit status must see it (the outputs show the growth).
                err!(
                    "error: the field blew up: its range over the run [{}, {}] is more than 10× as wide as at t = 0 (a growing mode; summary.json, whose blown_up is true, lists the run's warnings)",
                    show(s.field_min),
                    show(s.field_max)
                );
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        Err(sph_diffusion::Error::Scene(e)) => {
            err!("error: {e}");
            ExitCode::from(2)
        }
        Err(e @ sph_diffusion::Error::CheckpointMismatch { .. })
        | Err(e @ sph_diffusion::Error::CheckpointInvalid { .. })
        | Err(e @ sph_diffusion::Error::ResumeSeries(_))
        | Err(e @ sph_diffusion::Error::ResumePastEnd { .. }) => {
            // The checkpoint is left as it was: bad input (another scene), not a failed run.
            err!("error: --resume: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            err!("error: {e}");
            // Only where there are some: a run that failed before its first snapshot has
            // written nothing (not even its directory).
            let kept = sph_diffusion::run::earlier_outputs(&sc, &out_dir)
                .iter()
                .filter(|f| f.extension().is_some_and(|x| x == "vtu"))
                .count();
            let stopped = matches!(e, sph_diffusion::Error::Stopped { .. });

            if kept > 0 {
                err!(
                    "{kept} snapshot{} written before the {} {} kept in {}",
                    if kept == 1 { "" } else { "s" },
                    if stopped { "stop" } else { "failure" },
                    if kept == 1 { "is" } else { "are" },
                    out_dir.display()
                );
            }
            if stopped {
                err!(
                    "its checkpoint resumes it from there: sphdiff run {} --resume {}",
                    shell_word(path),
                    shell_word(&out_dir)
                );
            }
            if stopped && INTERRUPT.load(Ordering::SeqCst) {
                return ExitCode::from(130);
            }
            ExitCode::from(1)
        }
    }
}

/// `path` as one shell word: quoted where it holds anything but letters, digits and `/._-+`.
fn shell_word(path: &std::path::Path) -> String {
    let text = path.display().to_string();
    let plain = |c: char| c.is_alphanumeric() || "/._-+".contains(c);
    if !text.is_empty() && text.chars().all(plain) {
        text
    } else {
        format!("'{}'", text.replace('\'', r"'\''"))
    }
}

/// The lock on `dir` that this run holds while it writes there: `flock` on the directory
/// itself, so no lock file can go stale (the kernel releases it when the process ends, however
/// it ends). A file system without locks runs unlocked.
pub(crate) fn lock_directory(dir: &std::path::Path) -> Result<Option<std::fs::File>, String> {
    let Ok(handle) = std::fs::File::open(dir) else {
        return Ok(None);
    };
    match fs4::FileExt::try_lock(&handle) {
        Ok(()) => Ok(Some(handle)),
        Err(fs4::TryLockError::WouldBlock) => Err(format!(
            "{} is in use by another sphdiff run or verify (it holds the directory's lock): wait for it to end, or give another --out",
            dir.display()
        )),
        Err(fs4::TryLockError::Error(_)) => Ok(None),
    }
}
