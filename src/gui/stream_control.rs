//! The *Stream* toggle of the Run menu: the core's virtual tracker (`emtsim stream`,
//! [`crate::igtl::stream_server::StreamServer`]) serving OpenIGTLink `TRANSFORM` messages from
//! the workbench, on a background thread, over the layout, noise and seed of the document as they
//! are when it starts, along the paper's Kalman track (looping). Its settings (port, rate, device
//! name) are view settings, not part of the undoable document. The status bar shows the port, the
//! connected clients and the rate while it runs; switching it off, or closing the app, stops the
//! thread and closes every connection.

use super::commands::AppCommand;
use super::document::Document;
use super::panel_context::PanelContext;
use crate::igtl::stream_server::{StreamOptions, StreamServer, StreamSummary};
use crate::igtl::trajectory::TimedTrajectory;
use egui::{RichText, Ui};
use std::net::{Ipv4Addr, SocketAddr};

/// What the stream serves and where (the options of `emtsim stream` that the menu offers).
#[derive(Clone, Debug, PartialEq)]
pub struct StreamSettings {
    /// TCP port on 127.0.0.1 (0: a free port, shown once it runs).
    pub port: u16,
    /// Updates per second.
    pub rate_hz: f64,
    /// Device name of the sent poses.
    pub device: String,
}

impl Default for StreamSettings {
    /// OpenIGTLink's port 18944, 40 Hz (an NDI Aurora), device `Sensor` (as `emtsim stream`).
    fn default() -> Self {
        Self {
            port: 18944,
            rate_hz: 40.0,
            device: "Sensor".into(),
        }
    }
}

/// What the status bar shows of a running stream.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamStatus {
    /// The address listened on.
    pub addr: SocketAddr,
    /// Clients connected now.
    pub clients: usize,
    /// Updates per second.
    pub rate_hz: f64,
    /// Messages sent so far.
    pub messages: u64,
    /// The device name.
    pub device: String,
}

/// The stream of the workbench: its settings and, while it runs, the server.
#[derive(Default)]
pub struct StreamControl {
    /// Port, rate, device name.
    pub settings: StreamSettings,
    server: Option<StreamServer>,
}

impl StreamControl {
    /// True while a stream runs.
    pub fn is_running(&self) -> bool {
        self.server.as_ref().is_some_and(StreamServer::is_running)
    }

    /// Starts streaming `doc`'s layout, noise and seed with the settings; the error (layout,
    /// option, port in use) as one line.
    pub fn start(&mut self, doc: &Document) -> Result<SocketAddr, String> {
        if self.is_running() {
            return Err("the stream already runs".into());
        }
        self.server = None;
        doc.layout.validate().map_err(|e| e.to_string())?;
        let s = &self.settings;
        let options = StreamOptions {
            rate_hz: s.rate_hz,
            device: s.device.clone(),
            ..StreamOptions::default()
        };
        let server = StreamServer::start(
            &doc.layout,
            doc.settings.noise(),
            doc.settings.seed,
            TimedTrajectory::paper(),
            None,
            SocketAddr::from((Ipv4Addr::LOCALHOST, s.port)),
            options,
        )
        .map_err(|e| e.to_string())?;
        let addr = server.local_addr();
        self.server = Some(server);
        Ok(addr)
    }

    /// Stops the stream (closing every connection) and returns its summary; `None` when none
    /// ran.
    pub fn stop(&mut self) -> Option<Result<StreamSummary, String>> {
        self.server
            .take()
            .map(|s| s.stop().map_err(|e| e.to_string()))
    }

    /// The status of the running stream.
    pub fn status(&self) -> Option<StreamStatus> {
        let s = self.server.as_ref().filter(|s| s.is_running())?;
        Some(StreamStatus {
            addr: s.local_addr(),
            clients: s.live().clients(),
            rate_hz: s.options().rate_hz,
            messages: s.live().messages(),
            device: s.options().device.clone(),
        })
    }

    /// A stream that ended by itself (an error on its thread): its error, once.
    pub fn take_failure(&mut self) -> Option<String> {
        if self.server.as_ref().is_some_and(|s| !s.is_running()) {
            return self.stop().and_then(|r| r.err());
        }
        None
    }
}

/// The *Stream* entries of the Run menu: the toggle and, while it is off, its settings.
pub fn stream_menu_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let running = cx.stream.is_running();
    let mut on = running;
    if ui
        .checkbox(&mut on, "Stream (OpenIGTLink)")
        .on_hover_text(
            "Serve the simulated tracker's poses as OpenIGTLink TRANSFORM messages on TCP \
             (as `emtsim stream`): the current layout, noise and seed along the paper's Kalman track",
        )
        .changed()
    {
        cmds.push(if on {
            AppCommand::StartStream
        } else {
            AppCommand::StopStream
        });
    }
    let mut s = cx.stream.settings.clone();
    let mut changed = false;
    ui.add_enabled_ui(!running, |ui| {
        egui::Grid::new("stream-settings")
            .num_columns(2)
            .show(ui, |ui| {
                ui.label("port");
                changed |= ui
                    .add(egui::DragValue::new(&mut s.port).range(0..=65535))
                    .accessible_name("stream port")
                    .on_hover_text("TCP port on 127.0.0.1 (0: any free port)")
                    .changed();
                ui.end_row();
                ui.label("rate (Hz)");
                changed |= ui
                    .add(
                        egui::DragValue::new(&mut s.rate_hz)
                            .range(1.0..=1000.0)
                            .speed(1.0),
                    )
                    .accessible_name("stream rate (Hz)")
                    .changed();
                ui.end_row();
                ui.label("device");
                changed |= ui
                    .add(egui::TextEdit::singleline(&mut s.device).desired_width(90.0))
                    .accessible_name("stream device name")
                    .on_hover_text("Device name of the messages (1–20 ASCII characters)")
                    .changed();
                ui.end_row();
            });
    });
    if changed {
        cmds.push(AppCommand::SetStreamSettings(s));
    }
}

/// The stream's part of the status bar while it runs: port, clients, rate, and Stop.
pub fn stream_status_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let Some(st) = cx.stream.status() else {
        return;
    };
    ui.separator();
    let clients = match st.clients {
        1 => "1 client".to_string(),
        n => format!("{n} clients"),
    };
    ui.label(RichText::new(format!(
        "streaming {} on port {} · {clients} · {:.0} Hz",
        st.device,
        st.addr.port(),
        st.rate_hz
    )))
    .on_hover_text(format!(
        "OpenIGTLink on {}: {} messages sent (the layout as it was when the stream started)",
        st.addr, st.messages
    ));
    if ui
        .small_button("Stop")
        .on_hover_text("Stop the stream")
        .clicked()
    {
        cmds.push(AppCommand::StopStream);
    }
}
