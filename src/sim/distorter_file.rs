//! The `[[distorter]]` tables of the layout TOML format (README "Distorters"), mm at the file:
//!
//! ```toml
//! [[distorter]]
//! kind = "sphere"
//! x_mm = 0.0
//! y_mm = 120.0
//! z_mm = 200.0
//! radius_mm = 10.0
//! conductivity_s_per_m = 3.5e7      # aluminium; 0 for a ferrite
//! relative_permeability = 1.0       # > 1 for a ferrite (then conductivity 0)
//!
//! [[distorter]]
//! kind = "plane"
//! x_mm = 0.0                        # a point on the plane
//! y_mm = 0.0
//! z_mm = -50.0
//! normal_x = 0.0                    # unit normal, pointing to the tracker
//! normal_y = 0.0
//! normal_z = 1.0
//! material = "conductor"            # or "ferromagnetic"
//! ```

use super::distorter::{Distorter, PlaneDistorter, PlaneMaterial, SphereDistorter};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The serde form of one [`Distorter`].
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum DistorterDoc {
    /// A sphere.
    Sphere {
        /// Centre x, mm.
        x_mm: f64,
        /// Centre y, mm.
        y_mm: f64,
        /// Centre z, mm.
        z_mm: f64,
        /// Radius, mm.
        radius_mm: f64,
        /// Conductivity, S/m (default 0).
        #[serde(default)]
        conductivity_s_per_m: f64,
        /// Relative permeability (default 1).
        #[serde(default = "one")]
        relative_permeability: f64,
    },
    /// A plane.
    Plane {
        /// A point on the plane, mm.
        x_mm: f64,
        /// y, mm.
        y_mm: f64,
        /// z, mm.
        z_mm: f64,
        /// Normal x.
        normal_x: f64,
        /// Normal y.
        normal_y: f64,
        /// Normal z.
        normal_z: f64,
        /// `conductor` or `ferromagnetic`.
        material: MaterialDoc,
    },
}

/// The plane's material in the file.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MaterialDoc {
    /// Perfect conductor.
    Conductor,
    /// μ → ∞.
    Ferromagnetic,
}

fn one() -> f64 {
    1.0
}

impl From<&DistorterDoc> for Distorter {
    fn from(d: &DistorterDoc) -> Self {
        match *d {
            DistorterDoc::Sphere {
                x_mm,
                y_mm,
                z_mm,
                radius_mm,
                conductivity_s_per_m,
                relative_permeability,
            } => Distorter::Sphere(SphereDistorter {
                centre: DVec3::new(x_mm, y_mm, z_mm) * 1e-3,
                radius_m: radius_mm * 1e-3,
                conductivity_s_per_m,
                relative_permeability,
            }),
            DistorterDoc::Plane {
                x_mm,
                y_mm,
                z_mm,
                normal_x,
                normal_y,
                normal_z,
                material,
            } => {
                // The file's normal need not be unit length; a zero one stays zero and is
                // rejected by the validation.
                let n = DVec3::new(normal_x, normal_y, normal_z);
                Distorter::Plane(PlaneDistorter {
                    point: DVec3::new(x_mm, y_mm, z_mm) * 1e-3,
                    normal: n.try_normalize().unwrap_or(n),
                    material: match material {
                        MaterialDoc::Conductor => PlaneMaterial::Conductor,
                        MaterialDoc::Ferromagnetic => PlaneMaterial::Ferromagnetic,
                    },
                })
            }
        }
    }
}

impl From<&Distorter> for DistorterDoc {
    fn from(d: &Distorter) -> Self {
        match d {
            Distorter::Sphere(s) => DistorterDoc::Sphere {
                x_mm: s.centre.x * 1e3,
                y_mm: s.centre.y * 1e3,
                z_mm: s.centre.z * 1e3,
                radius_mm: s.radius_m * 1e3,
                conductivity_s_per_m: s.conductivity_s_per_m,
                relative_permeability: s.relative_permeability,
            },
            Distorter::Plane(p) => DistorterDoc::Plane {
                x_mm: p.point.x * 1e3,
                y_mm: p.point.y * 1e3,
                z_mm: p.point.z * 1e3,
                normal_x: p.normal.x,
                normal_y: p.normal.y,
                normal_z: p.normal.z,
                material: match p.material {
                    PlaneMaterial::Conductor => MaterialDoc::Conductor,
                    PlaneMaterial::Ferromagnetic => MaterialDoc::Ferromagnetic,
                },
            },
        }
    }
}

/// A file of `[[distorter]]` tables alone (`emtsim experiment distortion --distorter FILE`).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct DistortersDoc {
    #[serde(default)]
    distorter: Vec<DistorterDoc>,
}

/// 1-based line of the `key` in the `index`-th (0-based) `[[distorter]]` table of `text`, or of
/// the table's header when the key is absent; 0 when there is no such table.
pub fn distorter_key_line(text: &str, index: usize, key: &str) -> usize {
    let mut seen = 0usize;
    let mut header = 0;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if l.starts_with('[') {
            if seen == index + 1 {
                break;
            }
            if l.starts_with("[[distorter]]") {
                seen += 1;
                if seen == index + 1 {
                    header = i + 1;
                }
            }
            continue;
        }
        if seen == index + 1 && l.split_once('=').is_some_and(|(k, _)| k.trim() == key) {
            return i + 1;
        }
    }
    header
}

/// Parses a distorter file; `path` is used in error messages only. The distorters are checked
/// against a layout by [`super::distorter::validate_distorters`].
pub fn parse_distorters(
    text: &str,
    path: &std::path::Path,
) -> super::error::Result<Vec<Distorter>> {
    let doc: DistortersDoc = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
            .unwrap_or(0);
        super::error::SimError::File {
            path: path.to_path_buf(),
            line,
            field: "distorter".into(),
            reason: e.message().trim().to_string(),
        }
    })?;
    if doc.distorter.is_empty() {
        return Err(super::error::SimError::File {
            path: path.to_path_buf(),
            line: 0,
            field: "distorter".into(),
            reason: "no [[distorter]] table".into(),
        });
    }
    Ok(doc.distorter.iter().map(Into::into).collect())
}
