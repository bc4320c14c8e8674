//! The forward model with distorters (docs/MODEL.md "Beyond the paper"): complex voltages, time dependence
//! `e^{jωt}`, demodulated against the coil current.
//!
//! `Ũ_i = U_i + Σ_planes U_i^image + Σ_spheres Ũ_i^sphere`, where
//! - `U_i` is the undistorted voltage of eq. 3 from the layout's [`ForwardModel`] (any field
//!   model the forward model implements);
//! - a plane adds the field of coil i's mirror image. The image of a coil whose field is
//!   symmetric about its axis (the dipole, a loop, a solenoid: its turns are symmetric about
//!   its centre plane) is the same coil at the
//!   mirrored centre with axis `M n_i` (conductor) or `−M n_i` (ferromagnetic),
//!   [`PlaneDistorter::image_moment`](super::distorter::PlaneDistorter::image_moment); the images of a layout form an image layout with its own
//!   forward model, so they use the coil's field model unchanged. A spiral's image is its track
//!   mirrored point by point with the current reversed (conductor) or kept (ferromagnetic),
//!   [`CoilField::mirrored`]: a spiral of the other winding sense. Plane images are real (in phase);
//! - a sphere adds the field of its induced dipole `m̃ = α V H0`, `H0 = B_i(c)/μ0` at its centre c
//!   (taken uniform over the sphere), `α` of [`super::sphere_polarizability`] at coil i's
//!   frequency. `B_i(c)` comes from the forward model ([`ForwardModel::axis_gradients_at`] /
//!   volts per tesla), so it works with any field model.
//!
//! A distorter sees only the transmitters' fields, not another distorter's. The in-phase part
//! `Re Ũ_i` is what the tracker's solver fits; the quadrature part `Im Ũ_i` is reported. Every
//! image and sphere moment is precomputed, so one evaluation costs one dipole per channel and
//! distorter on top of the undistorted model.

use super::coil_field::CoilField;
use super::constants::{MU0, MU0_OVER_4PI};
use super::direction::angles_from_axis;
use super::distorter::{Distorter, check_sensor_position};
use super::error::{Result, SimError};
use super::forward_model::ForwardModel;
use super::layout::Layout;
use glam::DVec3;

/// A sphere's induced dipole per channel, as scaled moments `k = vpt_i · μ0/4π · m̃` (V·m³).
#[derive(Clone, Debug)]
struct SphereTerm {
    centre: DVec3,
    k_re: Vec<DVec3>,
    k_im: Vec<DVec3>,
}

/// The distorted forward model of a layout with distorters.
#[derive(Clone, Debug)]
pub struct DistortedModel {
    direct: ForwardModel,
    images: Vec<ForwardModel>,
    spheres: Vec<SphereTerm>,
    distorters: Vec<Distorter>,
}

/// The image of a layout's coils across a plane: the same coils at the mirrored centres with the
/// image axes, [`PlaneDistorter::image_moment`](super::distorter::PlaneDistorter::image_moment).
///
/// This is exact for coils whose field is symmetric about their axis (dipole, loop, solenoid). A
/// square spiral's mirror image winds the other way, which no coil of a layout describes: its
/// channel in [`image_model`] carries the mirrored filaments ([`CoilField::mirrored`]) instead.
pub fn image_layout(layout: &Layout, plane: &super::distorter::PlaneDistorter) -> Result<Layout> {
    let mut out = layout.clone();
    out.distorters.clear();
    out.electronics = None;
    out.name = format!("{} (image)", layout.name);
    for (i, c) in out.coils.iter_mut().enumerate() {
        let axis = plane.image_moment(c.axis());
        let (phi, theta) = angles_from_axis(axis).ok_or_else(|| {
            SimError::invalid(format!("coil {}", i + 1), "the coil axis has no direction")
        })?;
        c.position = plane.mirror_point(c.position);
        c.phi = phi;
        c.theta = theta;
    }
    Ok(out)
}

/// The forward model of the images of `layout`'s coils in `plane`: [`image_layout`], with every
/// spiral channel's field replaced by the spiral's exact mirror image (its filaments mirrored,
/// the current reversed for a conductor).
pub fn image_model(
    layout: &Layout,
    plane: &super::distorter::PlaneDistorter,
) -> Result<ForwardModel> {
    let mut model = ForwardModel::new(&image_layout(layout, plane)?)?;
    let sign = match plane.material {
        super::distorter::PlaneMaterial::Conductor => -1.0,
        super::distorter::PlaneMaterial::Ferromagnetic => 1.0,
    };
    for (i, c) in layout.coils.iter().enumerate() {
        if c.model == super::field_model::FieldModel::Spiral {
            model.set_channel_field(
                i,
                CoilField::new(c).mirrored(plane.point, plane.normal, sign),
            );
        }
    }
    Ok(model)
}

impl DistortedModel {
    /// The distorted model of a validated layout.
    pub fn new(layout: &Layout) -> Result<Self> {
        let direct = ForwardModel::new(layout)?;
        let n = direct.n_coils();
        let mut images = Vec::new();
        let mut spheres = Vec::new();
        let mut b = vec![DVec3::ZERO; n];
        for d in &layout.distorters {
            match d {
                Distorter::Plane(p) => images.push(image_model(layout, p)?),
                Distorter::Sphere(s) => {
                    direct.axis_gradients_at(s.centre, &mut b)?;
                    let mut k_re = Vec::with_capacity(n);
                    let mut k_im = Vec::with_capacity(n);
                    for (i, g) in b.iter().enumerate() {
                        let f = layout.coil_frequency_hz(i);
                        let vpt = layout.sensor.volts_per_tesla(f);
                        // g = vpt · B_i(c); H0 = B_i(c)/μ0; m̃ = α V H0; k = vpt μ0/4π m̃.
                        let h0 = *g / vpt / MU0;
                        let alpha = s.polarizability(f);
                        let m = h0 * s.volume_m3();
                        let scale = vpt * MU0_OVER_4PI;
                        k_re.push(m * (alpha.re * scale));
                        k_im.push(m * (alpha.im * scale));
                    }
                    spheres.push(SphereTerm {
                        centre: s.centre,
                        k_re,
                        k_im,
                    });
                }
            }
        }
        Ok(Self {
            direct,
            images,
            spheres,
            distorters: layout.distorters.clone(),
        })
    }

    /// Number of channels.
    pub fn n_coils(&self) -> usize {
        self.direct.n_coils()
    }

    /// The undistorted model (the tracker's own).
    pub fn undistorted(&self) -> &ForwardModel {
        &self.direct
    }

    /// In-phase and quadrature voltages (V) of every channel for a sensor at `position` (m) with
    /// unit axis `axis`. Errors when the sensor is inside a sphere, behind a plane or on a coil.
    pub fn voltages_at(
        &self,
        position: DVec3,
        axis: DVec3,
        in_phase: &mut [f64],
        quadrature: &mut [f64],
    ) -> Result<()> {
        check_sensor_position(&self.distorters, position)?;
        self.direct.voltages_at(position, axis, in_phase)?;
        quadrature.iter_mut().for_each(|q| *q = 0.0);
        let n = self.n_coils();
        for image in &self.images {
            image.add_voltages_at(position, axis, in_phase)?;
        }
        for s in &self.spheres {
            let d = position - s.centre;
            let r2 = d.length_squared();
            let inv_r2 = 1.0 / r2;
            let inv_r3 = inv_r2 * inv_r2.sqrt();
            let nd3 = 3.0 * axis.dot(d) * inv_r2;
            for i in 0..n {
                let (kr, ki) = (s.k_re[i], s.k_im[i]);
                in_phase[i] += inv_r3 * (nd3 * kr.dot(d) - axis.dot(kr));
                quadrature[i] += inv_r3 * (nd3 * ki.dot(d) - axis.dot(ki));
            }
        }
        Ok(())
    }
}
