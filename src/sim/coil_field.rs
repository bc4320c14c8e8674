//! The field of one transmitter coil under its [`FieldModel`], in world coordinates: the coil's
//! own-frame field (axis +z) rotated by `world_from_coil = R_z(Φ) R_y(Θ)`, whose columns are
//! `u = ∂n/∂Θ`, `v = n × u` (= ∂n/∂Φ / sin Θ) and `n` (eq. 6's axis).
//!
//! `B(x) = R b(Rᵀ(x − r))` and `∂B/∂x = R (∂b/∂x) Rᵀ`. The dipole has its own fast path in
//! [`super::forward_model::ForwardModel`]; this type serves the other models (and the dipole, for
//! checks).

use super::constants::MU0_OVER_4PI;
use super::field_model::FieldModel;
use super::layout::TransmitterCoil;
use super::loop_field::LoopFilament;
use super::segment_family::PolylineQuadrature;
use super::solenoid::Solenoid;
use super::spiral::{polyline_vector_area, spiral_vertices};
use glam::{DMat3, DVec3};

/// The own-frame field source of a coil.
#[derive(Debug, Clone)]
enum Source {
    Dipole(f64),
    Loop(LoopFilament),
    Solenoid(Solenoid),
    /// The track (its families summed by quadrature, [`super::segment_family`]) and I_t (A).
    Spiral {
        track: PolylineQuadrature,
        current_a: f64,
    },
}

/// One coil's field model, ready to evaluate.
#[derive(Debug, Clone)]
pub struct CoilField {
    model: FieldModel,
    source: Source,
    centre: DVec3,
    world_from_coil: DMat3,
}

/// `world_from_coil = R_z(φ) R_y(θ)`: columns `u`, `v`, `n(φ, θ)`.
pub fn world_from_coil(phi: f64, theta: f64) -> DMat3 {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    DMat3::from_cols(
        DVec3::new(ct * cp, ct * sp, -st),
        DVec3::new(-sp, cp, 0.0),
        DVec3::new(st * cp, st * sp, ct),
    )
}

impl CoilField {
    /// The field model of `coil` (validated: see [`super::layout::Layout::validate`]).
    pub fn new(coil: &TransmitterCoil) -> Self {
        let g = &coil.geometry;
        let source = match coil.model {
            FieldModel::Dipole => Source::Dipole(coil.moment_magnitude()),
            FieldModel::Loop => Source::Loop(LoopFilament {
                radius_m: coil.radius_m,
                current_a: coil.turns * coil.current_a,
            }),
            FieldModel::Solenoid => Source::Solenoid(Solenoid::new(
                coil.radius_m,
                g.inner_radius_m.unwrap_or(coil.radius_m),
                coil.height_m,
                coil.turns.round().max(1.0) as usize,
                g.layers.max(1) as usize,
                coil.current_a,
            )),
            FieldModel::Spiral => Source::Spiral {
                track: PolylineQuadrature::new(spiral_vertices(g)),
                current_a: coil.current_a,
            },
        };
        Self {
            model: coil.model,
            source,
            centre: coil.position,
            world_from_coil: world_from_coil(coil.phi, coil.theta),
        }
    }

    /// The mirror image of this coil in the plane through `point` with unit normal `normal`, its
    /// current times `current_sign` (−1: the image in a perfect conductor, +1: in a
    /// ferromagnetic half-space). Every filament point `x` goes to `M x` about the plane
    /// (`M = I − 2 n̂n̂ᵀ`, a reflection, so no rotation of the coil reproduces it): the image's
    /// frame is the rotation `R' = M R D` with `D = diag(1, 1, −1)` and its own-frame vertices
    /// are `D p`, so that `centre' + R' D p = M (centre + R p)` about the plane. The
    /// axisymmetric models are symmetric under `D` (a loop maps onto itself, a solenoid's turns
    /// lie symmetric about its centre plane); a spiral's layers swap. Exact for every model:
    /// the image moment is `−current_sign · M m`.
    pub fn mirrored(&self, point: DVec3, normal: DVec3, current_sign: f64) -> CoilField {
        let n = normal.normalize();
        let m = DMat3::IDENTITY - 2.0 * DMat3::from_cols(n * n.x, n * n.y, n * n.z);
        let d = DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0));
        let source = match &self.source {
            Source::Dipole(k) => Source::Dipole(k * current_sign),
            Source::Loop(l) => Source::Loop(LoopFilament {
                radius_m: l.radius_m,
                current_a: l.current_a * current_sign,
            }),
            Source::Solenoid(s) => Source::Solenoid(s.with_current_scaled(current_sign)),
            Source::Spiral { track, current_a } => Source::Spiral {
                track: PolylineQuadrature::new(track.vertices().iter().map(|&p| d * p).collect()),
                current_a: current_a * current_sign,
            },
        };
        CoilField {
            model: self.model,
            source,
            centre: self.centre - 2.0 * (self.centre - point).dot(n) * n,
            world_from_coil: m * self.world_from_coil * d,
        }
    }

    /// The field model.
    pub fn model(&self) -> FieldModel {
        self.model
    }

    /// The coil's moment in its own frame (A·m²): `m ẑ` for the axisymmetric models, `I` times
    /// the vector area of the track for the spiral.
    pub fn moment_local(&self) -> DVec3 {
        match &self.source {
            Source::Dipole(m) => DVec3::Z * *m,
            Source::Loop(l) => DVec3::Z * l.moment(),
            Source::Solenoid(s) => DVec3::Z * s.moment(),
            Source::Spiral { track, current_a } => {
                polyline_vector_area(track.vertices()) * *current_a
            }
        }
    }

    /// The moment in world coordinates (A·m²).
    pub fn moment(&self) -> DVec3 {
        self.world_from_coil * self.moment_local()
    }

    /// The filaments in world coordinates (m): each a polyline; a loop or turn is sampled at
    /// `circle_vertices` points (closed: the first repeated at the end). Empty for the dipole.
    pub fn filaments(&self, circle_vertices: usize) -> Vec<Vec<DVec3>> {
        let to_world = |p: DVec3| self.centre + self.world_from_coil * p;
        let circle = |r: f64, z: f64| -> Vec<DVec3> {
            (0..=circle_vertices)
                .map(|k| {
                    let a = std::f64::consts::TAU * (k % circle_vertices) as f64
                        / circle_vertices as f64;
                    to_world(DVec3::new(r * a.cos(), r * a.sin(), z))
                })
                .collect()
        };
        match &self.source {
            Source::Dipole(_) => Vec::new(),
            Source::Loop(l) => vec![circle(l.radius_m, 0.0)],
            Source::Solenoid(s) => s.turns().map(|(r, z)| circle(r, z)).collect(),
            Source::Spiral { track, .. } => {
                vec![track.vertices().iter().map(|&p| to_world(p)).collect()]
            }
        }
    }

    /// The loop of a `loop` coil with its centre and `world_from_coil`; `None` for the other
    /// models ([`super::loop_channel_lanes`] evaluates such coils four at a time).
    pub(super) fn as_loop(&self) -> Option<(&LoopFilament, DVec3, DMat3)> {
        match &self.source {
            Source::Loop(l) => Some((l, self.centre, self.world_from_coil)),
            _ => None,
        }
    }

    /// Flux density (T) at `x` (m, world). `None` on a filament (within 1 µm) or at a dipole's
    /// centre.
    #[inline]
    pub fn field(&self, x: DVec3) -> Option<DVec3> {
        let p = self.world_from_coil.transpose() * (x - self.centre);
        let b = match &self.source {
            Source::Dipole(m) => dipole_local(*m, p)?.0,
            Source::Loop(l) => l.field(p)?,
            Source::Solenoid(s) => s.field(p)?,
            Source::Spiral { track, current_a } => track.sum(p)? * (MU0_OVER_4PI * current_a),
        };
        Some(self.world_from_coil * b)
    }

    /// Flux density (T) and its gradient `∂B_a/∂x_b` (T/m) at `x` (m, world).
    #[inline]
    pub fn field_and_gradient(&self, x: DVec3) -> Option<(DVec3, DMat3)> {
        let r = self.world_from_coil;
        let p = r.transpose() * (x - self.centre);
        let (b, g) = match &self.source {
            Source::Dipole(m) => dipole_local(*m, p)?,
            Source::Loop(l) => l.field_and_gradient(p)?,
            Source::Solenoid(s) => s.field_and_gradient(p)?,
            Source::Spiral { track, current_a } => {
                let (b, g) = track.sum_and_gradient(p)?;
                let k = MU0_OVER_4PI * current_a;
                (b * k, g * k)
            }
        };
        Some((r * b, r * g * r.transpose()))
    }

    /// Flux density (T) at `x` (m, world) and the gradient of its component along the unit
    /// vector `axis`, `∇(axis·B)` (T/m): the two factors of a sensor's voltage derivatives
    /// (`∂U/∂n ∝ B`, `∂U/∂x ∝ ∇(n·B)`). With `R = world_from_coil` and `p = Rᵀ(x − r)`,
    /// `∇_x(n·B) = R ∇_p((Rᵀn)·b)`. The spiral sums it directly (a vector per segment instead of
    /// a 3×3 matrix); the other models contract their gradient, `(∂B/∂x)ᵀ n`.
    #[inline]
    pub fn field_and_axis_gradient(&self, x: DVec3, axis: DVec3) -> Option<(DVec3, DVec3)> {
        if let Source::Spiral { track, current_a } = &self.source {
            let r = self.world_from_coil;
            let rt = r.transpose();
            let (b, gn) = track.sum_and_axis_gradient(rt * (x - self.centre), rt * axis)?;
            let k = MU0_OVER_4PI * current_a;
            return Some((r * (b * k), r * (gn * k)));
        }
        let (b, g) = self.field_and_gradient(x)?;
        Some((b, g.transpose() * axis))
    }
}

/// The dipole `m ẑ` at `p` with its gradient (eq. 1).
fn dipole_local(m: f64, p: DVec3) -> Option<(DVec3, DMat3)> {
    let moment = DVec3::Z * m;
    let b = super::dipole::dipole_field(DVec3::ZERO, moment, p)?;
    let g = super::dipole::dipole_gradient(DVec3::ZERO, moment, p)?;
    Some((b, g))
}
