//! Simulation configuration (serde names are the JSON interface of the Python binding).

use crate::error::DemError;
use serde::{Deserialize, Serialize};

/// Material of a particle type or of the walls (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialParams {
    /// Young's modulus E, Pa (> 0).
    pub youngs_modulus: f64,
    /// Poisson ratio nu, in (-1, 0.5).
    pub poisson_ratio: f64,
    /// Coefficient of restitution e, in (0, 1].
    pub restitution: f64,
    /// Coulomb friction coefficient mu >= 0.
    pub friction: f64,
    /// Rolling friction coefficient mu_r >= 0 (used by `cdt` and `epsd`).
    #[serde(default)]
    pub rolling_friction: f64,
    /// Density, kg/m^3 (> 0).
    pub density: f64,
    /// Rolling viscous damping ratio of `epsd` (LIGGGHTS `coefficientRollingViscousDamping`), >= 0.
    #[serde(default)]
    pub rolling_damping: f64,
}

impl MaterialParams {
    /// The grains of Table 1 of Bui et al. (2019), Water 11(7):1461, the paper gravelbed implements:
    /// E 5e6 Pa, nu 0.45, e 0.4, mu 0.35, rho 2350 kg/m^3, no rolling resistance.
    pub fn table1() -> Self {
        MaterialParams {
            youngs_modulus: 5e6,
            poisson_ratio: 0.45,
            restitution: 0.4,
            friction: 0.35,
            rolling_friction: 0.0,
            density: 2350.0,
            rolling_damping: 0.0,
        }
    }

    /// Check every field against its allowed range; `field` prefixes the field names.
    pub fn validate(&self, field: &str) -> Result<(), DemError> {
        let f = |name: &str| format!("{field}.{name}");
        if !(self.youngs_modulus.is_finite() && self.youngs_modulus > 0.0) {
            return Err(DemError::config(
                f("youngs_modulus"),
                format!("must be > 0 Pa and finite, got {}", self.youngs_modulus),
            ));
        }
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(DemError::config(
                f("poisson_ratio"),
                format!("must be in (-1, 0.5), got {}", self.poisson_ratio),
            ));
        }
        if !(self.restitution > 0.0 && self.restitution <= 1.0) {
            return Err(DemError::config(
                f("restitution"),
                format!("must be in (0, 1], got {}", self.restitution),
            ));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(DemError::config(
                f("friction"),
                format!("must be >= 0, got {}", self.friction),
            ));
        }
        if !(self.rolling_friction.is_finite() && self.rolling_friction >= 0.0) {
            return Err(DemError::config(
                f("rolling_friction"),
                format!("must be >= 0, got {}", self.rolling_friction),
            ));
        }
        if !(self.rolling_damping.is_finite() && self.rolling_damping >= 0.0) {
            return Err(DemError::config(
                f("rolling_damping"),
                format!("must be >= 0, got {}", self.rolling_damping),
            ));
        }
        if !(self.density.is_finite() && self.density > 0.0) {
            return Err(DemError::config(
                f("density"),
                format!("must be > 0 kg/m^3, got {}", self.density),
            ));
        }
        Ok(())
    }
}

/// Rolling resistance model (LIGGGHTS `rolling_friction cdt | epsd`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RollingModel {
    /// No rolling resistance.
    #[default]
    None,
    /// Constant directional torque mu_r kn delta R* against the relative rotation.
    Cdt,
    /// Elastic-plastic spring-dashpot: kr = 2.25 kn mu_r^2 R*^2, torque capped at mu_r |Fn| R*.
    Epsd,
}

/// A coordinate axis (JSON `"x"`, `"y"`, `"z"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// 0, 1, 2 for x, y, z.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// The container: walls with the wall material (infinite radius and mass). Axis of a cylinder = z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Container {
    /// Axis-aligned box with 5 walls (open top) or 6; no walls on the `periodic` axes (x and/or
    /// y), where the box `[lo, hi)` is one period: positions wrap into it and contacts act across
    /// the seam (minimum image). A period must exceed 2 (d_max + skin) (checked when grains are
    /// added).
    Box {
        lo: [f64; 3],
        hi: [f64; 3],
        #[serde(default = "default_true")]
        open_top: bool,
        /// Periodic axes (any of x, y; z is refused), none by default.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        periodic: Vec<Axis>,
    },
    /// Vertical cylinder: inner side wall, bottom plane at `z_lo`, top plane at `z_hi` unless open.
    Cylinder {
        center: [f64; 2],
        radius: f64,
        z_lo: f64,
        z_hi: f64,
        #[serde(default = "default_true")]
        open_top: bool,
    },
}

fn default_true() -> bool {
    true
}

impl Container {
    /// Check the geometry.
    pub fn validate(&self) -> Result<(), DemError> {
        match self {
            Container::Box {
                lo, hi, periodic, ..
            } => {
                check_box("container", lo, hi)?;
                for (k, a) in periodic.iter().enumerate() {
                    if *a == Axis::Z {
                        return Err(DemError::config(
                            "container.periodic",
                            "allowed axes are x and y (z has the floor and the open top), got z",
                        ));
                    }
                    if periodic[..k].contains(a) {
                        return Err(DemError::config(
                            "container.periodic",
                            format!("axis {a:?} given twice; list each of x, y at most once"),
                        ));
                    }
                }
            }
            Container::Cylinder {
                center,
                radius,
                z_lo,
                z_hi,
                ..
            } => check_cylinder("container", center, *radius, *z_lo, *z_hi)?,
        }
        Ok(())
    }

    /// Period length per axis, m (0 on an axis that is not periodic).
    pub fn periods(&self) -> [f64; 3] {
        let mut p = [0.0; 3];
        if let Container::Box {
            lo, hi, periodic, ..
        } = self
        {
            for a in periodic {
                let d = a.index();
                p[d] = hi[d] - lo[d];
            }
        }
        p
    }

    /// True when some axis is periodic.
    pub fn is_periodic(&self) -> bool {
        matches!(self, Container::Box { periodic, .. } if !periodic.is_empty())
    }

    /// Lowest and highest z of the container.
    pub fn z_range(&self) -> (f64, f64) {
        match self {
            Container::Box { lo, hi, .. } => (lo[2], hi[2]),
            Container::Cylinder { z_lo, z_hi, .. } => (*z_lo, *z_hi),
        }
    }
}

/// An insertion region (not a wall).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Region {
    /// Axis-aligned box.
    Box { lo: [f64; 3], hi: [f64; 3] },
    /// Vertical cylinder.
    Cylinder {
        center: [f64; 2],
        radius: f64,
        z_lo: f64,
        z_hi: f64,
    },
}

impl Region {
    /// Check the geometry.
    pub fn validate(&self) -> Result<(), DemError> {
        match self {
            Region::Box { lo, hi } => check_box("region", lo, hi),
            Region::Cylinder {
                center,
                radius,
                z_lo,
                z_hi,
            } => check_cylinder("region", center, *radius, *z_lo, *z_hi),
        }
    }
}

/// The shape check shared by [`Container`] and [`Region`] boxes: finite `lo < hi` on every
/// axis (m); `what` ("container" or "region") prefixes the field name of the error.
fn check_box(what: &str, lo: &[f64; 3], hi: &[f64; 3]) -> Result<(), DemError> {
    for d in 0..3 {
        if !(lo[d].is_finite() && hi[d].is_finite() && lo[d] < hi[d]) {
            return Err(DemError::config(
                format!("{what}.lo/hi"),
                format!("need finite lo < hi on every axis, got lo = {lo:?}, hi = {hi:?}"),
            ));
        }
    }
    Ok(())
}

/// The shape check shared by [`Container`] and [`Region`] cylinders: radius > 0, finite
/// `z_lo < z_hi`, finite centre (m); `what` prefixes the field name of the error.
fn check_cylinder(
    what: &str,
    center: &[f64; 2],
    radius: f64,
    z_lo: f64,
    z_hi: f64,
) -> Result<(), DemError> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(DemError::config(
            format!("{what}.radius"),
            format!("must be > 0 m, got {radius}"),
        ));
    }
    if !(z_lo.is_finite() && z_hi.is_finite() && z_lo < z_hi) {
        return Err(DemError::config(
            format!("{what}.z_lo/z_hi"),
            format!("need finite z_lo < z_hi, got {z_lo}, {z_hi}"),
        ));
    }
    if !(center[0].is_finite() && center[1].is_finite()) {
        return Err(DemError::config(format!("{what}.center"), "must be finite"));
    }
    Ok(())
}

/// A still fluid filling the container (buoyancy, optional drag).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidParams {
    /// Fluid density, kg/m^3 (>= 0).
    pub density: f64,
    /// Dynamic viscosity, Pa s (> 0 when drag is on; water at 20 C: 1.0e-3).
    #[serde(default = "default_viscosity")]
    pub dynamic_viscosity: f64,
    /// Schiller–Naumann drag relative to the still fluid.
    #[serde(default)]
    pub drag: bool,
}

fn default_viscosity() -> f64 {
    1.0e-3
}

/// Sinusoidal vibration of all walls: offset = A sin(2 pi (t - t_start) / T) * axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vibration {
    /// Direction (normalised by the engine).
    pub axis: [f64; 3],
    /// Amplitude A, m (>= 0).
    pub amplitude: f64,
    /// Period T, s (> 0).
    pub period: f64,
}

impl Vibration {
    /// Check the values.
    pub fn validate(&self) -> Result<(), DemError> {
        let n = (self.axis[0].powi(2) + self.axis[1].powi(2) + self.axis[2].powi(2)).sqrt();
        if !(n.is_finite() && n > 0.0) {
            return Err(DemError::config(
                "vibration.axis",
                "must be a finite non-zero vector",
            ));
        }
        if !(self.amplitude.is_finite() && self.amplitude >= 0.0) {
            return Err(DemError::config(
                "vibration.amplitude",
                format!("must be >= 0 m, got {}", self.amplitude),
            ));
        }
        if !(self.period.is_finite() && self.period > 0.0) {
            return Err(DemError::config(
                "vibration.period",
                format!("must be > 0 s, got {}", self.period),
            ));
        }
        Ok(())
    }
}

/// Everything that defines a simulation apart from its particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Materials; a particle's `material` indexes this list.
    pub materials: Vec<MaterialParams>,
    /// Index into `materials` used for all walls.
    #[serde(default)]
    pub wall_material: usize,
    /// Rolling resistance model.
    #[serde(default)]
    pub rolling_model: RollingModel,
    /// The container.
    pub container: Container,
    /// Gravity, m/s^2.
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Optional still fluid.
    #[serde(default)]
    pub fluid: Option<FluidParams>,
    /// Time step, s.
    pub dt: f64,
    /// Seed of the random insertion.
    #[serde(default)]
    pub seed: u64,
    /// Clamp the normal force at >= 0 (LIGGGHTS `limitForce on`).
    #[serde(default)]
    pub limit_force: bool,
    /// Opt-in: blow-up if an overlap exceeds this fraction of min(Ri, Rj), in (0, 2] (2 = the
    /// smaller sphere entirely inside the larger). Off by default: soft grains of very unequal
    /// size legitimately exceed any fixed fraction (a 10 mm Table-1 grain, E 5 MPa, presses a
    /// 0.5 mm fine by about r_fine in LIGGGHTS too). The default safety test is the time
    /// resolution of every contact (`pipeline::contact_severity`), independent of the size ratio.
    #[serde(default)]
    pub max_overlap_fraction: Option<f64>,
    /// Verlet skin, m. `None`: 0.5 x the smallest radius present (see `pipeline`).
    #[serde(default)]
    pub skin: Option<f64>,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

impl SimConfig {
    /// Check every field.
    pub fn validate(&self) -> Result<(), DemError> {
        if self.materials.is_empty() {
            return Err(DemError::config(
                "materials",
                "at least one material is required",
            ));
        }
        for (k, m) in self.materials.iter().enumerate() {
            m.validate(&format!("materials[{k}]"))?;
        }
        if self.wall_material >= self.materials.len() {
            return Err(DemError::config(
                "wall_material",
                format!(
                    "must index `materials` (0..{}), got {}",
                    self.materials.len() - 1,
                    self.wall_material
                ),
            ));
        }
        self.container.validate()?;
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(DemError::config("gravity", "must be finite"));
        }
        if let Some(fl) = &self.fluid {
            if !(fl.density.is_finite() && fl.density >= 0.0) {
                return Err(DemError::config(
                    "fluid.density",
                    format!("must be >= 0 kg/m^3, got {}", fl.density),
                ));
            }
            if !(fl.dynamic_viscosity.is_finite() && fl.dynamic_viscosity > 0.0) {
                return Err(DemError::config(
                    "fluid.dynamic_viscosity",
                    format!("must be > 0 Pa s, got {}", fl.dynamic_viscosity),
                ));
            }
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(DemError::config(
                "dt",
                format!("must be > 0 s, got {}", self.dt),
            ));
        }
        if let Some(f) = self.max_overlap_fraction {
            if !(f > 0.0 && f <= 2.0) {
                return Err(DemError::config(
                    "max_overlap_fraction",
                    format!("must be in (0, 2], got {f}"),
                ));
            }
        }
        if let Some(s) = self.skin {
            if !(s.is_finite() && s > 0.0) {
                return Err(DemError::config("skin", format!("must be > 0 m, got {s}")));
            }
            let per = self.container.periods();
            for (d, &l) in per.iter().enumerate() {
                if l > 0.0 && l <= 2.0 * s {
                    return Err(DemError::config(
                        "container.periodic",
                        format!(
                            "period along {} is {l} m; it must exceed 2 (d_max + skin) > 2 skin = {} m",
                            ["x", "y", "z"][d],
                            2.0 * s
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
