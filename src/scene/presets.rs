//! Problem presets (SPEC §6): each sets the default box, lattice, resolution, conductivity,
//! end time and initial field, and knows its exact solution.
//!
//! | preset | dims | box | K | t_end |
//! |---|---|---|---|---|
//! | sine | 1–3 | [0, 1]^ν | k = 1 (or any K) | 0.01 |
//! | slab | 1–3 | x ∈ [−1, 1], others [−0.25, 0.25] | κ b bᵀ, κ = 0.01, b at angle_deg | 10 |
//! | gaussian_pulse | 1–3 | [−1, 1]^ν | κ b bᵀ, κ = 0.01 | 1 |
//! | ring | 2 | [−1, 1]² | κ_∥ φ̂φ̂ᵀ, κ_∥ = 0.01, κ_⊥ = 0 | 200 |
//! | loops | 2 | [−1, 1]² | κ_∥ φ̂φ̂ᵀ, κ_∥ = 1, κ_⊥ = 0 | 1 |
//! | barenblatt | 1–3 | [−1, 1]^ν | η T, η = 1 | front from 0.3 to 0.8 |

use super::file::{ConductivitySection, InitialSection};
use super::{ConductivitySpec, Reporter, SceneError};
use crate::particles::{Lattice, PeriodicBox};
use crate::problem::{barenblatt, loops, pulse, ring, sine, slab};
use std::f64::consts::PI;

/// The presets a scene can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// Sine mode.
    Sine,
    /// AthenaPK angled step.
    Slab,
    /// Gaussian pulse along the field.
    GaussianPulse,
    /// Parrish & Stone ring.
    Ring,
    /// Perpendicular-leak loops.
    Loops,
    /// Porous-medium Barenblatt solution.
    Barenblatt,
    /// Initial field, K and (optionally) the exact solution from expressions or a file.
    Custom,
}

/// Every preset name, for messages.
pub const NAMES: &str = "sine, slab, gaussian_pulse, ring, loops, barenblatt, custom";

impl Preset {
    /// The preset for `name` in `dim` dimensions, or why not.
    pub fn for_problem(name: &str, dim: usize) -> Result<Preset, String> {
        if !(1..=3).contains(&dim) {
            return Err(format!("dim must be 1, 2 or 3, got {dim}"));
        }
        let p = match name {
            "sine" => Preset::Sine,
            "slab" => Preset::Slab,
            "gaussian_pulse" => Preset::GaussianPulse,
            "ring" => Preset::Ring,
            "loops" => Preset::Loops,
            "barenblatt" => Preset::Barenblatt,
            "custom" => Preset::Custom,
            _ => return Err(format!("unknown problem `{name}`; expected one of {NAMES}")),
        };
        if matches!(p, Preset::Ring | Preset::Loops) && dim != 2 {
            return Err(format!(
                "`{name}` is a 2D problem (the field loops in the x–y plane); set dim = 2"
            ));
        }
        Ok(p)
    }

    /// The preset's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Sine => "sine",
            Preset::Slab => "slab",
            Preset::GaussianPulse => "gaussian_pulse",
            Preset::Ring => "ring",
            Preset::Loops => "loops",
            Preset::Barenblatt => "barenblatt",
            Preset::Custom => "custom",
        }
    }

    /// Default lattice.
    pub fn lattice(self, dim: usize) -> Lattice {
        [Lattice::Line, Lattice::Square, Lattice::Cubic][dim - 1]
    }

    /// Default particles along x.
    pub fn n(self, dim: usize) -> usize {
        match (self, dim) {
            (_, 1) => 128,
            (Preset::Sine, 3) | (Preset::GaussianPulse, 3) | (Preset::Barenblatt, 3) => 24,
            (Preset::Slab, 3) => 48,
            _ => 64,
        }
    }

    /// Default box.
    pub fn domain(self, dim: usize) -> Vec<[f64; 2]> {
        match self {
            Preset::Sine => vec![[0.0, 1.0]; dim],
            Preset::Slab => {
                let mut b = vec![[-0.25, 0.25]; dim];
                b[0] = [-1.0, 1.0];
                b
            }
            _ => vec![[-1.0, 1.0]; dim],
        }
    }

    /// Default end time.
    pub fn t_end(self, dim: usize) -> f64 {
        match self {
            Preset::Sine => 0.01,
            Preset::Slab => 10.0,
            Preset::GaussianPulse | Preset::Loops => 1.0,
            Preset::Ring => 200.0,
            Preset::Custom => 1.0,
            Preset::Barenblatt => {
                let nu = dim as f64;
                (0.8f64.powf(nu + 2.0) - 0.3f64.powf(nu + 2.0)) / (2.0 * (nu + 2.0))
            }
        }
    }

    /// The conductivity when the scene gives neither `k` nor `tensor`.
    pub(crate) fn conductivity(
        self,
        c: &ConductivitySection,
        r: &Reporter,
    ) -> Result<ConductivitySpec, SceneError> {
        let nonneg = |key: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(r.err(
                    "conductivity",
                    key,
                    format!("must be finite and ≥ 0, got {v}"),
                ))
            }
        };
        if self == Preset::Custom {
            if let Some(e) = &c.k_expression {
                let expr = crate::expr::Expr::parse(e, false)
                    .map_err(|err| r.err("conductivity", "k_expression", err.to_string()))?;
                return Ok(ConductivitySpec::Expression(expr));
            }
            if let Some(rows) = &c.tensor_expression {
                let mut parsed = Vec::new();
                for row in rows {
                    let mut out = Vec::new();
                    for e in row {
                        out.push(crate::expr::Expr::parse(e, false).map_err(|err| {
                            r.err("conductivity", "tensor_expression", format!("`{e}`: {err}"))
                        })?);
                    }
                    parsed.push(out);
                }
                return Ok(ConductivitySpec::TensorExpression(parsed));
            }
            if c.kappa_parallel.is_none() {
                return Ok(ConductivitySpec::Isotropic(1.0));
            }
        } else if c.k_expression.is_some() || c.tensor_expression.is_some() {
            let key = if c.k_expression.is_some() {
                "k_expression"
            } else {
                "tensor_expression"
            };
            return Err(r.err(
                "conductivity",
                key,
                "expressions are for `custom` scenes; presets define their own K",
            ));
        }
        let (kpar_default, kperp_default) = match self {
            Preset::Sine | Preset::Custom => (1.0, 1.0),
            Preset::Slab | Preset::GaussianPulse | Preset::Ring => (0.01, 0.0),
            Preset::Loops => (1.0, 0.0),
            Preset::Barenblatt => {
                let eta = nonneg("eta", c.eta.unwrap_or(1.0))?;
                return Ok(ConductivitySpec::PorousMedium { eta });
            }
        };
        let kappa_parallel = nonneg("kappa_parallel", c.kappa_parallel.unwrap_or(kpar_default))?;
        let kappa_perp = nonneg("kappa_perp", c.kappa_perp.unwrap_or(kperp_default))?;
        if matches!(self, Preset::Ring | Preset::Loops) {
            if c.angle_deg.is_some() {
                return Err(r.err(
                    "conductivity",
                    "angle_deg",
                    "the ring and loops follow b = φ̂; no angle applies",
                ));
            }
            return Ok(ConductivitySpec::Azimuthal {
                kappa_parallel,
                kappa_perp,
            });
        }
        let angle_deg = c.angle_deg.unwrap_or(0.0);
        if !angle_deg.is_finite() {
            return Err(r.err("conductivity", "angle_deg", "must be finite"));
        }
        Ok(ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            angle_deg,
        })
    }

    /// The preset's initial-field parameters, validated.
    pub(crate) fn problem(
        self,
        i: &InitialSection,
        k: &ConductivitySpec,
        dim: usize,
        r: &Reporter,
    ) -> Result<Problem, SceneError> {
        if self != Preset::Custom && (i.expression.is_some() || i.exact.is_some()) {
            let key = if i.expression.is_some() {
                "expression"
            } else {
                "exact"
            };
            return Err(r.err("initial", key, "expressions are for `custom` scenes"));
        }
        let unused = |key: &str, given: bool| {
            if given {
                Err(r.err(
                    "initial",
                    key,
                    format!("is not a parameter of `{}`", self.as_str()),
                ))
            } else {
                Ok(())
            }
        };
        let positive = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(r.err(
                    "initial",
                    key,
                    format!("must be a positive finite number, got {v}"),
                ))
            }
        };
        match self {
            Preset::Sine => {
                unused("sigma", i.sigma.is_some())?;
                unused("r0", i.r0.is_some())?;
                let wave = i.wave.clone().unwrap_or_else(|| vec![1; dim]);
                if wave.len() != dim || wave.iter().all(|&w| w == 0) {
                    return Err(r.err(
                        "initial",
                        "wave",
                        format!("needs {dim} whole numbers, not all zero"),
                    ));
                }
                let mut w = [0i64; 3];
                w[..dim].copy_from_slice(&wave);
                let product = match i.form.as_deref().unwrap_or("plane") {
                    "plane" => false,
                    "product" => true,
                    o => {
                        return Err(r.err(
                            "initial",
                            "form",
                            format!("unknown form `{o}`; expected plane or product"),
                        ))
                    }
                };
                if product {
                    let t = k.tensor(dim);
                    if t[3] != 0.0 || t[4] != 0.0 || t[5] != 0.0 {
                        return Err(r.err("initial", "form", "product modes are exact only for a diagonal K; use form = \"plane\" or a diagonal tensor"));
                    }
                }
                Ok(Problem::Sine {
                    mean: i.mean.unwrap_or(1.0),
                    amplitude: i.amplitude.unwrap_or(1.0),
                    wave: w,
                    product,
                })
            }
            Preset::Slab => {
                for (key, given) in [
                    ("mean", i.mean.is_some()),
                    ("amplitude", i.amplitude.is_some()),
                    ("wave", i.wave.is_some()),
                    ("sigma", i.sigma.is_some()),
                ] {
                    unused(key, given)?;
                }
                Ok(Problem::Slab)
            }
            Preset::GaussianPulse => {
                if let ConductivitySpec::FieldAligned { kappa_perp, .. } = k {
                    if *kappa_perp != 0.0 {
                        return Err(r.err(
                            "conductivity",
                            "kappa_perp",
                            "the gaussian_pulse exact solution needs kappa_perp = 0",
                        ));
                    }
                } else {
                    return Err(r.err(
                        "conductivity",
                        "tensor",
                        "gaussian_pulse needs a field-aligned K (kappa_parallel, angle_deg)",
                    ));
                }
                Ok(Problem::GaussianPulse {
                    mean: i.mean.unwrap_or(1.0),
                    amplitude: i.amplitude.unwrap_or(1.0),
                    sigma: positive("sigma", i.sigma.unwrap_or(0.2))?,
                })
            }
            Preset::Ring => {
                for (key, given) in [
                    ("mean", i.mean.is_some()),
                    ("amplitude", i.amplitude.is_some()),
                    ("sigma", i.sigma.is_some()),
                ] {
                    unused(key, given)?;
                }
                Ok(Problem::Ring)
            }
            Preset::Loops => Ok(Problem::Loops {
                r0: positive("r0", i.r0.unwrap_or(0.5))?,
                sigma: positive("sigma", i.sigma.unwrap_or(0.1))?,
            }),
            Preset::Custom => {
                let parse = |key: &str,
                             text: &Option<String>,
                             allow_t: bool|
                 -> Result<Option<crate::expr::Expr>, SceneError> {
                    text.as_ref()
                        .map(|e| {
                            crate::expr::Expr::parse(e, allow_t)
                                .map_err(|err| r.err("initial", key, err.to_string()))
                        })
                        .transpose()
                };
                Ok(Problem::Custom {
                    initial: parse("expression", &i.expression, false)?,
                    exact: parse("exact", &i.exact, true)?,
                })
            }
            Preset::Barenblatt => {
                let nu = dim as f64;
                Ok(Problem::Barenblatt {
                    a: positive("a", i.a.unwrap_or(1.0))?,
                    b: positive("b", i.b.unwrap_or(0.3f64.powf(nu + 2.0)))?,
                })
            }
        }
    }
}

impl ConductivitySpec {
    /// The constant tensor this spec gives (the ring and K(T) vary: they return K at b = x̂,
    /// T = 1, used only for checks on the tensor's form).
    pub fn tensor(&self, dim: usize) -> crate::conductivity::Sym3 {
        use crate::conductivity::{field_aligned, isotropic_tensor};
        match *self {
            ConductivitySpec::Isotropic(k) => isotropic_tensor(k, dim),
            ConductivitySpec::Tensor(t) => t,
            ConductivitySpec::FieldAligned {
                kappa_parallel,
                kappa_perp,
                angle_deg,
            } => field_aligned(kappa_parallel, kappa_perp, direction(angle_deg, dim), dim),
            ConductivitySpec::Azimuthal {
                kappa_parallel,
                kappa_perp,
            } => field_aligned(kappa_parallel, kappa_perp, [1.0, 0.0, 0.0], dim),
            ConductivitySpec::PorousMedium { eta } => isotropic_tensor(eta, dim),
            // Varying fields: their value at the origin stands in where one tensor is asked for.
            ConductivitySpec::Expression(ref e) => isotropic_tensor(e.eval([0.0; 3], 0.0), dim),
            ConductivitySpec::TensorExpression(ref m) => {
                let at = |i: usize, j: usize| {
                    if i < m.len() && j < m[i].len() {
                        m[i][j].eval([0.0; 3], 0.0)
                    } else {
                        0.0
                    }
                };
                [at(0, 0), at(1, 1), at(2, 2), at(0, 1), at(0, 2), at(1, 2)]
            }
        }
    }
}

/// Unit vector at `angle_deg` from x in the x–y plane (x̂ in 1D).
pub fn direction(angle_deg: f64, dim: usize) -> [f64; 3] {
    if dim == 1 {
        return [1.0, 0.0, 0.0];
    }
    let (s, c) = angle_deg.to_radians().sin_cos();
    [c, s, 0.0]
}

/// A preset with its parameters resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// T = mean + A sin(k·x) (plane) or mean + A Π sin(k_i x_i) (product).
    Sine {
        /// Mean.
        mean: f64,
        /// Amplitude.
        amplitude: f64,
        /// Whole waves per box length.
        wave: [i64; 3],
        /// Product form.
        product: bool,
    },
    /// The angled slab.
    Slab,
    /// Gaussian pulse.
    GaussianPulse {
        /// Background.
        mean: f64,
        /// Peak above background.
        amplitude: f64,
        /// Width.
        sigma: f64,
    },
    /// The ring.
    Ring,
    /// The loops.
    Loops {
        /// Radius of the loop.
        r0: f64,
        /// Width.
        sigma: f64,
    },
    /// Barenblatt.
    Barenblatt {
        /// A.
        a: f64,
        /// B = s(0).
        b: f64,
    },
    /// From expressions (or the particle file's T column).
    Custom {
        /// T(x) at t = 0 (None when the particle file gives T).
        initial: Option<crate::expr::Expr>,
        /// T(x, t), if known.
        exact: Option<crate::expr::Expr>,
    },
}

impl Problem {
    /// The preset name.
    pub fn name(&self) -> &'static str {
        match self {
            Problem::Sine { .. } => "sine",
            Problem::Slab => "slab",
            Problem::GaussianPulse { .. } => "gaussian_pulse",
            Problem::Ring => "ring",
            Problem::Loops { .. } => "loops",
            Problem::Barenblatt { .. } => "barenblatt",
            Problem::Custom { .. } => "custom",
        }
    }

    /// T at t = 0.
    pub fn initial(
        &self,
        x: [f64; 3],
        domain: &PeriodicBox,
        k: &ConductivitySpec,
        rho_cv: f64,
    ) -> f64 {
        match self {
            Problem::Slab => slab::initial(x[0]),
            Problem::Ring => ring::initial(x),
            Problem::Loops { r0, sigma } => loops::initial(x, *r0, *sigma),
            // A particle file's T column replaces this (see run.rs); NaN marks "not given".
            Problem::Custom { initial, .. } => {
                initial.as_ref().map_or(f64::NAN, |e| e.eval(x, 0.0))
            }
            _ => self
                .exact(x, 0.0, domain, k, rho_cv)
                .expect("every other preset has an exact solution"),
        }
    }

    /// The exact solution at time `t`, where the preset has one.
    pub fn exact(
        &self,
        x: [f64; 3],
        t: f64,
        domain: &PeriodicBox,
        k: &ConductivitySpec,
        rho_cv: f64,
    ) -> Option<f64> {
        let dim = domain.dim;
        Some(match *self {
            Problem::Custom { ref exact, .. } => exact.as_ref()?.eval(x, t),
            Problem::Sine {
                mean,
                amplitude,
                wave,
                product,
            } => {
                let mut kv = [0.0; 3];
                for i in 0..dim {
                    kv[i] = 2.0 * PI * wave[i] as f64 / domain.len[i];
                }
                let kt = k.tensor(dim);
                if product {
                    sine::exact_product(
                        x,
                        t,
                        mean,
                        amplitude,
                        kv,
                        [kt[0], kt[1], kt[2]],
                        rho_cv,
                        dim,
                    )
                } else {
                    sine::exact(x, t, mean, amplitude, kv, &kt, rho_cv)
                }
            }
            Problem::Slab => {
                let (kappa, angle) = match *k {
                    ConductivitySpec::FieldAligned {
                        kappa_parallel,
                        angle_deg,
                        ..
                    } => (kappa_parallel, angle_deg),
                    ConductivitySpec::Isotropic(k) => (k, 0.0),
                    _ => return None,
                };
                let theta = if dim == 1 { 0.0 } else { angle.to_radians() };
                slab::exact(x[0], t / rho_cv, kappa, theta)
            }
            Problem::GaussianPulse {
                mean,
                amplitude,
                sigma,
            } => {
                let (kappa, angle) = match *k {
                    ConductivitySpec::FieldAligned {
                        kappa_parallel,
                        angle_deg,
                        ..
                    } => (kappa_parallel, angle_deg),
                    _ => return None,
                };
                pulse::exact(
                    x,
                    t / rho_cv,
                    mean,
                    amplitude,
                    sigma,
                    kappa,
                    direction(angle, dim),
                    domain.lo,
                    domain.len,
                    dim,
                )
            }
            Problem::Ring => {
                let kappa = match *k {
                    ConductivitySpec::Azimuthal {
                        kappa_parallel,
                        kappa_perp: 0.0,
                    } => kappa_parallel,
                    _ => return None,
                };
                ring::exact(x, t / rho_cv, kappa)
            }
            Problem::Loops { r0, sigma } => match *k {
                ConductivitySpec::Azimuthal {
                    kappa_perp: 0.0, ..
                } => loops::initial(x, r0, sigma),
                _ => return None,
            },
            Problem::Barenblatt { a, b } => {
                let eta = match *k {
                    ConductivitySpec::PorousMedium { eta } => eta,
                    _ => return None,
                };
                let r = (0..dim).map(|i| x[i] * x[i]).sum::<f64>().sqrt();
                barenblatt::exact(r, t / rho_cv, eta, a, b, dim)
            }
        })
    }

    /// The field errors are measured against at `t`: the exact solution, except for the ring,
    /// whose errors are against the grid studies' step reference (SPEC §6.4).
    pub fn error_reference(
        &self,
        x: [f64; 3],
        t: f64,
        domain: &PeriodicBox,
        k: &ConductivitySpec,
        rho_cv: f64,
    ) -> Option<f64> {
        match self {
            Problem::Ring => Some(ring::late_time_reference(x)),
            _ => self.exact(x, t, domain, k, rho_cv),
        }
    }
}

/// A commented scene for `problem` in `dim` dimensions with the preset's defaults written out
/// (what `sphdiff new` prints).
pub fn template(problem: &str, dim: usize) -> Result<String, String> {
    let p = Preset::for_problem(problem, dim)?;
    let b = p.domain(dim);
    let box_s: Vec<String> = b
        .iter()
        .map(|[lo, hi]| format!("[{lo:?}, {hi:?}]"))
        .collect();
    let (kpar, kperp, extra_k) = match p {
        Preset::Sine => (
            "1.0",
            "1.0",
            "# tensor = [[1.0, 0.2], [0.2, 0.5]]   # a general constant K instead\n",
        ),
        Preset::Slab | Preset::GaussianPulse => ("0.01", "0.0", ""),
        Preset::Ring => ("0.01", "0.0", ""),
        Preset::Loops => ("1.0", "0.0", ""),
        Preset::Custom => (
            "",
            "",
            "k = 1.0                       # or one of:\n\
             # k_expression = \"1 + 0.5 * sin(2 * pi * x)\"        # isotropic k(x, y, z, r)\n\
             # tensor_expression = [[\"1\", \"0\"], [\"0\", \"0.1\"]]  # K(x, y, z, r), symmetric PSD everywhere\n",
        ),
        Preset::Barenblatt => (
            "",
            "",
            "eta = 1.0                     # K = eta * max(T, 0) (porous medium)\n",
        ),
    };
    let mut k = String::new();
    if !kpar.is_empty() {
        k.push_str(&format!("kappa_parallel = {kpar}\nkappa_perp = {kperp}\n"));
        if !matches!(p, Preset::Ring | Preset::Loops) && dim > 1 {
            k.push_str("angle_deg = 0.0               # field direction in the x–y plane\n");
        }
    }
    k.push_str(extra_k);
    k.push_str("# artificial_conductivity = { alpha = 1.0, v_sig = 1.0 }   # off unless given\n");
    let initial = match p {
        Preset::Sine => format!(
            "mean = 1.0\namplitude = 1.0\nwave = {:?}                # whole waves per box length along each axis\nform = \"plane\"               # plane: sin(k·x) (exact for any K) | product (diagonal K)\n",
            vec![1; dim]
        ),
        Preset::GaussianPulse => "mean = 1.0\namplitude = 1.0\nsigma = 0.2\n".into(),
        Preset::Loops => "r0 = 0.5\nsigma = 0.1\n".into(),
        Preset::Barenblatt => format!("a = 1.0\nb = {:?}    # s(0): the initial front is at r = sqrt(a) b^(1/(dim+2))\n", 0.3f64.powi(dim as i32 + 2)),
        Preset::Slab | Preset::Ring => "# this preset has no initial-field parameters\n".into(),
        Preset::Custom => "expression = \"1 + exp(-r^2 / 0.02)\"   # T(x, y, z, r) at t = 0; functions: sin cos tan asin acos atan\n\
                           # sinh cosh tanh exp log sqrt abs floor step atan2 min max pow; constants pi, e\n\
                           # exact = \"...\"                       # T(x, y, z, r, t), if known: errors are then reported\n\
                           # (or [particles] file = \"particles.txt\" with columns x [y [z]] m [T], and a box)\n"
            .into(),
    };
    let t_end = p.t_end(dim);
    let lattice = p.lattice(dim);
    Ok(format!(
        "# sphdiff scene: {name} in {dim}D. Every key but name, dim and problem is optional;\n\
         # the values below are the preset's defaults.\n\
         name = \"{name}_{dim}d\"\n\
         dim = {dim}\n\
         problem = \"{name}\"\n\n\
         [particles]\n\
         lattice = \"{lattice}\"            # line | square | hexagonal | cubic | close_packed\n\
         n = {n}                        # particles along the first axis\n\
         jitter = 0.0                  # fraction of the spacing, seeded\n\
         seed = 1\n\
         box = [{boxes}]\n\n\
         [physics]\n\
         rho0 = 1.0                    # target density; masses follow from it and the lattice\n\
         c_v = 1.0                     # u = c_v T\n\n\
         [kernel]\n\
         name = \"m4\"                   # m4 | m5 | m6 | wendland_c2 | wendland_c4 | wendland_c6 | gaussian\n\
         hfact = 1.2\n\n\
         [operator]\n\
         name = \"two_first_derivatives\"  # brookshaw | espanol_revenga | direct_second_derivative | two_first_derivatives\n\
         path = \"fast\"                 # fast | reference\n\
         monotone = false              # true: flux-limited 2FD, no new extrema (explicit euler or rk2)\n\
         # limiter_passes = 2          # with monotone: 2 keeps smooth fields as 2FD, 1 clips more noise\n\n\
         [conductivity]\n{k}\n\
         [initial]\n{initial}\n\
         [time]\n\
         stepper = \"explicit\"          # explicit | rkl2 | implicit\n\
         integrator = \"rk2\"            # euler | rk2 (explicit stepper)\n\
         t_end = {t_end:?}\n\
         safety = 0.9                  # fraction of the stable step\n\
         # dt = 1e-3                   # fixed step (explicit), super-step (rkl2); required for implicit\n\n\
         [output]\n\
         dir = \"out/{name}_{dim}d\"\n\
         every = {every:?}                # simulated time between snapshots\n",
        name = p.as_str(),
        n = p.n(dim),
        boxes = box_s.join(", "),
        every = t_end / 4.0,
    ))
}
