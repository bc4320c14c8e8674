//! The channels of a layout whose coils are all under the `loop` model, four coils at a time:
//! each coil's turn in its own frame is one lane of `super::loop_lanes`.
//!
//! A loop's field at a point is Bulirsch's `cel` iteration (a square root and a division a
//! step, each step waiting on the one before), so one coil at a time leaves the CPU's vector
//! units and most of its pipelines idle. Here the point is taken into each coil's frame as
//! [`CoilField::field`] does, the four coils' iterations run side by side, and each lane's field
//! is turned back into the world frame and into a voltage as the scalar path turns it: the same
//! operations in the same order, so every voltage and derivative equals the scalar path's to the
//! bit (`loop_channel_lanes_equal_the_scalar_channels_to_the_bit`). Where a point is within 1 µm
//! of a wire the lanes give up and the caller's scalar path names the coil.
//!
//! Measured in `benches/field_models.rs` (`voltages_8_channels_loop`,
//! `derivatives_8_channels_loop`).

use super::coil_field::CoilField;
use super::forward_model::ChannelDerivatives;
use super::loop_field::{LoopFilament, assemble};
use super::loop_lanes::{LANES, TurnLanes, axial_derivatives4, axial_parts4};
use glam::{DMat3, DVec3};

/// One loop channel: its turn, where it sits, and its volts per tesla.
#[derive(Clone, Debug)]
struct LoopChannel {
    filament: LoopFilament,
    centre: DVec3,
    world_from_coil: DMat3,
    volts_per_tesla: f64,
}

/// Every channel of a layout of loops, evaluated four at a time (see the module documentation).
#[derive(Clone, Debug)]
pub struct LoopChannelLanes {
    channels: Vec<LoopChannel>,
}

/// The point `x` (m, world) in a channel's frame, with its distance from the axis: exactly as
/// [`CoilField::field`] and [`LoopFilament::field`] compute them.
#[inline]
fn local(ch: &LoopChannel, x: DVec3) -> (DVec3, f64) {
    let p = ch.world_from_coil.transpose() * (x - ch.centre);
    (p, (p.x * p.x + p.y * p.y).sqrt())
}

impl LoopChannelLanes {
    /// The lanes of `channels` (each channel's field model and volts per tesla, in channel
    /// order) when every one is a loop and there are at least two; `None` otherwise.
    pub fn new<'a>(channels: impl Iterator<Item = (Option<&'a CoilField>, f64)>) -> Option<Self> {
        let channels: Option<Vec<LoopChannel>> = channels
            .map(|(field, volts_per_tesla)| {
                let (filament, centre, world_from_coil) = field?.as_loop()?;
                Some(LoopChannel {
                    filament: *filament,
                    centre,
                    world_from_coil,
                    volts_per_tesla,
                })
            })
            .collect();
        channels
            .filter(|c| c.len() >= 2)
            .map(|channels| Self { channels })
    }

    /// The four lanes of the channels from `first` (fewer at the end) at `x`: the turns and the
    /// point in each one's frame, and how many lanes are real.
    fn lanes_at(&self, first: usize, x: DVec3) -> (TurnLanes, [DVec3; LANES], [f64; LANES], usize) {
        let real = (self.channels.len() - first).min(LANES);
        let mut t = TurnLanes::default();
        let mut p = [DVec3::ZERO; LANES];
        let mut rho = [0.0; LANES];
        for l in 0..LANES {
            // Padding lanes repeat the last real channel (any finite point would do).
            let ch = &self.channels[first + l.min(real - 1)];
            (p[l], rho[l]) = local(ch, x);
            t.radius_m[l] = ch.filament.radius_m;
            t.current_a[l] = ch.filament.current_a;
            t.rho_m[l] = rho[l];
            t.z_m[l] = p[l].z;
        }
        (t, p, rho, real)
    }

    /// The voltage of every channel at sensor `position` (m) with unit `axis` into `out`, as
    /// `ForwardModel::voltages_at` computes them one channel at a time; `false` (and `out`
    /// unspecified) when the position is within 1 µm of a wire.
    pub fn voltages(&self, position: DVec3, axis: DVec3, out: &mut [f64]) -> bool {
        debug_assert_eq!(out.len(), self.channels.len());
        for first in (0..self.channels.len()).step_by(LANES) {
            let (t, p, _, real) = self.lanes_at(first, position);
            let Some((bz, hs)) = axial_parts4(&t, real) else {
                return false;
            };
            for l in 0..real {
                let ch = &self.channels[first + l];
                let b = DVec3::new(hs[l] * p[l].x, hs[l] * p[l].y, bz[l]);
                out[first + l] = ch.volts_per_tesla * axis.dot(ch.world_from_coil * b);
            }
        }
        true
    }

    /// The derivatives of every channel ([`ChannelDerivatives`]) as `ForwardModel::derivatives_at`
    /// computes them one channel at a time; `false` (and `out` unspecified) when the position is
    /// within 1 µm of a wire.
    pub fn derivatives(
        &self,
        position: DVec3,
        axis: DVec3,
        out: &mut [ChannelDerivatives],
    ) -> bool {
        debug_assert_eq!(out.len(), self.channels.len());
        for first in (0..self.channels.len()).step_by(LANES) {
            let (t, p, rho, real) = self.lanes_at(first, position);
            let Some([bz, hs, bzr, bzz]) = axial_derivatives4(&t, real) else {
                return false;
            };
            for l in 0..real {
                let ch = &self.channels[first + l];
                let r = ch.world_from_coil;
                let (b, g) = assemble(p[l], rho[l], bz[l], hs[l], bzr[l], bzz[l]);
                let (b, g) = (r * b, r * g * r.transpose());
                let gn = g.transpose() * axis;
                let c = ch.volts_per_tesla;
                let d_axis = b * c;
                out[first + l] = ChannelDerivatives {
                    voltage: axis.dot(d_axis),
                    d_position: gn * c,
                    d_axis,
                };
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::field_model::FieldModel;
    use super::super::forward_model::ForwardModel;
    use super::super::presets::preset;
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Layouts of loops — preset b (8 coils: two full groups of lanes) and its first 6 and 5
    /// coils (a padded last group), each coil's radius and current changed so that no two lanes
    /// are alike — at random points from 1 mm to 1 m from the coils, in their planes and on
    /// their axes: every voltage and derivative of the lanes equals the scalar channel's to the
    /// bit, and a point 0.3 µm from a wire makes the lanes give up while the scalar path errs.
    #[test]
    fn loop_channel_lanes_equal_the_scalar_channels_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [8, 6, 5] {
            let mut layout = preset("b").unwrap();
            layout.coils.truncate(n);
            for (i, c) in layout.coils.iter_mut().enumerate() {
                c.model = FieldModel::Loop;
                c.radius_m *= 1.0 + 0.05 * i as f64;
                c.turns += i as f64;
            }
            let lanes = ForwardModel::new(&layout).unwrap();
            assert!(lanes.has_loop_lanes(), "{n} coils");
            let scalar = lanes.clone().without_lanes();
            assert!(!scalar.has_loop_lanes());
            let (mut u_l, mut u_s) = (vec![0.0; n], vec![0.0; n]);
            let mut d_l = vec![ChannelDerivatives::default(); n];
            let mut d_s = d_l.clone();
            for case in 0..3000 {
                let c = &layout.coils[case % n];
                let (u, k) = {
                    let r = super::super::coil_field::world_from_coil(c.phi, c.theta);
                    (r.x_axis, r.z_axis)
                };
                let x = match case % 4 {
                    // Near the axis of a coil.
                    0 => c.position + k * rng.random_range(-0.3..0.3) + u * 1e-9,
                    // In a coil's plane, inside and outside the turn.
                    1 => c.position + u * c.radius_m * rng.random_range(0.0..3.0),
                    // Next to a wire (0.1 to 2 mm).
                    2 => {
                        c.position
                            + u * (c.radius_m + rng.random_range(1e-4..2e-3))
                            + k * rng.random_range(-1e-3..1e-3)
                    }
                    _ => DVec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.0..1.0),
                    ),
                };
                let phi = rng.random_range(-3.0..3.0);
                let theta: f64 = rng.random_range(0.0..3.1);
                let axis = DVec3::new(
                    theta.sin() * f64::cos(phi),
                    theta.sin() * f64::sin(phi),
                    theta.cos(),
                );
                let ok_l = lanes.voltages_at(x, axis, &mut u_l);
                let ok_s = scalar.voltages_at(x, axis, &mut u_s);
                assert_eq!(ok_l.is_ok(), ok_s.is_ok(), "{x}");
                if ok_s.is_ok() {
                    let bits = |u: &[f64]| u.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&u_l), bits(&u_s), "{n} coils at {x}");
                }
                lanes.derivatives_at(x, axis, &mut d_l).unwrap();
                scalar.derivatives_at(x, axis, &mut d_s).unwrap();
                for (a, b) in d_l.iter().zip(&d_s) {
                    let bits = |d: &ChannelDerivatives| {
                        [
                            d.voltage,
                            d.d_position.x,
                            d.d_position.y,
                            d.d_position.z,
                            d.d_axis.x,
                            d.d_axis.y,
                            d.d_axis.z,
                        ]
                        .map(f64::to_bits)
                    };
                    assert_eq!(bits(a), bits(b), "{n} coils at {x}");
                }
            }
            // On a wire: the lanes give up, the model errs (naming the coil), as the scalar one.
            let c = &layout.coils[n - 1];
            let r = super::super::coil_field::world_from_coil(c.phi, c.theta);
            let x = c.position + r.x_axis * (c.radius_m + 3e-7);
            let axis = DVec3::Z;
            let e_l = lanes
                .voltages_at(x, axis, &mut u_l)
                .unwrap_err()
                .to_string();
            let e_s = scalar
                .voltages_at(x, axis, &mut u_s)
                .unwrap_err()
                .to_string();
            assert_eq!(e_l, e_s);
            assert!(lanes.derivatives_at(x, axis, &mut d_l).is_err());
        }
    }
}
