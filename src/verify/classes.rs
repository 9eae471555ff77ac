//! `neighbour_classes` (study 3, docs/theory.md §7): which neighbours of a perfect lattice lie inside the
//! support R h as h_fact changes, split by class — the number of non-zero Cartesian components
//! of r_ab (one: along an axis; two: in a coordinate plane; three: off every plane).
//!
//! The count is a step function of h_fact: a shell of radius |s| enters when R h(h_fact) = |s|,
//! i.e. at h_fact = h (ρ(h)/m)^(1/ν) with h = |s|/R (the h–ρ relation inverted, no solve). The
//! kind tabulates every (shell, class) with its entry h_fact, draws the exact steps (group
//! `counts`, one series per class and the total, against h_fact over the grid), and, at each
//! h_fact of `at`, counts the neighbours a second way — from the smoothing length solved there
//! — as `classN_hfact_X`, `total_hfact_X`, `steps_minus_direct_hfact_X` (table minus direct
//! count, 0 when both agree) and `state_minus_direct_hfact_X` (the count the lattice-sum state
//! reports minus the direct one). Params: lattice, kernel, hfact = [start, stop, step], at.

use super::measured::{Output, Series, Style, Table};
use super::params::{self, grid, numbers};
use super::Case;
use crate::lattice_sum::{lattice_density, lattice_state, lattice_vectors, volume_per_particle};

/// Components below this are zero: lattice vectors are sums of a few multiples of O(1) basis
/// vectors, so a true zero is exact to round-off.
const ZERO: f64 = 1e-9;

fn class(v: &[f64; 3]) -> usize {
    v.iter().filter(|c| c.abs() > ZERO).count()
}

/// One (shell, class) of the lattice: distance², class, multiplicity, entry h_fact.
struct Shell {
    r2: f64,
    class: usize,
    count: usize,
    entry: f64,
}

/// Runs the count.
pub fn run(case: &Case) -> Result<Output, String> {
    let lattice = params::lattice(case)?;
    let kernel = params::kernel(case)?;
    let hfacts = grid(case, "hfact")?;
    if hfacts[0] <= 0.0 {
        return Err(format!(
            "case `{}`: params.hfact must start above 0",
            case.name
        ));
    }
    let at = match case.params.get("at") {
        None => Vec::new(),
        Some(_) => numbers(case, "at")?,
    };
    let dim = lattice.dim();
    let radius = kernel.radius();
    let m = volume_per_particle(lattice, 1.0);
    let last = hfacts[hfacts.len() - 1];
    let h_max = lattice_state(kernel, lattice, 1.0, last).h;
    let mut vs = lattice_vectors(lattice, 1.0, radius * h_max * (1.0 + 1e-9));
    let norm2 = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    vs.sort_by(|a, b| norm2(a).total_cmp(&norm2(b)).then(class(a).cmp(&class(b))));
    let mut shells: Vec<Shell> = Vec::new();
    for v in &vs {
        let (r2, c) = (norm2(v), class(v));
        match shells.last_mut() {
            Some(s) if (s.r2 - r2).abs() < ZERO && s.class == c => s.count += 1,
            _ => {
                let h = r2.sqrt() / radius;
                let entry =
                    h * (lattice_density(kernel, lattice, 1.0, h) / m).powf(1.0 / dim as f64);
                shells.push(Shell {
                    r2,
                    class: c,
                    count: 1,
                    entry,
                });
            }
        }
    }
    let mut out = Output::default();
    // Exact steps: each series jumps at every entry h_fact of its class.
    let classes: Vec<usize> = (1..=dim).collect();
    for which in classes.iter().map(|&c| Some(c)).chain([None]) {
        let (mut x, mut y) = (vec![hfacts[0]], vec![0.0]);
        let mut n = shells
            .iter()
            .filter(|s| s.entry <= hfacts[0] && which.is_none_or(|c| s.class == c))
            .map(|s| s.count)
            .sum::<usize>() as f64;
        y[0] = n;
        for s in shells
            .iter()
            .filter(|s| s.entry > hfacts[0] && s.entry <= last)
        {
            if which.is_none_or(|c| s.class == c) {
                x.push(s.entry);
                y.push(n);
                n += s.count as f64;
                x.push(s.entry);
                y.push(n);
            }
        }
        x.push(last);
        y.push(n);
        let (label, key) = match which {
            Some(1) => ("one non-zero component (axes)".to_string(), "1".to_string()),
            Some(c) => (format!("{c} non-zero components"), c.to_string()),
            None => ("all neighbours".to_string(), "total".to_string()),
        };
        out.series
            .push(Series::new("counts", &label, &key, Style::Line, x, y));
    }
    for &hf in &at {
        let st = lattice_state(kernel, lattice, 1.0, hf);
        let inside = lattice_vectors(lattice, 1.0, radius * st.h);
        let mut total = 0;
        for &c in &classes {
            let k = inside.iter().filter(|v| class(v) == c).count();
            total += k;
            out.put(format!("class{c}_hfact_{hf}"), k as f64);
        }
        out.put(format!("total_hfact_{hf}"), total as f64);
        let steps: usize = shells
            .iter()
            .filter(|s| s.entry < hf)
            .map(|s| s.count)
            .sum();
        out.put(
            format!("steps_minus_direct_hfact_{hf}"),
            steps as f64 - total as f64,
        );
        out.put(
            format!("state_minus_direct_hfact_{hf}"),
            st.neighbours as f64 - total as f64,
        );
    }
    let mut cumulative = 0;
    let rows = shells
        .iter()
        .filter(|s| s.entry <= last)
        .map(|s| {
            cumulative += s.count;
            vec![
                format!("{:.4}", s.r2),
                s.class.to_string(),
                s.count.to_string(),
                format!("{:.4}", s.entry),
                cumulative.to_string(),
            ]
        })
        .collect();
    out.tables.push(Table {
        title: format!(
            "Neighbour shells of the {lattice} lattice entering the {kernel} support (R = {radius}) up to h_fact {last}"
        ),
        header: ["r_ab²/dx²", "non-zero components", "neighbours", "enters at h_fact", "total inside"]
            .map(String::from)
            .to_vec(),
        rows,
    });
    Ok(out)
}
