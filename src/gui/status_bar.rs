//! The status bar: what the accuracy computation is doing (with progress and Cancel), the long
//! runs in progress (each with a progress bar and Cancel), and the last message.

use super::commands::AppCommand;
use super::panel_context::PanelContext;
use super::run_events::ExperimentKind;
use egui::{RichText, Ui};

/// Draws the status bar at the bottom of the window.
pub fn status_bar_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    egui::Panel::bottom("status-bar")
        .frame(super::theme::panel_frame(ui.style()))
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                accuracy_status_ui(cx, ui, cmds);
                for kind in ExperimentKind::ALL {
                    let st = cx.runs.get(kind);
                    if st.is_running() {
                        ui.separator();
                        ui.label(format!("{}:", kind.label()));
                        let bar = match st.fraction {
                            Some(f) => egui::ProgressBar::new(f).show_percentage(),
                            None => egui::ProgressBar::new(0.0).animate(true),
                        };
                        ui.add(bar.desired_width(110.0)).on_hover_text(&st.status);
                        if ui
                            .small_button("Cancel")
                            .on_hover_text(format!(
                                "Stop the {} run after its current step",
                                kind.label()
                            ))
                            .clicked()
                        {
                            cmds.push(AppCommand::CancelRun(kind));
                        }
                    }
                }
                super::stream_control::stream_status_ui(cx, ui, cmds);
                if let Some(m) = cx.current_message() {
                    ui.separator();
                    let text = RichText::new(&m.text);
                    if m.error {
                        ui.colored_label(ui.visuals().error_fg_color, text);
                    } else {
                        ui.label(text);
                    }
                }
            });
        });
}

fn accuracy_status_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let acc = &cx.accuracy;
    if let Some(b) = &acc.blocked {
        ui.colored_label(ui.visuals().error_fg_color, "not computed:")
            .on_hover_text(b);
        ui.label(RichText::new(short(b, 70)).weak());
        return;
    }
    if acc.is_running() {
        ui.spinner();
        match acc.progress {
            Some((done, total)) if total > 0 => {
                ui.add(
                    egui::ProgressBar::new(done as f32 / total as f32)
                        .desired_width(110.0)
                        .show_percentage(),
                );
            }
            _ => {
                ui.label("computing accuracy…");
            }
        }
        if ui
            .small_button("Cancel")
            .on_hover_text("Cancel the accuracy computation")
            .clicked()
        {
            cmds.push(AppCommand::CancelAccuracy);
        }
        return;
    }
    if let Some(f) = &acc.failure {
        ui.colored_label(
            ui.visuals().error_fg_color,
            format!("accuracy failed: {}", short(f, 80)),
        )
        .on_hover_text(f);
        return;
    }
    if let Some(r) = &acc.shown {
        let n = r.sweep.poses.len();
        // The first result's latency includes the window's start-up; later ones are the edits'.
        let latency = acc
            .last_latency_s
            .filter(|_| acc.results_received > 1)
            .map(|l| format!(", shown {:.0} ms after the edit", l * 1e3))
            .unwrap_or_default();
        ui.label(format!(
            "accuracy of {n} poses in {:.0} ms{latency}",
            r.elapsed_s * 1e3
        ))
        .on_hover_text(
            "Wall time of the sweep on the worker, and time from the edit to the result on screen",
        );
    }
}

fn short(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n - 1).collect::<String>() + "…"
    }
}
