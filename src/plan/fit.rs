//! Whether a problem's feature (a loop, a front) stays inside the periodic box: the exact
//! solutions and the loops' κ_⊥ measure are free-space ones, so a feature that reaches a box
//! face meets its periodic images, and the errors then measure that instead of the scheme.

use crate::problem::barenblatt;
use crate::scene::{ConductivitySpec, ProblemSpec, Scene};

/// The Gaussian profiles (loops, the radiation front's tanh edge) are taken to end 4 widths
/// out: exp(−8) = 3e-4 of the loop's amplitude, tanh(−4) within 7e-4 of the background.
const WIDTHS: f64 = 4.0;

/// The warning for a feature of `scene` that reaches past the nearest box face, if any.
pub(super) fn fit_warning(scene: &Scene) -> Option<String> {
    let lattice = &scene.lattice;
    let box_centre: [f64; 3] = std::array::from_fn(|i| 0.5 * (lattice.lo[i] + lattice.hi[i]));
    // The distance from `centre` to the nearest face over the first `axes` axes (negative
    // where the centre lies outside the box).
    let room = |centre: [f64; 3], axes: usize| {
        (0..axes)
            .map(|i| (centre[i] - lattice.lo[i]).min(lattice.hi[i] - centre[i]))
            .fold(f64::INFINITY, f64::min)
    };
    let front_at_end = |eta: f64, a: f64, b: f64| {
        barenblatt::front_radius(scene.t_end / scene.exact_rho_cv(), eta, a, b, scene.dim)
    };
    let eta = match scene.conductivity {
        ConductivitySpec::PorousMedium { eta } => Some(eta),
        _ => None,
    };
    let (what, key, reach, room, cure) = match scene.problem {
        ProblemSpec::Loops { r0, sigma } => (
            format!(
                "the loop (r0 + {WIDTHS}σ = {:.4e}, about the origin)",
                r0 + WIDTHS * sigma
            ),
            "initial.r0",
            r0 + WIDTHS * sigma,
            room([0.0; 3], 2),
            "widen the box or lower initial.r0",
        ),
        ProblemSpec::RadiationFront { r0, sigma, .. } => (
            format!(
                "the hot region (r0 + {WIDTHS}σ = {:.4e}, about the box centre)",
                r0 + WIDTHS * sigma
            ),
            "initial.r0",
            r0 + WIDTHS * sigma,
            room(box_centre, scene.dim),
            "widen the box or lower initial.r0",
        ),
        ProblemSpec::Barenblatt { a, b } => {
            let r = front_at_end(eta?, a, b);
            (
                format!("the front (r = {r:.4e} at t_end, about the origin)"),
                "time.t_end",
                r,
                room([0.0; 3], scene.dim),
                "widen the box or shorten time.t_end",
            )
        }
        ProblemSpec::DustDiffusion { epsilon0, r0 } => {
            let (a, b) = crate::scene::dust_barenblatt(epsilon0, r0, scene.dim);
            let r = front_at_end(eta?, a, b).max(r0);
            (
                format!("the front (r = {r:.4e} by t_end, about the box centre)"),
                "initial.r0 and time.t_end",
                r,
                room(box_centre, scene.dim),
                "widen the box, lower initial.r0 or shorten time.t_end",
            )
        }
        _ => return None,
    };
    // The loops and the Barenblatt solution are centred on the origin, which a box such as
    // [0, 2]² or [10, 12]² puts on a face or outside (a quarter loop, or a field of zeros).
    if room <= 0.0 {
        return Some(format!(
            "particles.box: {what} is centred on or outside the box's faces, so the field is cut there and meets its periodic images; centre the box on the origin"
        ));
    }
    (reach > room).then(|| {
        format!(
            "{key}: {what} reaches past the nearest box face ({room:.4e} from its centre): the box is periodic, so it meets its images there, where the free-space exact solution no longer holds; {cure}"
        )
    })
}
