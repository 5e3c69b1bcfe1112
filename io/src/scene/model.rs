//! The scene file's data model: what `serde` reads from TOML, before validation.
//!
//! Every struct denies unknown keys. Alternatives (materials, shapes, time functions, solvers…)
//! are *externally tagged*: the variant is the single key of a table, e.g.
//! `geometry = { sphere = { centre = [0, 0, 0], radius = 0.5 } }` or the header
//! `[materials.soil.drucker_prager]`. This keeps every error's key path exact
//! (`bodies.ball.geometry.sphere.radius`), which internally tagged enums cannot.
//!
//! Units are SI throughout (m, kg, s, Pa, J/kg, rad); `docs/scene-format.md` gives each key's
//! unit and meaning.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::marker::PhantomData;

/// The only schema version this program reads.
pub const SCHEMA_VERSION: u32 = 1;

/// A table whose keys are names, kept in document order (body ids follow the file).
#[derive(Clone, Debug, PartialEq)]
pub struct Named<V>(pub Vec<(String, V)>);

impl<V> Default for Named<V> {
    fn default() -> Self {
        Named(Vec::new())
    }
}

impl<V> Named<V> {
    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Option<&V> {
        self.0.iter().find(|(k, _)| k == name).map(|(_, v)| v)
    }
    /// Index of the entry called `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.0.iter().position(|(k, _)| k == name)
    }
    /// Entries in document order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &V)> {
        self.0.iter().map(|(k, v)| (k.as_str(), v))
    }
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.0.len()
    }
    /// True when there is no entry.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for Named<V> {
    fn deserialize<De: serde::Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        struct Visit<V>(PhantomData<V>);
        impl<'de, V: Deserialize<'de>> serde::de::Visitor<'de> for Visit<V> {
            type Value = Named<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table of named entries")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Named<V>, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = a.next_entry::<String, V>()? {
                    out.push((k, v));
                }
                Ok(Named(out))
            }
        }
        d.deserialize_map(Visit(PhantomData))
    }
}

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Schema version; must equal [`SCHEMA_VERSION`].
    pub schema: u32,
    /// Short name (letters, digits, `-`, `_`); the default output folder is `out/<name>`.
    pub name: String,
    /// Free text: what the scene reproduces and where its numbers come from.
    #[serde(default)]
    pub description: Option<String>,
    /// Floating-point precision of the run.
    pub precision: Precision,
    /// Spatial dimension: 1, 2 or 3.
    pub dimension: usize,
    /// Defaults shared by all bodies' lattices.
    #[serde(default)]
    pub lattice: LatticeDefaults,
    /// Materials by name.
    pub materials: Named<Material>,
    /// Bodies by name, in document order (body id 0, 1, …).
    pub bodies: Named<Body>,
    /// Physical effects; absent tables are switched off.
    #[serde(default)]
    pub effects: Effects,
    /// Kinematic boundary conditions on particle sets.
    #[serde(default)]
    pub boundaries: Named<Boundary>,
    /// Rigid walls.
    #[serde(default)]
    pub walls: Named<Wall>,
    /// External loads on particle sets.
    #[serde(default)]
    pub loads: Named<Load>,
    /// Optional bounded (and possibly periodic) computational domain.
    #[serde(default)]
    pub domain: Option<Domain>,
    /// Time integration or quasi-static solution method.
    pub solver: Solver,
    /// Time step and end of the run.
    pub time: Time,
    /// Numerical choices that are not physics.
    #[serde(default)]
    pub numerics: Numerics,
    /// What to write.
    #[serde(default)]
    pub output: Output,
    /// Parameter sweeps: each axis overrides one key; the cases are the product of the axes.
    #[serde(default)]
    pub sweep: Vec<SweepAxis>,
}

/// Floating-point precision.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
pub enum Precision {
    /// Single precision.
    #[serde(rename = "f32")]
    F32,
    /// Double precision.
    #[serde(rename = "f64")]
    F64,
}

impl SceneFile {
    /// True if body `b`'s material is a gas (an SPH body); false for solids and for a body
    /// whose material is missing (validation names that).
    pub fn is_gas_body(&self, b: &Body) -> bool {
        self.materials
            .get(&b.material)
            .is_some_and(Material::is_gas)
    }
}

impl Precision {
    /// `"f32"` or `"f64"`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// Lattice defaults for all bodies.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeDefaults {
    /// Particle spacing Δ (m) of bodies that do not set their own.
    pub spacing: Option<f64>,
    /// Lattice origin (m): points sit at `origin + (i + ½) Δ`. Default: the zero vector.
    pub origin: Option<Vec<f64>>,
}

/// A material: a solid (peridynamic bodies) or a gas (SPH bodies).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Material {
    /// Linear isotropic elasticity (finite-strain through Hughes–Winget).
    Elastic(ElasticMaterial),
    /// Drucker–Prager plasticity, Sec. 4.1 of the paper (Eqs. 52–66).
    DruckerPrager(DruckerPragerMaterial),
    /// Ideal gas p = (γ − 1) ρ e.
    IdealGas(IdealGasMaterial),
    /// Jones–Wilkins–Lee detonation products (PAPER-NOTES form).
    Jwl(JwlMaterial),
}

impl Material {
    /// True for gases (SPH bodies).
    pub fn is_gas(&self) -> bool {
        matches!(self, Material::IdealGas(_) | Material::Jwl(_))
    }
    /// The variant's key in the file.
    pub fn model_name(&self) -> &'static str {
        match self {
            Material::Elastic(_) => "elastic",
            Material::DruckerPrager(_) => "drucker_prager",
            Material::IdealGas(_) => "ideal_gas",
            Material::Jwl(_) => "jwl",
        }
    }
    /// Reference density of a solid or of a JWL explosive (kg/m³); `None` for an ideal gas,
    /// whose density is a body's initial state.
    pub fn reference_density(&self) -> Option<f64> {
        match self {
            Material::Elastic(m) => Some(m.density),
            Material::DruckerPrager(m) => Some(m.density),
            Material::IdealGas(_) => None,
            Material::Jwl(m) => Some(m.reference_density),
        }
    }
}

/// Linear elastic solid.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticMaterial {
    /// Mass density ρ (kg/m³).
    pub density: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (-).
    pub poisson_ratio: f64,
}

/// Drucker–Prager soil, Eqs. (52)–(66).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DruckerPragerMaterial {
    /// Mass density ρ (kg/m³).
    pub density: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν (-).
    pub poisson_ratio: f64,
    /// Friction angle φ (rad), in [0, π/2).
    pub friction_angle: f64,
    /// Dilation angle ψ (rad), in [0, π/2); ψ = φ is associated flow.
    pub dilation_angle: f64,
    /// Cohesion c (Pa), ≥ 0.
    pub cohesion: f64,
    /// Cone-fit parameter β (-) in [−1, 1]: −1 triaxial-compression, +1 triaxial-extension
    /// corners of Mohr–Coulomb (Eq. 52).
    pub beta: f64,
    /// Linear cohesion hardening modulus H^c (Pa per unit plastic multiplier), Eq. (57).
    #[serde(default)]
    pub cohesion_hardening: f64,
    /// Linear friction-angle hardening modulus H^φ (rad per unit plastic multiplier).
    #[serde(default)]
    pub friction_hardening: f64,
    /// Linear dilation-angle hardening modulus H^ψ (rad per unit plastic multiplier).
    #[serde(default)]
    pub dilation_hardening: f64,
    /// Tensile mean-stress cut-off (Pa, tension positive). Default: the cone's apex
    /// A(φ) c / B(φ); a smaller value cuts the cone off earlier.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension_cutoff: Option<f64>,
    /// A crush curve for the mean stress (compacting sand, `constitutive::compaction`); the
    /// cone then flows deviatorically and must not harden.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compaction: Option<CompactionSpec>,
}

/// The crush curve of a compacting Drucker–Prager material: the points' density ratios ρ/ρ₀
/// (the first 1, increasing), pressures (Pa, compression positive; the first 0,
/// non-decreasing) and unloading bulk moduli (Pa, non-decreasing), 2 to 24 points each.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CompactionSpec {
    /// ρᵢ/ρ₀ (-).
    pub density_ratio: Vec<f64>,
    /// Pᵢ (Pa).
    pub pressure: Vec<f64>,
    /// Kᵢ (Pa), the bulk modulus of unloading from point i.
    pub unloading_bulk_modulus: Vec<f64>,
}

/// Ideal gas.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdealGasMaterial {
    /// Ratio of specific heats γ (-), > 1.
    pub gamma: f64,
}

/// JWL: p = A (1 − ω/(R₁V)) e^(−R₁V) + B (1 − ω/(R₂V)) e^(−R₂V) + ω E / V, V = ρ₀/ρ,
/// E = ρ₀ e the internal energy per unit initial volume.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JwlMaterial {
    /// Reference (unreacted explosive) density ρ₀ (kg/m³).
    pub reference_density: f64,
    /// A (Pa).
    pub a: f64,
    /// B (Pa).
    pub b: f64,
    /// R₁ (-).
    pub r1: f64,
    /// R₂ (-).
    pub r2: f64,
    /// Grüneisen coefficient ω (-).
    pub omega: f64,
    /// Detonation energy per unit initial volume E₀ (J/m³); e₀ = E₀/ρ₀.
    pub detonation_energy: f64,
}

/// A body: one material, one geometry, one lattice.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Name of an entry of `[materials]`.
    pub material: String,
    /// Where the particles go.
    pub geometry: Geometry,
    /// Lattice spacing Δ (m). Default: `lattice.spacing`.
    #[serde(default)]
    pub spacing: Option<f64>,
    /// Lattice origin (m). Default: `lattice.origin`.
    #[serde(default)]
    pub lattice_origin: Option<Vec<f64>>,
    /// Peridynamic horizon ratio m = δ/Δ (solids only). Default 3.015.
    #[serde(default)]
    pub horizon_ratio: Option<f64>,
    /// Influence function of a peridynamic body. Default `kernel`.
    #[serde(default)]
    pub influence: Option<InfluenceKind>,
    /// SPH smoothing-length ratio h/Δ (gases only). Default 1.5 (support 3Δ for the splines).
    #[serde(default)]
    pub smoothing_length_ratio: Option<f64>,
    /// SPH kernel, and the kernel an `influence = "kernel"` solid adapts (ω = −W′/r).
    #[serde(default)]
    pub kernel: Option<KernelKind>,
    /// Names of other bodies whose geometry is carved out of this one.
    #[serde(default)]
    pub exclude: Vec<String>,
    /// How particle volumes are set. Default `exact`.
    #[serde(default)]
    pub volume: VolumeRule,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialState,
    /// Detonation of an explosive (JWL) body.
    #[serde(default)]
    pub detonation: Option<Detonation>,
    /// Drive a gas body so its mean pressure follows a target (Sec. 5.2).
    #[serde(default)]
    pub pressure_control: Option<PressureControl>,
    /// SPH options of a gas body.
    #[serde(default)]
    pub sph: SphOptions,
}

/// Influence function ω of a peridynamic body.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum InfluenceKind {
    /// ω = 1.
    Constant,
    /// ω = 1 − r/δ.
    Conical,
    /// ω = 1 − (r/δ)².
    Parabolic,
    /// ω = exp(−(3r/δ)²).
    Gaussian,
    /// ω = −W′(r)/r of the body's `kernel` with h = δ/κ (Eq. 47), as the coupling needs.
    Kernel,
}

/// SPH kernel.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// Cubic spline, support 2h.
    CubicSpline,
    /// Wendland C2, support 2h.
    WendlandC2,
    /// Gaussian truncated at 3h.
    Gaussian,
}

impl KernelKind {
    /// Support radius over h.
    pub fn support_factor(self) -> f64 {
        match self {
            KernelKind::CubicSpline | KernelKind::WendlandC2 => 2.0,
            KernelKind::Gaussian => 3.0,
        }
    }
}

/// How particle volumes are set.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VolumeRule {
    /// Δ^D per particle, scaled uniformly so that the body's total equals the geometry's exact
    /// volume (an error if the exact volume cannot be computed for this geometry).
    #[default]
    Exact,
    /// Δ^D per particle, unscaled (the ratio to the exact volume is still reported).
    Lattice,
}

/// Initial state of a body. Solids take their density from the material.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Velocity (m/s), D components. Default zero.
    pub velocity: Option<Vec<f64>>,
    /// Gas density ρ (kg/m³). Required for an ideal gas; JWL default ρ₀.
    pub density: Option<f64>,
    /// Gas pressure p (Pa); give this or `specific_internal_energy`.
    pub pressure: Option<f64>,
    /// Gas specific internal energy e (J/kg); JWL default E₀/ρ₀.
    pub specific_internal_energy: Option<f64>,
    /// Initial Cauchy stress of a solid (Pa, tension positive), D rows of D numbers.
    pub stress: Option<Vec<Vec<f64>>>,
}

/// Detonation model of a JWL body.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Detonation {
    /// All of the charge is products at ρ₀ and e₀ at t = 0.
    ConstantVolume,
    /// Programmed burn: a point lights at t_l = distance to the initiation / D, and its
    /// pressure is scaled by the burn fraction F = clamp((t − t_l) D / w, 0, 1).
    ProgrammedBurn(ProgrammedBurn),
}

/// Programmed burn parameters.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgrammedBurn {
    /// Detonation velocity D (m/s).
    pub velocity: f64,
    /// Where the detonation starts.
    pub initiation: Initiation,
    /// Burn-front width w in spacings (-). Default 2.
    #[serde(default = "default_front_width")]
    pub front_width_ratio: f64,
}

fn default_front_width() -> f64 {
    2.0
}

/// Initiation of a programmed burn.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Initiation {
    /// A point detonator.
    Point {
        /// Position (m).
        position: Vec<f64>,
    },
    /// A plane-wave generator: lighting time from the distance to the plane.
    Plane {
        /// A point of the plane (m).
        point: Vec<f64>,
        /// Normal towards the charge.
        normal: Vec<f64>,
    },
}

/// Pressure control of a gas body.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureControl {
    /// Target volume-averaged pressure (Pa), multiplied by the time function.
    pub mean_pressure: f64,
    /// Time function of the target. Default step.
    #[serde(default)]
    pub time_function: TimeFunction,
}

/// SPH options of a gas body.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphOptions {
    /// Density evolution. Default `continuity`.
    #[serde(default)]
    pub density: DensityUpdate,
    /// Corrected kernel gradients (M⁻¹ of Eq. 29). Default true.
    #[serde(default = "yes")]
    pub kernel_correction: bool,
    /// Variable smoothing length h ∝ (m/ρ)^(1/D). Default false.
    #[serde(default)]
    pub variable_smoothing_length: bool,
    /// With continuity density: the density is kept at or above this fraction of the kernel
    /// sum Σ m_B W_AB (sph-core's `GasConfig::density_floor`). Default 0.1; 0 turns it off.
    #[serde(default = "default_density_floor")]
    pub density_floor: f64,
}

/// The default of `sph.density_floor`.
pub const DEFAULT_DENSITY_FLOOR: f64 = 0.1;

fn default_density_floor() -> f64 {
    DEFAULT_DENSITY_FLOOR
}

impl Default for SphOptions {
    fn default() -> Self {
        SphOptions {
            density: DensityUpdate::default(),
            kernel_correction: true,
            variable_smoothing_length: false,
            density_floor: DEFAULT_DENSITY_FLOOR,
        }
    }
}

fn yes() -> bool {
    true
}

/// SPH density evolution.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DensityUpdate {
    /// Continuity equation (Eq. 31).
    #[default]
    Continuity,
    /// Summation density ρ_A = Σ m_B W_AB.
    Summation,
}

/// A geometry: a primitive, a combination, or a particle file.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Geometry {
    /// Axis-aligned box.
    Box {
        /// Lower corner (m).
        min: Vec<f64>,
        /// Upper corner (m).
        max: Vec<f64>,
    },
    /// Ball (a segment in 1D, a disk in 2D).
    Sphere {
        /// Centre (m).
        centre: Vec<f64>,
        /// Radius (m).
        radius: f64,
    },
    /// Spherical shell inner < |x − c| ≤ outer (an annulus in 2D).
    SphericalShell {
        /// Centre (m).
        centre: Vec<f64>,
        /// Inner radius (m).
        inner_radius: f64,
        /// Outer radius (m).
        outer_radius: f64,
    },
    /// Circular cylinder (3D).
    Cylinder {
        /// Centre of the bottom face (m).
        base: Vec<f64>,
        /// Direction from the bottom face to the top face (normalised).
        axis: Vec<f64>,
        /// Radius (m).
        radius: f64,
        /// Length along the axis (m).
        length: f64,
    },
    /// A cylindrical (disk) charge given by its mass (3D).
    Charge(ChargeGeometry),
    /// Half-space (x − point)·normal ≥ 0; for regions only (infinite volume).
    HalfSpace {
        /// A point of the bounding plane (m).
        point: Vec<f64>,
        /// Normal pointing into the half-space.
        normal: Vec<f64>,
    },
    /// Union of parts.
    Union(Vec<Geometry>),
    /// `base` minus every shape of `subtract`.
    Difference {
        /// The shape to carve.
        base: Box<Geometry>,
        /// Shapes removed from it.
        subtract: Vec<Geometry>,
    },
    /// Particles read from a CSV file (bodies only).
    Particles(ParticleFile),
}

/// A cylindrical charge of given mass. Exactly one of `diameter`, `length`,
/// `length_to_diameter` fixes its shape; the density is the body material's reference density.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChargeGeometry {
    /// Charge mass (kg).
    pub mass: f64,
    /// Centre of the face the axis points out of (m): with a vertical axis, the top face, so the
    /// depth of burial is surface height minus `top[2]`.
    pub top: Vec<f64>,
    /// Axis from the bottom face to the top face.
    pub axis: Vec<f64>,
    /// Diameter (m).
    #[serde(default)]
    pub diameter: Option<f64>,
    /// Length along the axis (m).
    #[serde(default)]
    pub length: Option<f64>,
    /// Length over diameter (-).
    #[serde(default)]
    pub length_to_diameter: Option<f64>,
}

/// A particle CSV file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleFile {
    /// Path, relative to the scene file.
    pub file: String,
    /// Exact volume of what the particles discretise (m^D), if known: the ratio is reported
    /// against it and `volume = "exact"` scales to it.
    #[serde(default)]
    pub reference_volume: Option<f64>,
}

/// Effects; each table present switches one stage on.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    /// Return mapping of Drucker–Prager materials. Without it they stay elastic.
    pub plasticity: Option<Plasticity>,
    /// Monaghan artificial viscosity (Eqs. 11–19, PD and SPH).
    pub artificial_viscosity: Option<ArtificialViscosity>,
    /// Zero-energy (hourglass) mode control of correspondence peridynamics.
    pub zero_energy_control: Option<ZeroEnergyControl>,
    /// Bond breaking.
    pub bond_damage: Option<BondDamage>,
    /// Short-range contact between particles not bonded to each other.
    pub contact: Option<Contact>,
    /// Uniform gravity.
    pub gravity: Option<Gravity>,
    /// PD–SPH coupling (Sec. 3).
    pub coupling: Option<Coupling>,
    /// Mass-proportional damping (Sec. 5.2 used one to reach steady state).
    pub damping: Option<Damping>,
}

/// Plasticity switch.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plasticity {
    /// Bodies it acts on. Default: every Drucker–Prager body.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

/// Monaghan artificial viscosity.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialViscosity {
    /// Linear coefficient α (-).
    pub alpha: f64,
    /// Quadratic coefficient β (-).
    pub beta: f64,
    /// Regulariser ε as a fraction of δ̄ (PD) or h̄ (SPH) (-). Default 0.1.
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
    /// Bodies it acts on. Default: all.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

fn default_epsilon() -> f64 {
    0.1
}

/// Zero-energy-mode control.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZeroEnergyControl {
    /// Which stabilisation.
    pub method: ZeroEnergyMethod,
    /// Dimensionless coefficient (Silling's G, Littlewood's hourglass coefficient).
    pub coefficient: f64,
    /// Bodies it acts on. Default: all peridynamic bodies.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

/// Zero-energy-mode stabilisation.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ZeroEnergyMethod {
    /// Silling (2017) stabilised correspondence.
    Silling,
    /// Littlewood's hourglass force (Peridigm).
    Littlewood,
}

/// Bond breaking criteria; a bond breaks when any given criterion is met.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondDamage {
    /// Critical bond stretch s_c (-).
    #[serde(default)]
    pub critical_stretch: Option<f64>,
    /// Critical equivalent plastic strain of either end (-); needs plasticity.
    #[serde(default)]
    pub critical_plastic_strain: Option<f64>,
    /// Erosion: all bonds of a particle whose volume ratio det F falls below this break (-,
    /// in (0, 1)).
    #[serde(default)]
    pub critical_jacobian: Option<f64>,
    /// Bodies it acts on. Default: all peridynamic bodies.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

/// Short-range repulsive contact (as Peridigm's short-range force).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// Contact distance over the spacing (-), in (0, 1].
    pub distance_ratio: f64,
    /// Spring constant over the bulk-modulus bond constant 18K/(πδ⁴) (-).
    pub stiffness_ratio: f64,
    /// Coulomb friction coefficient (-). Default 0.
    #[serde(default)]
    pub friction: f64,
}

/// Gravity.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gravity {
    /// Acceleration (m/s²), D components.
    pub acceleration: Vec<f64>,
}

/// PD–SPH coupling.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coupling {
    /// Kernel of both species in the interphase zone (K = M needs one kernel, Eqs. 46–51).
    pub kernel: KernelKind,
    /// Artificial viscosity between PD and SPH particles. Default true.
    #[serde(default = "yes")]
    pub viscosity_across_species: bool,
}

/// Mass-proportional damping force −c m v.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Damping coefficient c (1/s).
    pub coefficient: f64,
    /// Bodies it acts on. Default: all peridynamic bodies.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

/// A kinematic boundary condition on the particles of `bodies` inside `region`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    /// Bodies whose particles may be selected. Default: all.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
    /// Particles whose reference position is inside this geometry are selected.
    pub region: Geometry,
    /// What is prescribed.
    pub condition: Condition,
}

/// Kinematic condition.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Condition {
    /// Zero displacement.
    Fixed,
    /// Zero displacement along `normal` (free in the plane) on the selected particles.
    Roller {
        /// Constrained direction.
        normal: Vec<f64>,
    },
    /// A plane of mirror symmetry, a roller boundary for nonlocal bodies: the selected layer's
    /// outer cell faces define the plane, and the particles within a horizon of it are
    /// mirrored across it (peridynamic bodies), so the families near the face are complete.
    /// `normal` is axis-aligned and points from the plane into the body.
    Symmetry {
        /// Unit normal along a coordinate axis, into the body.
        normal: Vec<f64>,
    },
    /// Prescribed velocity v(t) = velocity · f(t) on the listed components.
    Velocity {
        /// Velocity (m/s), D components (those not prescribed are ignored).
        velocity: Vec<f64>,
        /// Time function. Default step.
        #[serde(default)]
        time_function: TimeFunction,
        /// The components prescribed, by axis name (`"x"`, `"y"`, `"z"`); the others stay
        /// free. Default: all. `["z"]` on a loaded face is a lubricated platen: it pushes along
        /// z and lets the face spread (Peridigm's prescribed displacement per coordinate).
        #[serde(default)]
        components: Option<Vec<String>>,
    },
}

impl Condition {
    /// The displacement components this condition prescribes, as a mask over x, y, z
    /// (`d` the scene's dimension): all for `fixed`, the normal's non-zero components for
    /// `roller` and `symmetry`, the listed ones (default all) for `velocity`. An unknown or
    /// out-of-dimension axis name is an error naming it.
    pub fn components(&self, d: usize) -> Result<[bool; 3], String> {
        let normal_mask = |n: &[f64]| {
            let mut m = [false; 3];
            for (k, x) in n.iter().take(d.min(3)).enumerate() {
                m[k] = *x != 0.0;
            }
            m
        };
        let all = [0 < d, 1 < d, 2 < d];
        match self {
            Condition::Fixed => Ok(all),
            Condition::Roller { normal } | Condition::Symmetry { normal } => {
                Ok(normal_mask(normal))
            }
            Condition::Velocity { components, .. } => match components {
                None => Ok(all),
                Some(list) => axis_mask(list, d),
            },
        }
    }
}

/// Axis names (`"x"`, `"y"`, `"z"`, each at most once, within dimension `d`) as a mask.
fn axis_mask(list: &[String], d: usize) -> Result<[bool; 3], String> {
    const AXES: [&str; 3] = ["x", "y", "z"];
    if list.is_empty() {
        return Err("an empty list of components".into());
    }
    let mut m = [false; 3];
    for name in list {
        let Some(k) = AXES[..d.min(3)].iter().position(|a| a == name) else {
            return Err(format!(
                "component {name:?} is not an axis of a {d}D scene (expected one of {:?})",
                &AXES[..d.min(3)]
            ));
        };
        if m[k] {
            return Err(format!("component {name:?} is listed twice"));
        }
        m[k] = true;
    }
    Ok(m)
}

/// A rigid wall.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Shape of the wall.
    pub shape: WallShape,
    /// Coulomb friction coefficient (-). Default 0.
    #[serde(default)]
    pub friction: f64,
    /// Bodies it holds. Default: all.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
}

/// Wall shapes.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum WallShape {
    /// Plane; particles stay on the side `normal` points to.
    Plane {
        /// A point of the plane (m).
        point: Vec<f64>,
        /// Normal into the allowed side.
        normal: Vec<f64>,
    },
    /// Circular cylinder; particles stay inside (3D).
    Cylinder {
        /// A point of the axis (m): the base of a finite cylinder.
        base: Vec<f64>,
        /// Axis direction.
        axis: Vec<f64>,
        /// Radius (m).
        radius: f64,
        /// Length from `base` along `axis` (m); default infinite. Beyond it the wall is not
        /// there (a barrel's rim).
        #[serde(default)]
        length: Option<f64>,
    },
}

/// An external load on the particles of `bodies` inside `region`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Load {
    /// Bodies whose particles may be selected. Default: all.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
    /// Selected particles; default: all particles of `bodies` (body forces).
    #[serde(default)]
    pub region: Option<Geometry>,
    /// What load.
    pub kind: LoadKind,
    /// Time function multiplying the load. Default step.
    #[serde(default)]
    pub time_function: TimeFunction,
}

/// Load kinds.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LoadKind {
    /// Pressure p on a surface: total force p · area along `direction`, shared by the selected
    /// particles in proportion to their volume.
    Pressure {
        /// Pressure (Pa).
        magnitude: f64,
        /// Direction of the force (normalised), e.g. into the body.
        direction: Vec<f64>,
        /// Loaded area (m^(D−1)). Default: selected particles' volume over Δ.
        #[serde(default)]
        area: Option<f64>,
        /// How the load reaches a peridynamic body. Default `consistent`.
        #[serde(default)]
        distribution: LoadDistribution,
    },
    /// Traction vector t on a surface.
    Traction {
        /// Traction (Pa), D components.
        traction: Vec<f64>,
        /// Loaded area (m^(D−1)). Default: selected particles' volume over Δ.
        #[serde(default)]
        area: Option<f64>,
    },
    /// Body force per unit mass.
    BodyForce {
        /// Acceleration (m/s²), D components.
        acceleration: Vec<f64>,
    },
}

/// How a surface load is distributed over a peridynamic body.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LoadDistribution {
    /// The forces that make the uniform stress −p n ⊗ n an equilibrium, on every particle within
    /// two horizons of the loaded face (within the footprint of the selected layer): a nonlocal
    /// body's consistent traction, which leaves no surface-effect imbalance.
    #[default]
    Consistent,
    /// Shared by the selected particles in proportion to their volume (the outer layer only).
    SurfaceLayer,
}

/// Time functions f(t) multiplying loads, velocities and targets.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TimeFunction {
    /// f = 1 from t = 0 on (suddenly applied).
    #[default]
    Step,
    /// Smooth ramp to 1 over `duration`, then held.
    Ramp {
        /// Ramp duration T (s).
        duration: f64,
        /// Ramp shape. Default cosine: f = (1 − cos(π t/T))/2.
        #[serde(default)]
        profile: RampProfile,
    },
    /// f = mean + amplitude · sin(2π frequency t + phase).
    Harmonic {
        /// Frequency (Hz).
        frequency: f64,
        /// Amplitude (-). Default 1.
        #[serde(default = "one")]
        amplitude: f64,
        /// Phase (rad). Default 0.
        #[serde(default)]
        phase: f64,
        /// Mean (-). Default 0.
        #[serde(default)]
        mean: f64,
    },
    /// Piecewise linear through (times, values), held constant outside.
    Table {
        /// Strictly increasing times (s).
        times: Vec<f64>,
        /// Values (-).
        values: Vec<f64>,
    },
}

fn one() -> f64 {
    1.0
}

/// Ramp profile.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RampProfile {
    /// (1 − cos(π t/T))/2: zero slope at both ends (the paper's "harmonic" loading).
    #[default]
    Cosine,
    /// t/T.
    Linear,
}

impl TimeFunction {
    /// f(t).
    pub fn eval(&self, t: f64) -> f64 {
        match self {
            TimeFunction::Step => {
                if t >= 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            TimeFunction::Ramp { duration, profile } => {
                let s = (t / duration).clamp(0.0, 1.0);
                match profile {
                    RampProfile::Cosine => 0.5 * (1.0 - (std::f64::consts::PI * s).cos()),
                    RampProfile::Linear => s,
                }
            }
            TimeFunction::Harmonic {
                frequency,
                amplitude,
                phase,
                mean,
            } => mean + amplitude * (2.0 * std::f64::consts::PI * frequency * t + phase).sin(),
            TimeFunction::Table { times, values } => {
                if times.is_empty() {
                    return 0.0;
                }
                if t <= times[0] {
                    return values[0];
                }
                for k in 1..times.len() {
                    if t <= times[k] {
                        let w = (t - times[k - 1]) / (times[k] - times[k - 1]);
                        return values[k - 1] + w * (values[k] - values[k - 1]);
                    }
                }
                values[values.len() - 1]
            }
        }
    }
}

/// A bounded, possibly periodic domain.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner (m).
    pub min: Vec<f64>,
    /// Upper corner (m).
    pub max: Vec<f64>,
    /// Per axis: periodic (true) or open (false). Default all open.
    #[serde(default)]
    pub periodic: Option<Vec<bool>>,
}

/// Solution method.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Solver {
    /// Explicit dynamics (velocity Verlet).
    Explicit(ExplicitSolver),
    /// Adaptive dynamic relaxation (Sec. 4.2, Eqs. 77–81) to a static state.
    DynamicRelaxation(DynamicRelaxation),
    /// Matrix-free Newton–Krylov quasi-static solve per load increment.
    QuasiStatic(QuasiStatic),
}

impl Solver {
    /// The variant's key.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Solver::Explicit(_) => "explicit",
            Solver::DynamicRelaxation(_) => "dynamic_relaxation",
            Solver::QuasiStatic(_) => "quasi_static",
        }
    }

    /// The solid's stable-step estimate an explicit solve scales by `time.cfl` (the default
    /// for the other solvers and when the scene does not say).
    pub fn stable_step(&self) -> StableStep {
        match self {
            Solver::Explicit(e) => e.stable_step.unwrap_or_default(),
            _ => StableStep::Eigenvalue,
        }
    }
}

/// Explicit dynamics options.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitSolver {
    /// What to do when `time.dt` exceeds the stable estimate. Default `error`.
    #[serde(default)]
    pub unstable_dt: UnstableDt,
    /// The solid's stable step that `time.cfl` scales. Default `eigenvalue`; only with
    /// `time.cfl`.
    #[serde(default)]
    pub stable_step: Option<StableStep>,
}

/// Which estimate of a solid's largest stable time step `time.cfl` scales.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum StableStep {
    /// 2/ω_max with ω_max² the largest eigenvalue of M⁻¹K from the Krylov–Schur eigensolver
    /// (issue 5): the sharp limit, at the cost of an eigenvalue solve at the start.
    #[default]
    Eigenvalue,
    /// The conservative bound from each particle's stiffness bound (Gershgorin-like, as ADR's
    /// fictitious density uses): no solve, a smaller step.
    Conservative,
}

impl StableStep {
    /// The scene-file spelling.
    pub fn name(self) -> &'static str {
        match self {
            StableStep::Eigenvalue => "eigenvalue",
            StableStep::Conservative => "conservative",
        }
    }
}

/// Reaction to a time step above the stable estimate.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum UnstableDt {
    /// Stop before the first step.
    #[default]
    Error,
    /// Warn and go on.
    Warn,
}

/// Adaptive dynamic relaxation options.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicRelaxation {
    /// Converged when ‖residual force‖ / ‖external force‖ is below this (-).
    pub tolerance: f64,
    /// Iteration limit per load step.
    pub max_iterations: u64,
    /// Load increments to the final load. Default 1.
    #[serde(default = "one_u64")]
    pub load_steps: u64,
    /// Fictitious density of ADR. Default `stiffness_bound`.
    #[serde(default)]
    pub fictitious_density: FictitiousDensity,
}

fn one_u64() -> u64 {
    1
}

/// ADR fictitious density.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FictitiousDensity {
    /// From the stiffness bound (Kilic–Madenci), for fast convergence.
    #[default]
    StiffnessBound,
    /// The physical density.
    Physical,
}

/// Quasi-static Newton–Krylov options.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuasiStatic {
    /// Load increments to the final load.
    pub load_steps: u64,
    /// Newton converged when ‖residual‖ / ‖external force‖ is below this (-).
    pub newton_tolerance: f64,
    /// Newton iteration limit per increment.
    pub max_newton_iterations: u64,
    /// Linear solver. Default `auto` (CG for a symmetric tangent, BiCGSTAB otherwise).
    #[serde(default)]
    pub linear_solver: LinearSolver,
    /// Relative tolerance of the Krylov solve (-).
    pub krylov_tolerance: f64,
    /// Krylov iteration limit.
    pub max_krylov_iterations: u64,
    /// Finite-difference step of the Jacobian–vector product, relative to the displacement
    /// scale (-). Default: automatic, √ε with forward differences in f64 (1.5e-8) and ε^(1/3)
    /// with central differences in f32 (4.9e-3).
    #[serde(default)]
    pub jvp_step: Option<f64>,
    /// How many times a failed load step may be halved (load-step cutback). Default 8.
    #[serde(default = "default_max_cutbacks")]
    pub max_cutbacks: u64,
    /// Dynamic relaxation for the load steps Newton cannot take (past a limit load), from the
    /// first one that still fails after `max_cutbacks` halvings to the end. Default: none (the
    /// solve stops there with an error).
    #[serde(default)]
    pub relaxation_fallback: Option<RelaxationFallback>,
}

/// `[solver.quasi_static.relaxation_fallback]`: adaptive dynamic relaxation for the load
/// steps past the point where Newton fails.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RelaxationFallback {
    /// Converged when ‖residual force‖ / the load scale is below this (-).
    pub tolerance: f64,
    /// Pseudo-step limit per load step.
    pub max_iterations: u64,
}

fn default_max_cutbacks() -> u64 {
    8
}

/// Krylov method.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// CG where the tangent is symmetric, BiCGSTAB otherwise.
    #[default]
    Auto,
    /// Conjugate gradient.
    Cg,
    /// BiCGSTAB.
    Bicgstab,
}

/// Time control.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Fixed time step Δt (s); give this or `cfl`.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Courant factor of the stable step (-), in (0, 1]; give this or `dt`.
    #[serde(default)]
    pub cfl: Option<f64>,
    /// End time (s); give this or `steps`. For quasi-static solvers, the pseudo-time at which
    /// the time functions are evaluated for the last increment.
    #[serde(default)]
    pub end_time: Option<f64>,
    /// Number of steps; give this or `end_time`.
    #[serde(default)]
    pub steps: Option<u64>,
}

/// Numerical choices.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Neighbour search. Default `cell_list`.
    #[serde(default)]
    pub neighbor_search: NeighborSearchKind,
    /// Particle reordering for locality. Default `morton`.
    #[serde(default)]
    pub reorder: Reorder,
    /// Reciprocal condition number below which a shape tensor or correction matrix counts as
    /// singular (-). Default 1e-6.
    #[serde(default)]
    pub min_rcond: Option<f64>,
}

/// Neighbour search method.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum NeighborSearchKind {
    /// Cell list.
    #[default]
    CellList,
    /// kd-tree.
    KdTree,
    /// Brute force (tests only).
    BruteForce,
}

/// Particle reordering.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Reorder {
    /// Morton (Z-order) curve.
    #[default]
    Morton,
    /// Generation order.
    None,
}

/// Outputs.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Output folder. Default `out/<name>`; `--out` overrides.
    #[serde(default)]
    pub directory: Option<String>,
    /// VTK frames.
    #[serde(default)]
    pub vtk: Option<VtkOutput>,
    /// Global time series (CSV).
    #[serde(default)]
    pub series: Option<SeriesOutput>,
    /// Point probes (CSV columns `probe.<name>.<field>`).
    #[serde(default)]
    pub probes: Named<Probe>,
    /// Spatial profiles (CSV).
    #[serde(default)]
    pub profiles: Named<Profile>,
    /// PNG line plots of series and profiles.
    #[serde(default)]
    pub plots: Named<Plot>,
    /// Checkpoints for restart.
    #[serde(default)]
    pub checkpoint: Option<Checkpoint>,
}

/// VTK frame output.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VtkOutput {
    /// Simulated time between frames (s); give this or `every`.
    #[serde(default)]
    pub interval: Option<f64>,
    /// Steps between frames; give this or `interval`.
    #[serde(default)]
    pub every: Option<u64>,
    /// Point fields written.
    pub fields: Vec<Field>,
}

/// Point fields.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    /// Displacement (m).
    Displacement,
    /// Velocity (m/s).
    Velocity,
    /// Acceleration (m/s²).
    Acceleration,
    /// Cauchy stress (Pa), 3×3.
    Stress,
    /// Pressure (Pa), compression positive.
    Pressure,
    /// Density (kg/m³).
    Density,
    /// Specific internal energy (J/kg) of gas particles.
    InternalEnergy,
    /// Broken-bond fraction (-).
    Damage,
    /// Equivalent plastic strain (-).
    PlasticStrain,
    /// Particle volume (m^D).
    Volume,
    /// Particle mass (kg).
    Mass,
    /// 0 peridynamic, 1 SPH.
    Kind,
    /// Body index.
    Body,
    /// Horizon δ (m) of PD particles, support radius of SPH particles.
    Radius,
    /// Burn fraction of a programmed burn (-).
    BurnFraction,
}

impl Field {
    /// The array name in VTK and the column stem in CSV.
    pub fn name(self) -> &'static str {
        match self {
            Field::Displacement => "displacement",
            Field::Velocity => "velocity",
            Field::Acceleration => "acceleration",
            Field::Stress => "stress",
            Field::Pressure => "pressure",
            Field::Density => "density",
            Field::InternalEnergy => "internal_energy",
            Field::Damage => "damage",
            Field::PlasticStrain => "plastic_strain",
            Field::Volume => "volume",
            Field::Mass => "mass",
            Field::Kind => "kind",
            Field::Body => "body",
            Field::Radius => "radius",
            Field::BurnFraction => "burn_fraction",
        }
    }
    /// Number of components of the field in D dimensions (as written to CSV probes).
    pub fn components(self, d: usize) -> usize {
        match self {
            Field::Displacement | Field::Velocity | Field::Acceleration => d,
            Field::Stress => d * d,
            _ => 1,
        }
    }
    /// The CSV columns of the field in D dimensions after `prefix`: `PREFIXname`,
    /// `PREFIXname_x`, … for vectors, `PREFIXstress_xy`, … (row-major) for the stress.
    pub fn columns(self, prefix: &str, d: usize) -> Vec<String> {
        const AXES: [&str; 3] = ["x", "y", "z"];
        let name = self.name();
        match self.components(d) {
            1 => vec![format!("{prefix}{name}")],
            _ if self == Field::Stress => (0..d * d)
                .map(|k| format!("{prefix}stress_{}{}", AXES[k / d], AXES[k % d]))
                .collect(),
            n => (0..n)
                .map(|k| format!("{prefix}{name}_{}", AXES[k]))
                .collect(),
        }
    }
}

/// Global series output.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeriesOutput {
    /// Simulated time between rows (s); give this or `every`.
    #[serde(default)]
    pub interval: Option<f64>,
    /// Steps between rows; give this or `interval`.
    #[serde(default)]
    pub every: Option<u64>,
    /// Quantities, one or more columns each.
    pub quantities: Vec<Quantity>,
}

/// Global quantities of the time series.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Quantity {
    /// Kinetic energy (J).
    KineticEnergy,
    /// Internal energy of the gas (J).
    InternalEnergy,
    /// Elastic strain energy of the solids (J).
    StrainEnergy,
    /// Plastic dissipation (J).
    PlasticDissipation,
    /// Artificial-viscosity dissipation (J).
    ViscousDissipation,
    /// Work of the zero-energy-mode control (J).
    StabilisationEnergy,
    /// Work of damping forces (J).
    DampingDissipation,
    /// Kinetic energy the solids lost at rigid walls (perfectly plastic impacts) (J).
    WallDissipation,
    /// Potential of the short-range contact forces between solid particles (J).
    ContactEnergy,
    /// Work of external loads and prescribed motions (J).
    ExternalWork,
    /// Chemical energy released by detonation (J).
    ChemicalEnergy,
    /// Sum of the energies above, with released chemical energy subtracted (J).
    EnergyBalance,
    /// Total linear momentum (kg m/s), D columns.
    LinearMomentum,
    /// Largest particle speed (m/s).
    MaxSpeed,
    /// Volume-averaged gas pressure (Pa).
    GasMeanPressure,
    /// Gas particles held at the continuity density floor by the last step
    /// (`sph.density_floor`): how much of the gas the floor is holding up.
    FlooredParticles,
    /// Volume-averaged mean stress tr σ/3 of the solids (Pa, tension positive).
    SolidMeanStress,
    /// Largest broken-bond fraction (-).
    MaxDamage,
    /// Number of fragments (connected components of intact bonds).
    FragmentCount,
    /// The fragment size distribution: how many fragments hold 1, 2–3, 4–7, … particles
    /// (bins of doubling width, [`FRAGMENT_SIZE_BINS`] of them, the last open), and the size of
    /// the largest, in particles; columns `fragment_sizes.n1`, `fragment_sizes.n2_3`, …,
    /// `fragment_sizes.largest`.
    FragmentSizes,
    /// Smallest distance between particles of different bodies or unbonded particles (m).
    MinPairDistance,
    /// The time step in use (s).
    TimeStep,
    /// Height of the ejecta front above a surface, on an axis (m): where the highest particle
    /// near the axis is now (Eulerian).
    EjectaHeight(EjectaHeight),
    /// Rise of a surface on an axis (m): the mean displacement along the axis of the material
    /// that started at the surface near the axis (Lagrangian, the same particles throughout).
    SurfaceRise(SurfaceRise),
    /// Mean and spread of the radius of a gas front about a centre (m), two columns.
    FrontRadius(FrontRadius),
    /// Total reaction force on a boundary set (N), D columns `reaction_force.<set>_x`, ….
    ReactionForce(ReactionForce),
    /// Mean displacement of a boundary or load set (m), D columns
    /// `mean_displacement.<set>_x`, … (e.g. the top layer of the soil column).
    MeanDisplacement(MeanDisplacement),
}

/// Mean displacement of a particle set.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeanDisplacement {
    /// The set: `boundaries.NAME` or `loads.NAME`.
    pub set: String,
}

/// Reaction force of a boundary set.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReactionForce {
    /// Name of an entry of `[boundaries]`.
    pub boundary: String,
}

impl Quantity {
    /// Column name stem.
    pub fn name(&self) -> &'static str {
        match self {
            Quantity::KineticEnergy => "kinetic_energy",
            Quantity::InternalEnergy => "internal_energy",
            Quantity::StrainEnergy => "strain_energy",
            Quantity::PlasticDissipation => "plastic_dissipation",
            Quantity::ViscousDissipation => "viscous_dissipation",
            Quantity::StabilisationEnergy => "stabilisation_energy",
            Quantity::DampingDissipation => "damping_dissipation",
            Quantity::WallDissipation => "wall_dissipation",
            Quantity::ContactEnergy => "contact_energy",
            Quantity::ExternalWork => "external_work",
            Quantity::ChemicalEnergy => "chemical_energy",
            Quantity::EnergyBalance => "energy_balance",
            Quantity::LinearMomentum => "linear_momentum",
            Quantity::MaxSpeed => "max_speed",
            Quantity::GasMeanPressure => "gas_mean_pressure",
            Quantity::FlooredParticles => "floored_particles",
            Quantity::SolidMeanStress => "solid_mean_stress",
            Quantity::MaxDamage => "max_damage",
            Quantity::FragmentCount => "fragment_count",
            Quantity::FragmentSizes => "fragment_sizes",
            Quantity::MinPairDistance => "min_pair_distance",
            Quantity::TimeStep => "time_step",
            Quantity::EjectaHeight(_) => "ejecta_height",
            Quantity::SurfaceRise(_) => "surface_rise",
            Quantity::FrontRadius(_) => "front_radius",
            Quantity::ReactionForce(_) => "reaction_force",
            Quantity::MeanDisplacement(_) => "mean_displacement",
        }
    }
    /// The CSV columns of the quantity in D dimensions.
    pub fn columns(&self, d: usize) -> Vec<String> {
        let axes = ["x", "y", "z"].into_iter().take(d);
        match self {
            Quantity::LinearMomentum => axes.map(|k| format!("linear_momentum_{k}")).collect(),
            Quantity::FrontRadius(_) => vec!["front_radius".into(), "front_radius_spread".into()],
            Quantity::ReactionForce(rf) => axes
                .map(|k| format!("reaction_force.{}_{k}", rf.boundary))
                .collect(),
            Quantity::MeanDisplacement(md) => axes
                .map(|k| format!("mean_displacement.{}_{k}", md.set))
                .collect(),
            Quantity::FragmentSizes => (0..FRAGMENT_SIZE_BINS)
                .map(|k| {
                    let lo = 1u64 << k;
                    if k == 0 {
                        "fragment_sizes.n1".to_string()
                    } else if k + 1 == FRAGMENT_SIZE_BINS {
                        format!("fragment_sizes.n{lo}_up")
                    } else {
                        format!("fragment_sizes.n{lo}_{}", 2 * lo - 1)
                    }
                })
                .chain(std::iter::once("fragment_sizes.largest".to_string()))
                .collect(),
            q => vec![q.name().into()],
        }
    }
}

/// Bins of the `fragment_sizes` series quantity: bin k holds the fragments of 2^k to
/// 2^(k+1) − 1 particles, the last every fragment of 2^20 (about the paper's million) or more.
pub const FRAGMENT_SIZE_BINS: usize = 21;

/// The `fragment_sizes` bin of a fragment of `particles` particles (≥ 1).
pub fn fragment_size_bin(particles: u64) -> usize {
    (particles.max(1).ilog2() as usize).min(FRAGMENT_SIZE_BINS - 1)
}

/// The `fragment_sizes` row of fragments of the given sizes (particles each): the count in
/// each bin, then the largest size.
pub fn fragment_size_row(sizes: impl IntoIterator<Item = u64>) -> Vec<f64> {
    let mut row = vec![0.0; FRAGMENT_SIZE_BINS + 1];
    let mut largest = 0u64;
    for s in sizes {
        row[fragment_size_bin(s)] += 1.0;
        largest = largest.max(s);
    }
    row[FRAGMENT_SIZE_BINS] = largest as f64;
    row
}

/// Ejecta (soil bubble) height.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EjectaHeight {
    /// Body whose particles form the front.
    pub body: String,
    /// A point of the original surface on the axis (m).
    pub surface_point: Vec<f64>,
    /// Upward axis.
    pub axis: Vec<f64>,
    /// Particles within this distance of the axis count (m).
    pub axis_radius: f64,
    /// Whether particles that have lost every bond (eroded, or fully damaged: dust) count as
    /// the front too (default false: only particles with a bond left form it).
    #[serde(default)]
    pub include_unbonded: bool,
    /// Only particles whose reference position lies within this depth (m) below the highest
    /// reference position near the axis count: with a depth under one spacing, the rise of
    /// the surface layer itself (the skin of the soil bubble), whatever overtakes it from
    /// below. Default: every particle of the body.
    #[serde(default)]
    pub surface_depth: Option<f64>,
}

/// The rise of a surface on an axis, followed as material: the volume-weighted mean
/// displacement along `axis` of the particles of `body` whose reference positions lie within
/// `axis_radius` of the axis (through `surface_point`) and within `surface_depth` below the
/// highest reference position among those. The same particles at every time, bonded or not:
/// the apex of the soil bubble's skin. Unlike [`EjectaHeight`] (where the highest particle near
/// the axis is now, the position of a single particle, so of one particle's mass), it is an
/// average over a fixed patch of material, which a finer lattice samples more densely rather
/// than replaces.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SurfaceRise {
    /// Body whose surface rises.
    pub body: String,
    /// A point on the axis (m).
    pub surface_point: Vec<f64>,
    /// Upward axis.
    pub axis: Vec<f64>,
    /// The patch's radius about the axis, in the reference configuration (m).
    pub axis_radius: f64,
    /// The patch's depth below the highest reference position within `axis_radius` (m): under
    /// one spacing, the surface layer only.
    pub surface_depth: f64,
}

/// Front radius of a gas.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FrontRadius {
    /// The gas body.
    pub body: String,
    /// Centre (m).
    pub centre: Vec<f64>,
}

/// A point probe: the particle nearest to `position` at t = 0, followed.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    /// Reference position (m).
    pub position: Vec<f64>,
    /// Fields recorded.
    pub fields: Vec<Field>,
    /// Restrict the search to this body. Default: all.
    #[serde(default)]
    pub body: Option<String>,
}

/// A spatial profile written as CSV.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Path of the profile.
    pub path: ProfilePath,
    /// Fields sampled (profile-only fields: `hoop_stress`, `radial_stress`).
    pub fields: Vec<ProfileField>,
    /// Times (s) at which it is written. Default: the end.
    #[serde(default)]
    pub times: Option<Vec<f64>>,
    /// Bodies sampled. Default: all.
    #[serde(default)]
    pub bodies: Option<Vec<String>>,
    /// Particles within this distance of a line count (m). Default: half the spacing.
    #[serde(default)]
    pub tolerance: Option<f64>,
}

/// Profile geometry.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ProfilePath {
    /// Particles near the segment from `start` to `end`, ordered by arc length.
    Line {
        /// Start (m).
        start: Vec<f64>,
        /// End (m).
        end: Vec<f64>,
    },
    /// All particles ordered by distance to `centre`.
    Radial {
        /// Centre (m).
        centre: Vec<f64>,
    },
}

/// Fields of a profile.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ProfileField {
    /// Density (kg/m³).
    Density,
    /// Velocity along the line or radius (m/s).
    Velocity,
    /// Pressure (Pa).
    Pressure,
    /// Specific internal energy (J/kg).
    InternalEnergy,
    /// Displacement along the line or radius (m).
    Displacement,
    /// Hoop stress about the radial profile's centre (Pa).
    HoopStress,
    /// Radial stress about the radial profile's centre (Pa).
    RadialStress,
    /// Mean stress tr σ/3 (Pa, tension positive).
    MeanStress,
}

impl ProfileField {
    /// The CSV column name.
    pub fn name(self) -> &'static str {
        match self {
            ProfileField::Density => "density",
            ProfileField::Velocity => "velocity",
            ProfileField::Pressure => "pressure",
            ProfileField::InternalEnergy => "internal_energy",
            ProfileField::Displacement => "displacement",
            ProfileField::HoopStress => "hoop_stress",
            ProfileField::RadialStress => "radial_stress",
            ProfileField::MeanStress => "mean_stress",
        }
    }
}

/// A PNG line plot.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plot {
    /// Column on the x axis: `time` for series, `s` or `r` for profiles.
    pub x: String,
    /// Columns on the y axis.
    pub y: Vec<String>,
    /// Title. Default: the plot's name.
    #[serde(default)]
    pub title: Option<String>,
    /// y-axis label. Default: the first column's name.
    #[serde(default)]
    pub y_label: Option<String>,
}

/// Checkpoints.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// Steps between checkpoints.
    pub every: u64,
}

/// One sweep axis.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepAxis {
    /// Dotted key path overridden, e.g. `loads.top.kind.pressure.magnitude`.
    pub key: String,
    /// Values the key takes, one case each.
    pub values: Vec<toml::Value>,
    /// Case labels, one per value. Default: the values written out.
    #[serde(default)]
    pub labels: Option<Vec<String>>,
    /// Each value a table of keys set in the table at `key` (nested tables merged in turn),
    /// the rest of that table as written: `values = [{}, { cohesion = 10e3 }]` varies one
    /// parameter of a material. Default false: each value replaces the one at `key`.
    #[serde(default)]
    pub merge: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fragment_sizes_fall_in_bins_of_doubling_width() {
        let bins: Vec<usize> = [
            1,
            2,
            3,
            4,
            7,
            8,
            1023,
            1024,
            (1 << 20) - 1,
            1 << 20,
            5_000_000,
        ]
        .into_iter()
        .map(fragment_size_bin)
        .collect();
        assert_eq!(bins, vec![0, 1, 1, 2, 2, 3, 9, 10, 19, 20, 20]);
        let row = fragment_size_row([1, 1, 3, 40, 2]);
        assert_eq!(row.len(), FRAGMENT_SIZE_BINS + 1);
        assert_eq!(&row[..6], &[2.0, 2.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(row[FRAGMENT_SIZE_BINS], 40.0);
        let cols = Quantity::FragmentSizes.columns(3);
        assert_eq!(cols.len(), row.len());
        assert_eq!(
            [&cols[0], &cols[1], &cols[2], &cols[20], &cols[21]],
            [
                "fragment_sizes.n1",
                "fragment_sizes.n2_3",
                "fragment_sizes.n4_7",
                "fragment_sizes.n1048576_up",
                "fragment_sizes.largest"
            ]
        );
    }
}
