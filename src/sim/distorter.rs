//! Distorters: metal near the tracker (docs/MODEL.md "Beyond the paper"), a conducting or ferrite sphere and a
//! perfectly conducting or ideally ferromagnetic half-space. The fields they add are computed by
//! [`super::distorted_model::DistortedModel`]; this file holds their geometry, materials and
//! checks.

use super::error::{Result, SimError};
use super::layout::Layout;
use super::sphere_polarizability::{
    conductor_polarizability, ferrite_polarizability, skin_depth_m,
};
use glam::DVec3;
use num_complex::Complex64;

/// A sphere of metal or ferrite, small against its distance to the coils.
#[derive(Clone, Debug, PartialEq)]
pub struct SphereDistorter {
    /// Centre, metres.
    pub centre: DVec3,
    /// Radius a, metres.
    pub radius_m: f64,
    /// Conductivity σ, S/m (0 for a ferrite).
    pub conductivity_s_per_m: f64,
    /// Relative permeability μr (1 for a non-magnetic conductor).
    pub relative_permeability: f64,
}

impl SphereDistorter {
    /// Volume `V = 4πa³/3`, m³.
    pub fn volume_m3(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.radius_m.powi(3)
    }

    /// Polarizability α at `frequency_hz` ([`super::sphere_polarizability`]): the conductor's
    /// when σ > 0, else the ferrite's.
    pub fn polarizability(&self, frequency_hz: f64) -> Complex64 {
        if self.conductivity_s_per_m > 0.0 {
            conductor_polarizability(
                self.radius_m,
                skin_depth_m(frequency_hz, self.conductivity_s_per_m),
            )
        } else {
            ferrite_polarizability(self.relative_permeability)
        }
    }
}

/// What a plane's half-space is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlaneMaterial {
    /// Perfect conductor: the normal field vanishes on the surface; image `(m_t, −m_n)`.
    Conductor,
    /// μ → ∞: the tangential field vanishes on the surface; image `(−m_t, m_n)`.
    Ferromagnetic,
}

impl PlaneMaterial {
    /// The file name, `conductor` or `ferromagnetic`.
    pub fn name(&self) -> &'static str {
        match self {
            PlaneMaterial::Conductor => "conductor",
            PlaneMaterial::Ferromagnetic => "ferromagnetic",
        }
    }
}

/// The surface of a half-space of metal; the tracker is on the side its normal points to.
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneDistorter {
    /// A point on the plane, metres.
    pub point: DVec3,
    /// Unit normal, pointing out of the metal.
    pub normal: DVec3,
    /// The material behind the plane.
    pub material: PlaneMaterial,
}

impl PlaneDistorter {
    /// Signed distance of `x` from the plane (m), positive on the normal's side.
    pub fn signed_distance(&self, x: DVec3) -> f64 {
        (x - self.point).dot(self.normal)
    }

    /// The mirror image of the point `x`.
    pub fn mirror_point(&self, x: DVec3) -> DVec3 {
        x - 2.0 * self.signed_distance(x) * self.normal
    }

    /// The reflection `M v = v − 2 (v·n̂) n̂` of a vector (its normal part reversed).
    pub fn reflect(&self, v: DVec3) -> DVec3 {
        v - 2.0 * v.dot(self.normal) * self.normal
    }

    /// The moment (or axis) of a source's image: `M m = (m_t, −m_n)` for a conductor,
    /// `−M m = (−m_t, m_n)` for a ferromagnetic half-space.
    pub fn image_moment(&self, m: DVec3) -> DVec3 {
        match self.material {
            PlaneMaterial::Conductor => self.reflect(m),
            PlaneMaterial::Ferromagnetic => -self.reflect(m),
        }
    }
}

/// One distorter of a layout (`[[distorter]]`).
#[derive(Clone, Debug, PartialEq)]
pub enum Distorter {
    /// `kind = "sphere"`.
    Sphere(SphereDistorter),
    /// `kind = "plane"`.
    Plane(PlaneDistorter),
}

/// Checks the distorters of `layout`: finite values, positive radius, a conductor (σ > 0,
/// μr = 1) or a ferrite (σ = 0, μr > 0, μr ≠ 1) — a sphere that both conducts and is magnetic is
/// not modelled —, unit-length-able normals, no sphere overlapping a coil (centre distance at
/// least radius + `L_min` of eq. 11), every coil on the normal's side of every plane. Field
/// names are `distorter k: key` (1-based k).
pub fn validate_distorters(layout: &Layout) -> Result<()> {
    for (i, d) in layout.distorters.iter().enumerate() {
        let k = i + 1;
        let field = |key: &str| format!("distorter {k}: {key}");
        let finite = |key: &str, v: f64| -> Result<()> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SimError::invalid(
                    field(key),
                    format!("{v} is not a finite number"),
                ))
            }
        };
        match d {
            Distorter::Sphere(s) => {
                finite("x_mm", s.centre.x)?;
                finite("y_mm", s.centre.y)?;
                finite("z_mm", s.centre.z)?;
                finite("radius_mm", s.radius_m)?;
                finite("conductivity_s_per_m", s.conductivity_s_per_m)?;
                finite("relative_permeability", s.relative_permeability)?;
                if s.radius_m <= 0.0 {
                    return Err(SimError::invalid(
                        field("radius_mm"),
                        format!("{} must be positive", s.radius_m * 1e3),
                    ));
                }
                if s.relative_permeability <= 0.0 {
                    return Err(SimError::invalid(
                        field("relative_permeability"),
                        format!("{} must be positive", s.relative_permeability),
                    ));
                }
                let magnetic = s.relative_permeability != 1.0;
                if s.conductivity_s_per_m < 0.0 || (!magnetic && s.conductivity_s_per_m == 0.0) {
                    return Err(SimError::invalid(
                        field("conductivity_s_per_m"),
                        format!(
                            "{} must be positive for a non-magnetic sphere (relative_permeability = 1)",
                            s.conductivity_s_per_m
                        ),
                    ));
                }
                if magnetic && s.conductivity_s_per_m > 0.0 {
                    return Err(SimError::invalid(
                        field("relative_permeability"),
                        format!(
                            "{} with conductivity {} S/m: a sphere that both conducts and is magnetic is not modelled (give a conductor with relative_permeability = 1 or a ferrite with conductivity 0)",
                            s.relative_permeability, s.conductivity_s_per_m
                        ),
                    ));
                }
                for (j, c) in layout.coils.iter().enumerate() {
                    let gap = s.radius_m + c.min_spacing_m();
                    if s.centre.distance(c.position) < gap {
                        return Err(SimError::invalid(
                            field("x_mm"),
                            format!(
                                "the sphere overlaps coil {}: centres {:.3} mm apart, less than radius + coil size {:.3} mm",
                                j + 1,
                                s.centre.distance(c.position) * 1e3,
                                gap * 1e3
                            ),
                        ));
                    }
                }
            }
            Distorter::Plane(p) => {
                finite("x_mm", p.point.x)?;
                finite("y_mm", p.point.y)?;
                finite("z_mm", p.point.z)?;
                finite("normal_x", p.normal.x)?;
                finite("normal_y", p.normal.y)?;
                finite("normal_z", p.normal.z)?;
                if (p.normal.length() - 1.0).abs() > 1e-9 {
                    return Err(SimError::invalid(
                        field("normal_x"),
                        "the normal must have unit length (a zero normal has no direction)",
                    ));
                }
                for (j, c) in layout.coils.iter().enumerate() {
                    if p.signed_distance(c.position) <= 0.0 {
                        return Err(SimError::invalid(
                            field("normal_x"),
                            format!(
                                "coil {} is behind the plane (the tracker must be on the side the normal points to)",
                                j + 1
                            ),
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// Checks a sensor position against the distorters: outside every sphere, in front of every
/// plane. The error names the distorter (1-based) and the position in mm.
pub fn check_sensor_position(distorters: &[Distorter], x: DVec3) -> Result<()> {
    for (i, d) in distorters.iter().enumerate() {
        let bad = match d {
            Distorter::Sphere(s) => {
                (x.distance(s.centre) <= s.radius_m).then_some("is inside the sphere")
            }
            Distorter::Plane(p) => {
                (p.signed_distance(x) <= 0.0).then_some("is behind the plane (on the metal's side)")
            }
        };
        if let Some(why) = bad {
            let mm = x * 1e3;
            return Err(SimError::invalid(
                format!("distorter {}", i + 1),
                format!(
                    "the sensor at ({:.3}, {:.3}, {:.3}) mm {why}",
                    mm.x, mm.y, mm.z
                ),
            ));
        }
    }
    Ok(())
}
