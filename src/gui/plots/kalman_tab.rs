//! The Kalman tab: options, Start / Cancel, the true / raw / filtered traces of one pose component
//! over time, and the position errors over time (a 6-DOF sensor: its position, rotation or roll
//! error); the smoothed ones once the run has finished.

use super::calibration_tab::run_buttons_ui;
use super::{
    PlotsState, legend_clear_of_rising_data, panel_plot, plot_title_ui, record_rect,
    stale_run_note_ui,
};
use crate::gui::commands::AppCommand;
use crate::gui::export::ExportKind;
use crate::gui::panel_context::PanelContext;
use crate::gui::run_events::ExperimentKind;
use crate::gui::run_options::RunOptions;
use crate::gui::scene::PATH_COLORS;
use crate::sim::Layout;
use egui::RichText;
use egui_plot::{Line, LineStyle, PlotPoints};

const COMPONENTS: [&str; 5] = ["x (mm)", "y (mm)", "z (mm)", "φ (°)", "θ (°)"];

/// The error a 6-DOF sensor's error plot shows over time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum KalmanError6 {
    /// `|x_est − x_true|`, mm.
    #[default]
    Position,
    /// The rotation angle of `R_est R_trueᵀ`, degrees.
    Rotation,
    /// The signed roll error about the true mean coil axis, degrees.
    Roll,
}

impl KalmanError6 {
    const ALL: [KalmanError6; 3] = [Self::Position, Self::Rotation, Self::Roll];

    fn label(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Rotation => "rotation",
            Self::Roll => "roll",
        }
    }

    /// The axis label and unit.
    fn axis(self) -> (&'static str, &'static str) {
        match self {
            Self::Position => ("position error (mm)", "mm"),
            Self::Rotation => ("rotation error (°)", "°"),
            Self::Roll => ("roll error (°)", "°"),
        }
    }

    /// The error in display units.
    fn of(self, e: &crate::sim::pose6::Pose6Errors) -> f64 {
        match self {
            Self::Position => e.position_m * 1e3,
            Self::Rotation => e.rotation_rad.to_degrees(),
            Self::Roll => e.roll_rad.to_degrees(),
        }
    }

    /// Its RMS in `r`.
    fn rms(self, r: &crate::experiments::kalman6_experiment::Rms6Errors) -> f64 {
        match self {
            Self::Position => r.position_rms_mm,
            Self::Rotation => r.rotation_rms_deg,
            Self::Roll => r.roll_rms_deg,
        }
    }
}

/// Draws the tab.
pub fn kalman_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    options: &mut RunOptions,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let kind = ExperimentKind::Kalman;
    let st = cx.runs.get(kind);
    let o = &mut options.kalman;
    ui.label(RichText::new(
        "Tracking a moving sensor with the current layout (paper section 4.3): 100 s from (0, 0, 350) mm at \
         (1, 2, 3) mm/s, angles from (−180°, −180°) at (1, 2) °/s, sampled at the rate below (the paper: 1 Hz, \
         100 samples); each solve starts at the previous estimate; a constant-velocity Kalman filter smooths \
         the raw poses.",
    ).small());
    ui.add_enabled_ui(!st.is_running(), |ui| {
        ui.horizontal(|ui| {
            let l = ui.label("noise");
            if cx.doc.layout.electronics.is_some() {
                // The chain sets the noise (as `emtsim experiment kalman` on such a layout).
                ui.label("the layout's measurement chain")
                    .labelled_by(l.id)
                    .on_hover_text(
                        "The layout has [electronics]: each sample is sampled, demodulated and \
                         quantised by its chain (Electronics section), and the filter's R \
                         follows the chain's noise",
                    );
            } else {
                ui.add(
                    egui::DragValue::new(&mut o.noise_dbw)
                        .speed(0.5)
                        .range(-250.0..=0.0)
                        .suffix(" dBW"),
                )
                .labelled_by(l.id)
                .on_hover_text("Noise per channel in dBW (the paper: −100 dBW)");
            }
            let l = ui.label("seed");
            ui.add(egui::DragValue::new(&mut o.seed))
                .labelled_by(l.id)
                .on_hover_text("Noise seed");
        });
        rate_ui(o, &cx.doc.layout, ui);
        process_noise_ui(o, !cx.doc.layout.sensor_coils.is_empty(), ui);
    });
    run_buttons_ui(cx, kind, ui, cmds, None, ExportKind::KalmanCsv);
    let six_dof = st.outcome.as_ref().is_some_and(|o| o.kalman6.is_some());
    if six_dof {
        ui.label(
            RichText::new(
                "A 6-DOF sensor: the error-state filter on SO(3) with the roll following the yaw \
                 (the CLI's `experiment kalman` on this layout). Its traces show the position and \
                 the direction (φ, θ) of the sensor's mean coil axis; the error plot and the \
                 rotation and roll RMS are its whole orientation's.",
            )
            .small()
            .weak(),
        );
    } else if st.outcome.is_some() {
        ui.label(
            RichText::new(
                "|Δφ|+|Δθ| is the paper's measure: where the axis passes a pole (θ = 0° or 180°, \
                 here at t = 0 s and 90 s) φ is undefined and a single sample can dominate its RMS. \
                 The axis angle is the error of the sensor's direction.",
            )
            .small()
            .weak(),
        );
    }
    let pts = &st.kalman_points;
    if pts.is_empty() {
        return;
    }
    stale_run_note_ui(
        cx,
        kind,
        ui,
        "these traces are of the layout as it was when the run started; run it again for the \
         layout as it is now",
    );
    ui.horizontal(|ui| {
        ui.label("component");
        for (i, c) in COMPONENTS.iter().enumerate() {
            ui.selectable_value(&mut plots.kalman_component, i, *c);
        }
    });
    let comp = plots.kalman_component.min(4);
    let h = ((ui.available_height() - 60.0) / 2.0).clamp(160.0, 360.0);
    let id = "kalman-traces";
    plot_title_ui(
        ui,
        id,
        &format!("Kalman: {} over time", COMPONENTS[comp]),
        cmds,
    );
    let series = |f: &dyn Fn(&crate::gui::run_events::KalmanPoint) -> [f64; 5]| -> Vec<[f64; 2]> {
        pts.iter().map(|p| [p.t_s, f(p)[comp]]).collect()
    };
    let truth = series(&|p| p.truth.to_mm_deg());
    let raw = series(&|p| p.raw.to_mm_deg());
    let filt = series(&|p| p.filtered.to_mm_deg());
    // The RTS smoother's track, once the run has finished (it needs every sample).
    let track = st.smoothed_track();
    let smooth: Vec<[f64; 2]> = track
        .iter()
        .map(|(t, p, _)| [*t, p.to_mm_deg()[comp]])
        .collect();
    let smooth_e: Vec<[f64; 2]> = track.iter().map(|(t, _, e)| [*t, *e]).collect();
    let resp = panel_plot(id, h, plots.grid)
        .legend(legend_clear_of_rising_data())
        .x_axis_label("t (s)")
        .y_axis_label(COMPONENTS[comp])
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(
                Line::new("true", PlotPoints::new(truth))
                    .color(PATH_COLORS[0])
                    .width(2.0),
            );
            p.line(Line::new("raw", PlotPoints::new(raw)).color(PATH_COLORS[1]));
            p.line(
                Line::new("filtered", PlotPoints::new(filt))
                    .color(PATH_COLORS[2])
                    .width(2.0),
            );
            smoothed_line_ui(p, "smoothed", smooth);
        });
    record_rect(plots, id, resp.response.rect);
    let six_dof_points = pts.iter().all(|p| p.errors6.is_some());
    let measure = if six_dof_points {
        ui.horizontal(|ui| {
            ui.label("error");
            for m in KalmanError6::ALL {
                ui.selectable_value(&mut plots.kalman_error6, m, m.label());
            }
        });
        plots.kalman_error6
    } else {
        KalmanError6::Position
    };
    let (y_label, unit) = measure.axis();
    let id = "kalman-errors";
    plot_title_ui(ui, id, &format!("Kalman: {} over time", y_label), cmds);
    // Once the run has finished, each error series is named with its RMS over the run (the
    // core's figures, as the report's plot does); not while it runs, since egui_plot keys a
    // series' shown/hidden state on its name.
    // The raw, filtered and smoothed RMS of the finished run, one- or 6-DOF.
    let outcome = st.outcome.as_ref();
    let run6 = outcome.and_then(|o| o.kalman6.as_deref());
    let rms: Option<[f64; 3]> = match (outcome.and_then(|o| o.kalman.as_deref()), run6) {
        (Some(r), _) => Some([
            r.raw.position_rms_mm,
            r.filtered.position_rms_mm,
            r.smoothed.position_rms_mm,
        ]),
        (None, Some(r)) => Some([
            measure.rms(&r.raw),
            measure.rms(&r.filtered),
            measure.rms(&r.smoothed),
        ]),
        (None, None) => None,
    };
    let named = |name: &str, rms: Option<f64>| match rms {
        Some(v) => format!("{name} (RMS {v:.2} {unit})"),
        None => name.to_string(),
    };
    type Series = Vec<[f64; 2]>;
    let (raw_e, filt_e, smooth_e): (Series, Series, Series) = if six_dof_points {
        let pick = |k: usize| -> Vec<[f64; 2]> {
            pts.iter()
                .filter_map(|p| Some([p.t_s, measure.of(&p.errors6?[k])]))
                .collect()
        };
        let smooth = run6
            .map(|r| {
                r.samples
                    .iter()
                    .filter_map(|s| Some([s.t_s, measure.of(&s.smoothed_errors?)]))
                    .collect()
            })
            .unwrap_or_default();
        (pick(0), pick(1), smooth)
    } else {
        (
            pts.iter().map(|p| [p.t_s, p.raw_error_mm]).collect(),
            pts.iter().map(|p| [p.t_s, p.filtered_error_mm]).collect(),
            smooth_e,
        )
    };
    let resp = panel_plot(id, h, plots.grid)
        .legend(legend_clear_of_rising_data())
        .x_axis_label("t (s)")
        .y_axis_label(y_label)
        .include_y(0.0)
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(
                Line::new(named("raw", rms.map(|r| r[0])), PlotPoints::new(raw_e))
                    .color(PATH_COLORS[1]),
            );
            p.line(
                Line::new(
                    named("filtered", rms.map(|r| r[1])),
                    PlotPoints::new(filt_e),
                )
                .color(PATH_COLORS[2])
                .width(2.0),
            );
            smoothed_line_ui(p, &named("smoothed", rms.map(|r| r[2])), smooth_e);
        });
    record_rect(plots, id, resp.response.rect);
}

/// The samples per second along the track (the CLI's `--rate-hz`), on a logarithmic drag over
/// its valid range; with a measurement chain, a button for the chain's update rate.
fn rate_ui(o: &mut crate::gui::run_options::KalmanRunOptions, layout: &Layout, ui: &mut egui::Ui) {
    use crate::gui::run_options::KalmanRunOptions;
    use crate::sim::valid_range::KALMAN_RATE_HZ;
    let speed = relative_speed(o.rate_hz);
    ui.horizontal(|ui| {
        let l = ui.label("rate");
        ui.add(
            egui::DragValue::new(&mut o.rate_hz)
                .range(KALMAN_RATE_HZ.min..=KalmanRunOptions::MAX_RATE_HZ)
                .speed(speed)
                .suffix(" Hz"),
        )
        .labelled_by(l.id)
        .on_hover_text(
            "Samples per second along the track's 100 s (the paper: 1 Hz; here at most 100 Hz, \
             the CLI's `--rate-hz` to 1000 Hz). Each sample is an independent measurement, so a \
             faster tracker gives the filter more to average.",
        );
        let samples =
            crate::experiments::kalman_experiment::Trajectory::paper_every(1.0 / o.rate_hz)
                .map_or(0, |t| t.samples);
        ui.label(RichText::new(format!("{samples} samples")).weak());
        if layout.electronics.is_some()
            && ui
                .button("chain's rate")
                .on_hover_text(
                    "The update rate of the layout's measurement chain (Electronics section): one \
                     demodulation window a sample (at most 100 Hz here)",
                )
                .clicked()
            && let crate::gui::electronics_panel::ChainSummary::Ready { update_rate_hz, .. } =
                crate::gui::electronics_panel::chain_summary(layout)
        {
            o.rate_hz = update_rate_hz.min(KalmanRunOptions::MAX_RATE_HZ);
        }
        if o.rate_hz != 1.0
            && ui
                .add(egui::Button::new("paper's").small())
                .on_hover_text("1 Hz, 100 samples")
                .clicked()
        {
            o.rate_hz = 1.0;
        }
    });
}

/// The filter's process noise (the CLI's `--process-accel-mm-s2`, `--process-accel-deg-s2`),
/// on drags over their valid ranges whose speed is 1 % of the value (the useful values span
/// decades).
fn process_noise_ui(
    o: &mut crate::gui::run_options::KalmanRunOptions,
    six_dof: bool,
    ui: &mut egui::Ui,
) {
    use crate::gui::run_options::KalmanRunOptions;
    use crate::sim::valid_range::{PROCESS_ACCEL_DEG_S2, PROCESS_ACCEL_MM_S2};
    // The angular noise shown is the filter's default for the sensor until it is set.
    let mut deg = o.deg_s2_for(six_dof);
    let speeds = (relative_speed(o.process_accel_mm_s2), relative_speed(deg));
    ui.horizontal(|ui| {
        let l = ui.label("process noise");
        ui.add(
            egui::DragValue::new(&mut o.process_accel_mm_s2)
                .range(PROCESS_ACCEL_MM_S2.min..=PROCESS_ACCEL_MM_S2.max)
                .speed(speeds.0)
                .suffix(" mm/s²"),
        )
        .labelled_by(l.id)
        .on_hover_text(
            "White acceleration of x, y, z per interval (mm/s²). Small: the filter trusts its \
             constant-velocity model and averages over many samples; large: it follows the raw \
             solves. The true motion here has constant velocity.",
        );
        let angles = ui
            .add(
                egui::DragValue::new(&mut deg)
                    .range(PROCESS_ACCEL_DEG_S2.min..=PROCESS_ACCEL_DEG_S2.max)
                    .speed(speeds.1)
                    .suffix(" °/s²"),
            )
            .on_hover_text(if six_dof {
                "White angular acceleration of the rotation vector per interval (°/s²; the \
                 6-DOF filter's default 0.1: this trajectory's rotation turns by about 0.09 °/s²)"
            } else {
                "White angular acceleration of φ and θ per interval (°/s²)"
            });
        if angles.changed() {
            o.process_accel_deg_s2 = Some(deg);
        }
        let defaults = KalmanRunOptions::default();
        let is_default = o.process_accel_mm_s2 == defaults.process_accel_mm_s2
            && o.process_accel_deg_s2.is_none();
        if ui
            .add_enabled(!is_default, egui::Button::new("default").small())
            .on_hover_text("The filter of `emtsim experiment kalman` without options")
            .clicked()
        {
            o.process_accel_mm_s2 = defaults.process_accel_mm_s2;
            o.process_accel_deg_s2 = None;
        }
    });
}

/// A drag speed of 1 % of `value` a point (at least 1e-4, so that 0 can be left).
fn relative_speed(value: f64) -> f64 {
    (0.01 * value.abs()).max(1e-4)
}

/// The smoothed series, dashed (it lies close to the filtered one); nothing while the run goes on.
fn smoothed_line_ui(p: &mut egui_plot::PlotUi<'_>, name: &str, points: Vec<[f64; 2]>) {
    if points.is_empty() {
        return;
    }
    p.line(
        Line::new(name, PlotPoints::new(points))
            .color(PATH_COLORS[3])
            .style(LineStyle::dashed_dense())
            .width(1.5),
    );
}
