//! The help window: the panels and the keyboard and mouse shortcuts.

use super::commands::AppCommand;
use super::panel_context::PanelContext;

/// Keyboard shortcuts: (keys, what they do). Also used by docs/WORKBENCH.md.
pub const SHORTCUTS: [(&str, &str); 10] = [
    (
        "Ctrl+Z",
        "undo the last layout or settings edit (a whole drag is one step)",
    ),
    ("Ctrl+Shift+Z, Ctrl+Y", "redo"),
    ("Ctrl+O", "open a layout TOML file"),
    ("Ctrl+S", "save the layout as TOML"),
    ("Ctrl+Shift+S", "save the layout to a typed path"),
    ("Ctrl+E", "export the per-pose errors as CSV"),
    ("Delete", "remove the selected coil"),
    ("F1", "show or hide this help"),
    ("Enter / Esc", "confirm / cancel the typed-path dialog"),
    ("double-click a number", "type a value instead of dragging"),
];

/// Draws the help window when it is open.
pub fn help_window_ui(cx: &PanelContext<'_>, ctx: &egui::Context, cmds: &mut Vec<AppCommand>) {
    let mut open = cx.ui_state.show_help;
    if !open {
        return;
    }
    egui::Window::new("Help: panels and shortcuts")
        .open(&mut open)
        .default_width(560.0)
        .show(ctx, |ui| {
            ui.heading("Panels");
            ui.label("Left — the layout: preset picker, coil table (x, y, z in mm, φ, θ in degrees, radius, turns, current), transmitter and sensor parameters (field model, sensor coils for 6-DOF), electronics (the measurement chain, drive frequencies), distorters (metal spheres and planes), noise and seed, test volume.");
            ui.label("Centre — the 3D view: coils at their real size along their axes, the test volume, the grid coloured by the chosen error and map mode, distorters, Kalman paths, the ghost layouts of a calibration or optimisation (while it runs or its tab is open); paths and ghosts of an earlier layout than the one shown are drawn faint.");
            ui.label(plot_tabs_text());
            ui.label("Bottom — status: accuracy progress, long runs with Cancel, messages.");
            ui.label("Every edit re-runs the accuracy on a worker thread; results of older edits are dropped.");
            ui.add_space(8.0);
            ui.heading("Keyboard");
            egui::Grid::new("help-keys").striped(true).show(ui, |ui| {
                for (k, what) in SHORTCUTS {
                    ui.monospace(k);
                    ui.label(what);
                    ui.end_row();
                }
            });
            ui.add_space(8.0);
            ui.heading("3D view");
            for line in super::view3d::overlay::HELP_TEXT.lines() {
                ui.label(line);
            }
        });
    if !open {
        cmds.push(AppCommand::ShowHelp(false));
    }
}

/// The help's line on the plots panel: every tab with what it shows.
fn plot_tabs_text() -> String {
    let tabs: Vec<String> = super::plots::PlotTab::ALL
        .iter()
        .map(|t| format!("{} ({})", t.label(), t.description()))
        .collect();
    format!("Right — plots, in tabs: {}.", tabs.join(", "))
}
