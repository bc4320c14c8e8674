//! The plots panel: tabs of plots (egui_plot) and tables. Each exportable plot records its screen
//! rectangle so "Export plot as PNG" can crop the window screenshot to it.

pub mod axis_ticks;
mod calibration_tab;
mod histograms;
pub mod kalman_tab;
mod layers;
mod optimisation_tab;
mod protocol_tab;
mod slice;
mod summary;

pub use histograms::{Histogram, histogram};
pub use optimisation_tab::best_and_held_out_text;

use super::commands::AppCommand;
use super::export::{ExportKind, PlotId};
use super::file_dialog::FilePurpose;
use super::panel_context::PanelContext;
use super::run_options::RunOptions;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The tabs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub enum PlotTab {
    /// The Table 3 summary.
    #[default]
    Summary,
    /// Error histograms.
    Histograms,
    /// Error per z layer.
    Layers,
    /// Heat map of one z layer.
    Slice,
    /// Calibration convergence.
    Calibration,
    /// Kalman traces.
    Kalman,
    /// Optimisation history.
    Optimisation,
    /// The standard accuracy protocol.
    Protocol,
}

impl PlotTab {
    /// All tabs in order.
    pub const ALL: [PlotTab; 8] = [
        PlotTab::Summary,
        PlotTab::Histograms,
        PlotTab::Layers,
        PlotTab::Slice,
        PlotTab::Calibration,
        PlotTab::Kalman,
        PlotTab::Optimisation,
        PlotTab::Protocol,
    ];

    /// The tab's title.
    pub fn label(self) -> &'static str {
        match self {
            PlotTab::Summary => "Summary",
            PlotTab::Histograms => "Histograms",
            PlotTab::Layers => "Layers",
            PlotTab::Slice => "Slice",
            PlotTab::Calibration => "Calibration",
            PlotTab::Kalman => "Kalman",
            PlotTab::Optimisation => "Optimise",
            PlotTab::Protocol => "Protocol",
        }
    }

    /// What the tab shows, in a few words (the help window's list of tabs).
    pub fn description(self) -> &'static str {
        match self {
            PlotTab::Summary => "Table 3 of the current layout, beside the paper's",
            PlotTab::Histograms => "the errors' distributions (linear, log bins or CDF)",
            PlotTab::Layers => "mean and p95 per z layer",
            PlotTab::Slice => "a heat map of one z layer",
            PlotTab::Calibration => "the coil-pose calibration as it converges",
            PlotTab::Kalman => "the tracking experiment's traces and errors",
            PlotTab::Optimisation => "the layout optimiser's progress and result",
            PlotTab::Protocol => "the standard accuracy protocol beside the NDI Aurora",
        }
    }
}

/// State of the plots panel.
#[derive(Default)]
pub struct PlotsState {
    /// The tab shown.
    pub tab: PlotTab,
    /// The z layer of the slice map (0-based).
    pub slice_layer: usize,
    /// One colour scale for all layers of the slice map (else each layer its own).
    pub slice_common_scale: bool,
    /// Which Kalman component is plotted (0..5: x, y, z, φ, θ).
    pub kalman_component: usize,
    /// Which error a 6-DOF sensor's Kalman error plot shows.
    pub kalman_error6: kalman_tab::KalmanError6,
    /// Linear bins, log bins or CDF in the histograms tab.
    pub histogram_scale: histograms::HistogramScale,
    /// Screen rectangles of the plots drawn in the last frame.
    pub rects: HashMap<PlotId, egui::Rect>,
    /// How dense the plots' grid lines are.
    pub grid: PlotGrid,
    /// The slice map's texture.
    pub slice_texture: Option<slice::SliceTexture>,
}

/// How dense the plots' grid lines are. egui_plot draws every decade of grid lines down to
/// `grid_spacing`'s lower end (8 px by default), the finest ones nearly transparent, each a
/// feathered strip across the whole plot: with software rendering (llvmpipe) that finest decade
/// cost the histograms tab 6.5 ms a frame (`emtsim bench --gui --tab histograms --gui-compare
/// fine-plot-grid`, README "Screenshots and benchmark").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PlotGrid {
    /// Lines no closer than [`PlotGrid::COARSE_MIN_SPACING_PX`]: the decades a reader uses.
    #[default]
    Coarse,
    /// egui_plot's default (lines down to 8 px apart).
    Fine,
    /// No grid lines (the frame-budget comparison's floor).
    Off,
}

impl PlotGrid {
    /// The closest spacing of the coarse grid's lines, px.
    pub const COARSE_MIN_SPACING_PX: f32 = 24.0;

    /// The least spacing of the labelled ticks on x, px: where egui_plot draws a tick's label at
    /// full strength (its labels fade out from 80 to 60 px).
    pub const X_LABEL_SPACING_PX: f32 = 80.0;

    /// The same on y (egui_plot fades them from 30 to 20 px).
    pub const Y_LABEL_SPACING_PX: f32 = 30.0;
}

/// A plot of the panel `height` px high on the panel's background, without scroll zoom, with
/// the grid `grid`.
pub fn panel_plot<'a>(id: &str, height: f32, grid: PlotGrid) -> egui_plot::Plot<'a> {
    let plot = egui_plot::Plot::new(id)
        .show_background(false)
        .height(height);
    // The coarse grid and the plots without one label their axes at 1–2–5 steps
    // (axis_ticks.rs); the fine grid is egui_plot's own, for the frame-budget comparison.
    let labelled = |plot: egui_plot::Plot<'a>| {
        let min = PlotGrid::COARSE_MIN_SPACING_PX;
        plot.grid_spacing(min..=300.0)
            .x_grid_spacer(move |i| axis_ticks::ticks(i, PlotGrid::X_LABEL_SPACING_PX, min))
            .y_grid_spacer(move |i| axis_ticks::ticks(i, PlotGrid::Y_LABEL_SPACING_PX, min))
            .x_axis_formatter(|m, _| axis_ticks::label(m))
            .y_axis_formatter(|m, _| axis_ticks::label(m))
    };
    match grid {
        PlotGrid::Coarse => labelled(plot),
        PlotGrid::Fine => plot,
        PlotGrid::Off => labelled(plot).show_grid(false),
    }
}

impl PlotsState {
    /// The plots on screen, for the export menu.
    pub fn visible_plot_ids(&self) -> Vec<PlotId> {
        let mut ids: Vec<PlotId> = self.rects.keys().copied().collect();
        ids.sort_unstable();
        ids
    }
}

/// Draws the plots panel.
/// Draws the plots panel from `cx`, with the panel's own state `plots` and the runs' options
/// `options` (both edited in place: they are widget state, not the document).
pub fn plots_panel_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    options: &mut RunOptions,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    plots.rects.clear();
    ui.horizontal_wrapped(|ui| {
        for tab in PlotTab::ALL {
            if ui.selectable_label(plots.tab == tab, tab.label()).clicked() {
                cmds.push(AppCommand::ShowTab(tab));
            }
        }
    });
    ui.separator();
    stale_banner_ui(cx, ui);
    egui::ScrollArea::vertical()
        .id_salt("plots-scroll")
        .auto_shrink([false, false])
        .show(ui, |ui| match plots.tab {
            PlotTab::Summary => summary::summary_ui(cx, ui),
            PlotTab::Histograms => histograms::histograms_ui(cx, plots, ui, cmds),
            PlotTab::Layers => layers::layers_ui(cx, plots, ui, cmds),
            PlotTab::Slice => slice::slice_ui(cx, plots, ui, cmds),
            PlotTab::Calibration => calibration_tab::calibration_ui(cx, plots, options, ui, cmds),
            PlotTab::Kalman => kalman_tab::kalman_ui(cx, plots, options, ui, cmds),
            PlotTab::Optimisation => {
                optimisation_tab::optimisation_ui(cx, plots, options, ui, cmds)
            }
            PlotTab::Protocol => protocol_tab::protocol_ui(cx, plots, options, ui, cmds),
        });
}

fn stale_banner_ui(cx: &PanelContext<'_>, ui: &mut egui::Ui) {
    let acc = &cx.accuracy;
    if acc.shown.is_none() {
        if acc.blocked.is_none() {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("computing the accuracy…");
            });
        }
        return;
    }
    if let Some(b) = &acc.blocked {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            format!("stale: these results are of the last valid layout ({b})"),
        );
    } else if let Some(f) = &acc.failure {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            format!("stale: the newest computation failed ({f})"),
        );
    }
}

/// The hover text of a "failed solves" figure (docs/MODEL.md, "Converged and failed").
pub const FAILED_SOLVES_HELP: &str = "A solve fails when it ends with an RMS residual above 6σ \
     of the noise per channel, or without reaching a minimum. With distorters, or coils whose \
     exact field is solved as a dipole, the residual also holds what the model lacks: the solver \
     found its minimum, the model does not fit the voltages (docs/MODEL.md, \"Converged and \
     failed\").";

/// The colour of a plot's second series beside a first in the filtered path's blue
/// ([`crate::gui::scene::PATH_COLORS`]): the held-out figures, the 95th percentile.
pub const SECOND_SERIES_COLOR: egui::Color32 = egui::Color32::from_rgb(240, 170, 60);

/// The legend of a plot whose curves rise from left to right (the error per layer, the Kalman
/// run's track and errors over time): in the top-left corner, over the low early values, where
/// egui_plot's default top-right corner hid the curves' last, highest points.
pub fn legend_clear_of_rising_data() -> egui_plot::Legend {
    egui_plot::Legend::default().position(egui_plot::Corner::LeftTop)
}

/// A title row above a plot with a PNG export button.
pub fn plot_title_ui(ui: &mut egui::Ui, id: PlotId, title: &str, cmds: &mut Vec<AppCommand>) {
    ui.horizontal(|ui| {
        ui.strong(title);
        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
            if ui
                .small_button("PNG")
                .on_hover_text(format!("Export the plot '{title}' as PNG"))
                .clicked()
            {
                cmds.push(AppCommand::ChooseFile(FilePurpose::Export(
                    ExportKind::PlotPng(id),
                )));
            }
        });
    });
}

/// The warning that a run's records are of an earlier layout than the document's
/// ([`crate::gui::run_state::RunState::is_stale_for`]), followed by `what_now`.
pub fn stale_run_note_ui(
    cx: &PanelContext<'_>,
    kind: crate::gui::run_events::ExperimentKind,
    ui: &mut egui::Ui,
    what_now: &str,
) {
    if cx.runs.get(kind).is_stale_for(&cx.doc.layout) {
        ui.colored_label(ui.visuals().warn_fg_color, format!("stale — {what_now}"));
    }
}

/// Records the rectangle of a drawn plot.
pub fn record_rect(plots: &mut PlotsState, id: PlotId, rect: egui::Rect) {
    plots.rects.insert(id, rect);
}
