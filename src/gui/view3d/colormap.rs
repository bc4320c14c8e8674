//! Perceptual colour maps for the error map of the 3D view and its legend.
//!
//! Each map is a short table of sRGB stops (the published matplotlib values at equal spacing);
//! [`Colormap::sample`] interpolates linearly *in sRGB* between neighbouring stops (as
//! matplotlib's `ListedColormap` does) and returns linear-light [`egui::Rgba`]. A table is used
//! instead of a crate because no maintained colour-map crate targets `egui::Rgba`, and a 9-stop
//! table is within one 8-bit step of the 256-entry original for these smooth maps.

use serde::{Deserialize, Serialize};

/// A sequential colour map from low (t = 0) to high (t = 1) values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Colormap {
    /// matplotlib "viridis": dark purple → blue → green → yellow. Perceptually uniform and
    /// readable with the common colour-vision deficiencies.
    #[default]
    Viridis,
    /// matplotlib "plasma": dark blue → magenta → orange → yellow.
    Plasma,
    /// matplotlib "inferno": black → purple → orange → pale yellow.
    Inferno,
    /// Grey ramp from dark grey to white, for printing.
    Greys,
    /// matplotlib "coolwarm" (Moreland 2009, "Diverging Color Maps for Scientific
    /// Visualization"): blue → light grey → red, for signed values with 0 in the middle.
    CoolWarm,
}

/// The colour given to values that are not finite (NaN, ±inf): failed solves, missing data.
pub const NO_DATA_SRGB: [u8; 3] = [128, 128, 128];

const VIRIDIS: [[u8; 3]; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2d, 0x7b],
    [0x3b, 0x52, 0x8b],
    [0x2c, 0x72, 0x8e],
    [0x21, 0x91, 0x8c],
    [0x28, 0xae, 0x80],
    [0x5e, 0xc9, 0x62],
    [0xad, 0xdc, 0x30],
    [0xfd, 0xe7, 0x25],
];

const PLASMA: [[u8; 3]; 5] = [
    [0x0d, 0x08, 0x87],
    [0x7e, 0x03, 0xa8],
    [0xcc, 0x47, 0x78],
    [0xf8, 0x95, 0x40],
    [0xf0, 0xf9, 0x21],
];

const INFERNO: [[u8; 3]; 5] = [
    [0x00, 0x00, 0x04],
    [0x57, 0x10, 0x6e],
    [0xbc, 0x37, 0x54],
    [0xf9, 0x8e, 0x09],
    [0xfc, 0xff, 0xa4],
];

const GREYS: [[u8; 3]; 2] = [[0x30, 0x30, 0x30], [0xff, 0xff, 0xff]];

/// matplotlib's coolwarm at 0, ¼, ½, ¾ and 1 (its values 0.2298 0.2987 0.7537 … rounded to 8 bits).
const COOLWARM: [[u8; 3]; 5] = [
    [0x3b, 0x4c, 0xc0],
    [0x8d, 0xb0, 0xfe],
    [0xdd, 0xdd, 0xdd],
    [0xf4, 0x9a, 0x7b],
    [0xb4, 0x04, 0x26],
];

impl Colormap {
    /// Every map, in the order a picker shows them.
    pub const ALL: [Colormap; 5] = [
        Colormap::Viridis,
        Colormap::Plasma,
        Colormap::Inferno,
        Colormap::Greys,
        Colormap::CoolWarm,
    ];

    /// The name shown in pickers.
    pub fn name(&self) -> &'static str {
        match self {
            Colormap::Viridis => "viridis",
            Colormap::Plasma => "plasma",
            Colormap::Inferno => "inferno",
            Colormap::Greys => "greys",
            Colormap::CoolWarm => "coolwarm",
        }
    }

    fn stops(&self) -> &'static [[u8; 3]] {
        match self {
            Colormap::Viridis => &VIRIDIS,
            Colormap::Plasma => &PLASMA,
            Colormap::Inferno => &INFERNO,
            Colormap::Greys => &GREYS,
            Colormap::CoolWarm => &COOLWARM,
        }
    }

    /// The sRGB colour (8 bits per channel, gamma encoded) at `t` ∈ [0, 1]; `t` outside is
    /// clamped; a non-finite `t` gives [`NO_DATA_SRGB`].
    pub fn sample_srgb(&self, t: f32) -> [u8; 3] {
        if !t.is_finite() {
            return NO_DATA_SRGB;
        }
        let stops = self.stops();
        let x = t.clamp(0.0, 1.0) * (stops.len() - 1) as f32;
        let i = (x.floor() as usize).min(stops.len() - 2);
        let f = x - i as f32;
        let (a, b) = (stops[i], stops[i + 1]);
        let lerp = |k: usize| (a[k] as f32 + (b[k] as f32 - a[k] as f32) * f).round() as u8;
        [lerp(0), lerp(1), lerp(2)]
    }

    /// The opaque colour at `t` ∈ [0, 1] as linear-light [`egui::Rgba`] (what the 3D view and
    /// egui use); see [`Colormap::sample_srgb`] for clamping and non-finite input.
    pub fn sample(&self, t: f32) -> egui::Rgba {
        let [r, g, b] = self.sample_srgb(t);
        egui::Rgba::from_srgba_unmultiplied(r, g, b, 255)
    }

    /// Colour of `value` on the scale `min..=max` (the legend's range). A degenerate range
    /// (`max <= min`) maps every finite value to the middle of the map.
    pub fn sample_value(&self, value: f32, min: f32, max: f32) -> egui::Rgba {
        let t = if max > min {
            (value - min) / (max - min)
        } else if value.is_finite() {
            0.5
        } else {
            f32::NAN
        };
        self.sample(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_the_published_stops() {
        assert_eq!(Colormap::Viridis.sample_srgb(0.0), [0x44, 0x01, 0x54]);
        assert_eq!(Colormap::Viridis.sample_srgb(1.0), [0xfd, 0xe7, 0x25]);
        assert_eq!(Colormap::Plasma.sample_srgb(0.0), [0x0d, 0x08, 0x87]);
        assert_eq!(Colormap::Inferno.sample_srgb(1.0), [0xfc, 0xff, 0xa4]);
        // Viridis at exactly 0.5 is its middle stop #21918c.
        assert_eq!(Colormap::Viridis.sample_srgb(0.5), [0x21, 0x91, 0x8c]);
    }

    #[test]
    fn clamps_and_flags_non_finite() {
        for map in Colormap::ALL {
            assert_eq!(map.sample_srgb(-3.0), map.sample_srgb(0.0));
            assert_eq!(map.sample_srgb(7.0), map.sample_srgb(1.0));
            assert_eq!(map.sample_srgb(f32::NAN), NO_DATA_SRGB);
            assert_eq!(map.sample_srgb(f32::INFINITY), NO_DATA_SRGB);
        }
    }

    #[test]
    fn midpoint_between_stops_is_the_average() {
        // Halfway between viridis stops 0 and 1 (t = 1/16): the rounded mean of the two stops.
        let c = Colormap::Viridis.sample_srgb(1.0 / 16.0);
        assert_eq!(c, [0x46, 0x17, 0x68]);
    }

    #[test]
    fn linear_sample_round_trips_to_srgb() {
        let lin = Colormap::Viridis.sample(1.0);
        assert_eq!(lin.to_srgba_unmultiplied(), [0xfd, 0xe7, 0x25, 255]);
        assert_eq!(
            Colormap::Greys
                .sample_value(5.0, 0.0, 10.0)
                .to_srgba_unmultiplied()[..3],
            Colormap::Greys.sample_srgb(0.5)
        );
    }
}
