//! The bench's output: the markdown table and the scaling exponents across sizes.

use super::{Row, Stage};

/// Least-squares slope of log t against log N per (stage, what) over the sizes timed.
pub fn scaling_exponents(rows: &[Row]) -> Vec<(Stage, String, f64)> {
    let mut keys: Vec<(Stage, String)> = Vec::new();
    for r in rows {
        let key = (
            r.stage,
            r.what.split(" (").next().unwrap_or(&r.what).to_string(),
        );
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    keys.into_iter()
        .filter_map(|(stage, what)| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.stage == stage && r.what.split(" (").next() == Some(what.as_str()))
                .filter(|r| r.fast.is_finite())
                .map(|r| ((r.n as f64).ln(), r.fast.ln()))
                .collect();
            (pts.len() >= 2).then(|| {
                let m = pts.len() as f64;
                let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
                let (mx, my) = (sx / m, sy / m);
                let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
                let den: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
                (stage, what, num / den)
            })
        })
        .collect()
}

/// The rows as a markdown table; `triad` (bytes/s, [`super::triad_bandwidth`]) and `peak`
/// (FLOP/s, [`super::flop_peak`]) give each stage's bandwidth and arithmetic as fractions
/// of the machine's.
pub fn table(rows: &[Row], triad: Option<f64>, peak: Option<f64>) -> String {
    let mut s = String::from(
        "| stage | what | N | pairs | fast s | particles/s | pairs/s | GFLOP/s (est., of peak) | GB/s (of triad) | reference s | fast/reference |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        if r.fast.is_nan() {
            s += &format!(
                "| {} | {} | {} | {} | – | | | | | | |\n",
                r.stage.as_str(),
                r.what,
                r.n,
                r.pairs
            );
            continue;
        }
        let gflops = r.flops_per_pair.map_or(String::new(), |f| {
            let rate = f * r.pairs as f64 / r.fast;
            match peak {
                Some(p) => format!("{:.1} ({:.0}%)", rate / 1e9, 100.0 * rate / p),
                None => format!("{:.1}", rate / 1e9),
            }
        });
        let bandwidth = r.bytes_per_pair.map_or(String::new(), |b| {
            let bw = b * r.pairs as f64 / r.fast;
            match triad {
                Some(t) => format!("{:.2} ({:.0}%)", bw / 1e9, 100.0 * bw / t),
                None => format!("{:.2}", bw / 1e9),
            }
        });
        let (reference, ratio) = match r.reference {
            Some(t) => (format!("{t:.3e}"), format!("{:.2}", t / r.fast)),
            None => (String::new(), String::new()),
        };
        s += &format!(
            "| {} | {} | {} | {} | {:.3e} | {:.3e} | {:.3e} | {gflops} | {bandwidth} | {reference} | {ratio} |\n",
            r.stage.as_str(),
            r.what,
            r.n,
            r.pairs,
            r.fast,
            r.n as f64 / r.fast,
            r.pairs as f64 / r.fast,
        );
    }
    s
}
