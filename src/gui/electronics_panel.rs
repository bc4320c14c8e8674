//! The Electronics section of the layout panel: the optional measurement chain (`[electronics]`,
//! README "Metal and electronics") and the per-coil drive frequencies. A checkbox turns the
//! chain on or off; every field is edited in the file's units; each edit is one
//! [`AppCommand::EditLayout`] (one undo step per widget drag). Beside the fields the core's
//! [`MeasurementChain`] gives the update rate and the white-noise prediction of the amplitude σ
//! (the jitter the chain buys), with its warnings and errors; nothing here computes physics.

use super::commands::AppCommand;
use super::layout_panel::number_field;
use crate::sim::Layout;
use crate::sim::measurement_chain::{Electronics, MeasurementChain, Multiplexing, WindowPath};
use egui::{RichText, Ui};

/// The chain a user switches on: 100 kHz, 5000-sample windows (20 updates a second with
/// frequency multiplexing), no ADC, no mains, and the white-noise density whose amplitude σ is
/// the paper's (−100 dBW, 10 µV): `σ_amp = density·√(f_s/2)·√(2/N)`, so
/// `density = σ_amp·√(N/f_s)` ≈ 2.24 µV/√Hz. Switching the chain on keeps the jitter.
pub fn default_electronics() -> Electronics {
    let (fs, n) = (100_000.0, 5000);
    let sigma_amp = crate::sim::NoiseModel::Dbw(crate::sim::constants::PAPER_NOISE_DBW).sigma_v();
    Electronics {
        sample_rate_hz: fs,
        window_samples: n,
        noise_density_v_per_sqrt_hz: sigma_amp * (n as f64 / fs).sqrt(),
        adc_bits: None,
        adc_range_v: None,
        mains_hz: None,
        mains_amplitude_v: 0.0,
    }
}

/// What the core says of the layout's chain: update rate, amplitude σ, multiplexing and
/// warnings; or why it cannot run.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainSummary {
    /// No `[electronics]`: the paper's white noise on each amplitude.
    Off,
    /// The chain.
    Ready {
        /// Complete updates per second (`f_s/N` FDM, `f_s/(N·K)` TDM).
        update_rate_hz: f64,
        /// White-noise prediction of each amplitude's σ, V.
        amplitude_sigma_v: f64,
        /// Frequency or time multiplexing.
        multiplexing: Multiplexing,
        /// The core's warnings (non-integer cycles in the window).
        warnings: Vec<String>,
        /// How a window is made, which sets what it costs.
        window_path: WindowPath,
    },
    /// The core rejects the chain.
    Error(String),
}

/// The core's summary of `layout`'s chain ([`MeasurementChain::new`]).
pub fn chain_summary(layout: &Layout) -> ChainSummary {
    match MeasurementChain::new(layout) {
        Ok(None) => ChainSummary::Off,
        Ok(Some(c)) => ChainSummary::Ready {
            update_rate_hz: c.update_rate_hz(),
            amplitude_sigma_v: c.amplitude_sigma_v(),
            multiplexing: c.multiplexing(),
            warnings: c.warnings().to_vec(),
            window_path: c.window_path(),
        },
        Err(e) => ChainSummary::Error(e.to_string()),
    }
}

/// Per-coil frequencies for frequency multiplexing: `f_k = f_0 + k·Δ` with `Δ` the smallest
/// multiple of the window's resolution `f_s/N` of at least 1 kHz, and `f_0` the layout's
/// frequency rounded to that resolution (so every coil has an integer number of cycles).
pub fn spread_frequencies(layout: &Layout, e: &Electronics) -> Vec<f64> {
    let res = e.sample_rate_hz / e.window_samples.max(1) as f64;
    let step = (1000.0 / res).ceil().max(1.0) * res;
    let f0 = (layout.frequency_hz / res).round().max(1.0) * res;
    (0..layout.coils.len())
        .map(|k| f0 + k as f64 * step)
        .collect()
}

fn push(layout: Layout, merge: Option<egui::Id>, cmds: &mut Vec<AppCommand>) {
    cmds.push(AppCommand::EditLayout {
        layout: Box::new(layout),
        merge,
    });
}

/// Draws the Electronics section.
pub fn electronics_ui(layout: &Layout, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let mut on = layout.electronics.is_some();
    if ui
        .checkbox(&mut on, "measurement chain ([electronics])")
        .on_hover_text(
            "Sample the sensor signal, add white noise, mains and ADC, demodulate each coil's \
             amplitude over a window. Off: the paper's white noise on each amplitude.",
        )
        .changed()
    {
        let mut l = layout.clone();
        l.electronics = on.then(default_electronics);
        push(l, None, cmds);
    }
    if let Some(e) = &layout.electronics {
        chain_fields_ui(layout, e, ui, cmds);
    }
    // The per-coil frequencies matter with a chain (FDM or TDM) or once a coil has its own.
    if layout.electronics.is_some() || layout.coils.iter().any(|c| c.frequency_hz.is_some()) {
        frequencies_ui(layout, ui, cmds);
    }
    summary_ui(layout, ui);
}

fn chain_fields_ui(layout: &Layout, e: &Electronics, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let mut n = e.clone();
    let mut merge = None;
    let mut changed = false;
    egui::Grid::new("electronics-grid")
        .num_columns(2)
        .show(ui, |ui| {
            let mut field = |ui: &mut Ui, name: &str, v: &mut f64, speed: f64, range| {
                ui.label(name);
                let r = number_field(ui, v, speed, range, &format!("electronics: {name}"), 90.0);
                if r.changed() {
                    merge = Some(r.id);
                    changed = true;
                }
                ui.end_row();
            };
            field(
                ui,
                "sample rate (Hz)",
                &mut n.sample_rate_hz,
                (e.sample_rate_hz * 0.01).max(1.0),
                1.0..=1.0e9,
            );
            let mut window = n.window_samples as f64;
            field(ui, "window (samples)", &mut window, 10.0, 2.0..=1.0e7);
            n.window_samples = window.round() as usize;
            let mut density_nv = n.noise_density_v_per_sqrt_hz * 1e9;
            let speed = (density_nv * 0.01).max(0.01);
            field(
                ui,
                "white noise (nV/√Hz)",
                &mut density_nv,
                speed,
                0.0..=1.0e9,
            );
            n.noise_density_v_per_sqrt_hz = density_nv * 1e-9;
        });
    ui.horizontal(|ui| {
        let mut adc = n.adc_bits.is_some();
        if ui
            .checkbox(&mut adc, "ADC")
            .on_hover_text("Quantise each sample; a sample beyond ±range is an error")
            .changed()
        {
            changed = true;
            (n.adc_bits, n.adc_range_v) = if adc {
                (Some(16), Some(2.0))
            } else {
                (None, None)
            };
        }
        if let (Some(bits), Some(range)) = (n.adc_bits, n.adc_range_v) {
            let mut b = f64::from(bits);
            let r = number_field(ui, &mut b, 0.1, 1.0..=32.0, "ADC bits", 40.0);
            ui.label("bits ±");
            let mut rv = range;
            let r2 = number_field(ui, &mut rv, 0.01, 1e-9..=1e6, "ADC range (V)", 60.0);
            ui.label("V");
            if r.changed() || r2.changed() {
                changed = true;
                merge = Some(if r.changed() { r.id } else { r2.id });
                n.adc_bits = Some(b.round() as u32);
                n.adc_range_v = Some(rv);
            }
        }
    });
    ui.horizontal(|ui| {
        let mut mains = n.mains_hz.is_some();
        if ui
            .checkbox(&mut mains, "mains")
            .on_hover_text("Mains interference: the fundamental and its 2nd and 3rd harmonics")
            .changed()
        {
            changed = true;
            n.mains_hz = mains.then_some(50.0);
            n.mains_amplitude_v = if mains { 1e-4 } else { 0.0 };
        }
        if let Some(f) = n.mains_hz {
            let mut fv = f;
            let r = number_field(ui, &mut fv, 1.0, 1.0..=1.0e4, "mains frequency (Hz)", 44.0);
            ui.label("Hz");
            let mut a_uv = n.mains_amplitude_v * 1e6;
            let r2 = number_field(
                ui,
                &mut a_uv,
                1.0,
                0.0..=1.0e9,
                "mains amplitude (µV)",
                60.0,
            );
            ui.label("µV");
            if r.changed() || r2.changed() {
                changed = true;
                merge = Some(if r.changed() { r.id } else { r2.id });
                n.mains_hz = Some(fv);
                n.mains_amplitude_v = a_uv * 1e-6;
            }
        }
    });
    if changed && n != *e {
        let mut l = layout.clone();
        l.electronics = Some(n);
        push(l, merge, cmds);
    }
}

fn frequencies_ui(layout: &Layout, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.horizontal(|ui| {
        ui.label("Drive frequencies");
        if let Some(e) = &layout.electronics
            && ui
                .small_button("spread (FDM)")
                .on_hover_text(
                    "Give every coil its own frequency, 1 kHz apart on the window's frequency \
                     grid (frequency multiplexing: one window per update)",
                )
                .clicked()
        {
            let mut l = layout.clone();
            for (c, f) in l.coils.iter_mut().zip(spread_frequencies(layout, e)) {
                c.frequency_hz = Some(f);
            }
            push(l, None, cmds);
        }
        if layout.coils.iter().any(|c| c.frequency_hz.is_some())
            && ui
                .small_button("all at f")
                .on_hover_text(
                    "Every coil at the transmitter frequency f (time multiplexing with a chain)",
                )
                .clicked()
        {
            let mut l = layout.clone();
            for c in &mut l.coils {
                c.frequency_hz = None;
            }
            push(l, None, cmds);
        }
    });
    egui::Grid::new("coil-frequency-grid")
        .num_columns(4)
        .spacing([6.0, 2.0])
        .show(ui, |ui| {
            for (i, c) in layout.coils.iter().enumerate() {
                let k = i + 1;
                let mut f = layout.coil_frequency_hz(i);
                let mut own = c.frequency_hz.is_some();
                ui.label(format!("coil {k}"));
                let t = ui
                    .checkbox(&mut own, "own")
                    .on_hover_text("Own frequency (else the transmitter's f)");
                let r = ui
                    .add_enabled_ui(own, |ui| {
                        number_field(
                            ui,
                            &mut f,
                            10.0,
                            1.0..=1.0e7,
                            &format!("coil {k} frequency (Hz)"),
                            80.0,
                        )
                    })
                    .inner;
                ui.label("Hz");
                if t.changed() || r.changed() {
                    let mut l = layout.clone();
                    l.coils[i].frequency_hz = own.then_some(f);
                    push(l, r.changed().then_some(r.id), cmds);
                }
                if i % 2 == 1 {
                    ui.end_row();
                }
            }
        });
}

fn summary_ui(layout: &Layout, ui: &mut Ui) {
    match chain_summary(layout) {
        ChainSummary::Off => {
            ui.label(
                RichText::new(
                    "No chain: the noise level below is the white noise on each amplitude.",
                )
                .small()
                .weak(),
            );
        }
        ChainSummary::Ready {
            update_rate_hz,
            amplitude_sigma_v,
            multiplexing,
            warnings,
            window_path,
        } => {
            let how = match multiplexing {
                Multiplexing::Frequency => "frequency multiplexing",
                Multiplexing::Time => "time multiplexing",
            };
            egui::Grid::new("chain-summary")
                .num_columns(2)
                .show(ui, |ui| {
                    ui.strong("update rate");
                    ui.strong("amplitude σ (white noise)");
                    ui.end_row();
                    ui.label(format!("{update_rate_hz:.3} Hz"))
                        .on_hover_text(format!("{how}: f_s/N per update (FDM) or f_s/(N·K) (TDM)"));
                    // The level of the paper's AWGN with this σ (σ = 10^(L/20) V), as the core's
                    // summaries give it.
                    let dbw = if amplitude_sigma_v > 0.0 {
                        format!("  (= AWGN at {:.2} dBW)", 20.0 * amplitude_sigma_v.log10())
                    } else {
                        String::new()
                    };
                    ui.label(format!("{:.3} µV{dbw}", amplitude_sigma_v * 1e6))
                        .on_hover_text(
                            "The chain's white-noise prediction σ·√(2/N) of each demodulated \
                     amplitude: the jitter this update rate buys (a longer window: slower \
                     updates, less jitter)",
                        );
                    ui.end_row();
                });
            ui.label(
                RichText::new(format!(
                    "{how}; while noise is on, the chain's noise replaces the noise level below"
                ))
                .small()
                .weak(),
            );
            window_path_ui(window_path, ui);
            for w in warnings {
                ui.colored_label(ui.visuals().warn_fg_color, format!("warning: {w}"));
            }
        }
        ChainSummary::Error(e) => {
            ui.colored_label(ui.visuals().error_fg_color, format!("Error: {e}"));
        }
    }
}

/// One line on how the chain makes a window, and so what it costs: the sampled window by
/// blocks is about four times the periodic one, which round frequencies buy.
fn window_path_ui(path: WindowPath, ui: &mut Ui) {
    let (text, hover) = match path {
        WindowPath::Linear => (
            "window: from the amplitudes (no samples drawn)".to_owned(),
            "Without an ADC, or with one whose step is below the white noise (dithered), the \
             amplitudes' noise follows from the window's fit directly: about 1 µs a pose.",
        ),
        WindowPath::SampledPeriodic { period_samples } => (
            format!(
                "window: every sample drawn; the frequencies repeat every {period_samples} samples"
            ),
            "The ADC's step is above the white noise, so each sample is drawn and rounded. The \
             fitted frequencies repeat within half the window, so the signal is made over one \
             period and the samples folded onto it: about 8 multiply–adds a sample.",
        ),
        WindowPath::SampledBlocks => (
            "window: every sample drawn, the signal made over the whole window".to_owned(),
            "The ADC's step is above the white noise, so each sample is drawn and rounded. The \
             fitted frequencies do not repeat within half the window (their common period is \
             longer), so the signal is made over the whole window: about four times the cost \
             of frequencies that repeat (e.g. multiples of 100 Hz at 100 kHz repeat every \
             1000 samples).",
        ),
    };
    ui.label(RichText::new(text).small().weak())
        .on_hover_text(hover);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    #[test]
    fn the_default_chain_is_valid_and_its_sigma_is_the_white_noise_limit() {
        let mut l = preset("b").unwrap();
        assert_eq!(chain_summary(&l), ChainSummary::Off);
        let e = default_electronics();
        l.electronics = Some(e.clone());
        for (c, f) in l
            .coils
            .iter_mut()
            .zip(spread_frequencies(&preset("b").unwrap(), &e))
        {
            c.frequency_hz = Some(f);
        }
        match chain_summary(&l) {
            ChainSummary::Ready {
                update_rate_hz,
                amplitude_sigma_v,
                multiplexing,
                warnings,
                window_path,
            } => {
                // No ADC: no samples drawn.
                assert_eq!(window_path, WindowPath::Linear);
                // FDM: f_s/N = 20 Hz; integer cycles: σ_amp = σ_sample √(2/N) (README).
                assert_eq!(multiplexing, Multiplexing::Frequency);
                assert!((update_rate_hz - 20.0).abs() < 1e-12);
                let expected = e.sample_sigma_v() * (2.0 / 5000.0_f64).sqrt();
                assert!(
                    (amplitude_sigma_v / expected - 1.0).abs() < 1e-9,
                    "{amplitude_sigma_v} vs {expected}"
                );
                assert!(warnings.is_empty(), "{warnings:?}");
            }
            other => panic!("{other:?}"),
        }
        // All coils at one frequency: time multiplexing, K windows per update.
        for c in &mut l.coils {
            c.frequency_hz = None;
        }
        match chain_summary(&l) {
            ChainSummary::Ready { update_rate_hz, .. } => {
                assert!((update_rate_hz - 20.0 / l.coils.len() as f64).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
    }

    /// A 16-bit ADC whose step is above the white noise samples every window: by periods for
    /// coils 100 Hz apart at 100 kHz (1000 samples, within half the 5000-sample window), by
    /// blocks for coils 20 Hz apart (their common period is the whole window); dithered by a
    /// white noise above the step, the window is linear again.
    #[test]
    fn the_summary_tells_which_frequencies_make_the_sampled_window_cheap() {
        let mut l = preset("b").unwrap();
        let e = Electronics {
            adc_bits: Some(16),
            // A step of 3.05 mV, six times the samples' white noise (0.5 mV).
            adc_range_v: Some(100.0),
            ..default_electronics()
        };
        assert!(e.adc_step_v().unwrap() > e.sample_sigma_v(), "{e:?}");
        l.electronics = Some(e.clone());
        let path = |l: &Layout| match chain_summary(l) {
            ChainSummary::Ready { window_path, .. } => window_path,
            other => panic!("{other:?}"),
        };
        for (i, c) in l.coils.iter_mut().enumerate() {
            c.frequency_hz = Some(1000.0 + 100.0 * i as f64);
        }
        assert_eq!(
            path(&l),
            WindowPath::SampledPeriodic {
                period_samples: 1000
            }
        );
        for (i, c) in l.coils.iter_mut().enumerate() {
            c.frequency_hz = Some(1000.0 + 20.0 * i as f64);
        }
        assert_eq!(path(&l), WindowPath::SampledBlocks);
        l.electronics = Some(Electronics {
            noise_density_v_per_sqrt_hz: 10.0 * e.adc_step_v().unwrap() / 50_000f64.sqrt(),
            ..e
        });
        assert_eq!(path(&l), WindowPath::Linear);
    }

    #[test]
    fn spread_frequencies_sit_on_the_window_grid_one_khz_apart() {
        let l = preset("b").unwrap();
        let e = Electronics {
            window_samples: 3000,
            ..default_electronics()
        };
        let f = spread_frequencies(&l, &e);
        let res = 100_000.0 / 3000.0;
        for w in f.windows(2) {
            assert!(w[1] - w[0] >= 1000.0);
            assert!(w[1] - w[0] < 1000.0 + res);
        }
        for v in f {
            let cycles = v / res;
            assert!((cycles - cycles.round()).abs() < 1e-9, "{v}");
        }
    }
}
