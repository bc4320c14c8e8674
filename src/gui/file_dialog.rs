//! Choosing files: the native dialog (rfd, through the xdg-desktop-portal or zenity) on a thread of
//! its own so the UI keeps drawing, and a typed path as the fallback.
//!
//! rfd answers `None` both when the user cancels and when no dialog service exists. A dialog that
//! answers `None` within [`NO_SERVICE_WITHIN`] cannot have been cancelled by a person, so the
//! typed-path dialog opens instead with a note saying why. The typed path is also always reachable
//! from the File menu and can be made the default.

use super::export::ExportKind;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// An answer this fast means no dialog service answered.
pub const NO_SERVICE_WITHIN: Duration = Duration::from_millis(600);

/// What a file is chosen for.
#[derive(Clone, Debug, PartialEq)]
pub enum FilePurpose {
    /// Open a layout TOML.
    OpenLayout,
    /// Save the layout as TOML.
    SaveLayout,
    /// Export a report or a picture.
    Export(ExportKind),
}

impl FilePurpose {
    /// The dialog title.
    pub fn title(&self) -> String {
        match self {
            FilePurpose::OpenLayout => "Open layout".into(),
            FilePurpose::SaveLayout => "Save layout".into(),
            FilePurpose::Export(k) => format!("Export {}", k.label()),
        }
    }

    /// True for dialogs that pick an existing file.
    pub fn is_open(&self) -> bool {
        matches!(self, FilePurpose::OpenLayout)
    }

    /// The file name suggested.
    pub fn default_name(&self) -> String {
        match self {
            FilePurpose::OpenLayout | FilePurpose::SaveLayout => "layout.toml".into(),
            FilePurpose::Export(k) => k.default_file_name(),
        }
    }

    /// `(filter name, extension)`.
    pub fn filter(&self) -> (&'static str, &'static str) {
        match self {
            FilePurpose::OpenLayout | FilePurpose::SaveLayout => ("layout TOML", "toml"),
            FilePurpose::Export(k) if k.is_png() => ("PNG image", "png"),
            FilePurpose::Export(_) => ("CSV table", "csv"),
        }
    }
}

/// Whether the native dialog is tried first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum DialogMode {
    /// Native dialog, typed path when no service answers.
    #[default]
    Native,
    /// Always the typed path.
    TypedPath,
}

/// The typed-path dialog's state.
#[derive(Clone, Debug)]
pub struct TypedPathDialog {
    /// What for.
    pub purpose: FilePurpose,
    /// The text typed.
    pub text: String,
    /// Why it opened instead of the native dialog, if it did.
    pub note: Option<String>,
    /// A problem with the text (e.g. the file does not exist).
    pub problem: Option<String>,
}

/// File choosing in progress.
#[derive(Default)]
pub struct FileDialogs {
    /// Native first or typed always.
    pub mode: DialogMode,
    /// The folder last used.
    pub last_dir: Option<PathBuf>,
    native: Option<(FilePurpose, Receiver<Option<PathBuf>>, Instant)>,
    /// The typed-path dialog, when open.
    pub typed: Option<TypedPathDialog>,
}

/// True when a native dialog can possibly answer: a D-Bus session (for the portal) or zenity.
pub fn native_dialog_possible() -> bool {
    let dbus = std::env::var_os("DBUS_SESSION_BUS_ADDRESS").is_some_and(|v| !v.is_empty());
    let zenity = std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join("zenity").is_file()));
    dbus || zenity
}

impl FileDialogs {
    /// True while a native dialog is open.
    pub fn native_open(&self) -> bool {
        self.native.is_some()
    }

    fn start_dir(&self) -> PathBuf {
        self.last_dir
            .clone()
            .or_else(|| std::env::current_dir().ok())
            .unwrap_or_else(|| PathBuf::from("."))
    }

    /// Opens the typed-path dialog for `purpose`.
    pub fn open_typed(&mut self, purpose: FilePurpose, note: Option<String>) {
        let text = self
            .start_dir()
            .join(purpose.default_name())
            .display()
            .to_string();
        let text = if purpose.is_open() {
            self.start_dir().display().to_string() + "/"
        } else {
            text
        };
        self.typed = Some(TypedPathDialog {
            purpose,
            text,
            note,
            problem: None,
        });
    }

    /// Asks for a file: the native dialog on its own thread, or the typed path.
    pub fn request(&mut self, purpose: FilePurpose) {
        if self.native.is_some() || self.typed.is_some() {
            return;
        }
        if self.mode == DialogMode::TypedPath {
            self.open_typed(purpose, None);
            return;
        }
        if !native_dialog_possible() {
            self.open_typed(
                purpose,
                Some("No file dialog service was found (no D-Bus session for xdg-desktop-portal, no zenity). Type the path.".into()),
            );
            return;
        }
        let (tx, rx) = channel();
        let (filter_name, ext) = purpose.filter();
        let dialog = rfd::FileDialog::new()
            .set_title(purpose.title())
            .add_filter(filter_name, &[ext])
            .set_directory(self.start_dir());
        let open = purpose.is_open();
        let name = purpose.default_name();
        let spawned = std::thread::Builder::new()
            .name("emtsim-file-dialog".into())
            .spawn(move || {
                let path = if open {
                    dialog.pick_file()
                } else {
                    dialog.set_file_name(name).save_file()
                };
                let _ = tx.send(path);
            });
        match spawned {
            Ok(_) => self.native = Some((purpose, rx, Instant::now())),
            Err(e) => self.open_typed(
                purpose,
                Some(format!(
                    "The file dialog could not start ({e}). Type the path."
                )),
            ),
        }
    }

    /// The file chosen in a native dialog since the last call, if any; falls back to the typed
    /// path when the dialog answered too fast to have been shown.
    pub fn poll_native(&mut self) -> Option<(FilePurpose, PathBuf)> {
        let (_, rx, started) = self.native.as_ref()?;
        let answer = match rx.try_recv() {
            Ok(a) => a,
            Err(std::sync::mpsc::TryRecvError::Empty) => return None,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => None,
        };
        let quick = started.elapsed() < NO_SERVICE_WITHIN;
        let (purpose, _, _) = self.native.take()?;
        match answer {
            Some(path) => {
                self.remember_dir(&path);
                Some((purpose, path))
            }
            None if quick => {
                self.open_typed(
                    purpose,
                    Some("No file dialog service answered (xdg-desktop-portal or zenity). Type the path.".into()),
                );
                None
            }
            None => None,
        }
    }

    /// Remembers the folder of `path` for the next dialog.
    pub fn remember_dir(&mut self, path: &Path) {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            self.last_dir = Some(dir.to_path_buf());
        }
    }

    /// Draws the typed-path dialog; returns the confirmed choice.
    pub fn typed_ui(&mut self, ctx: &egui::Context) -> Option<(FilePurpose, PathBuf)> {
        let dialog = self.typed.as_mut()?;
        let mut result = None;
        let mut close = false;
        let mut always_typed = self.mode == DialogMode::TypedPath;
        egui::Window::new(dialog.purpose.title())
            .id(egui::Id::unique("typed-path-dialog"))
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
            .show(ctx, |ui| {
                if let Some(note) = &dialog.note {
                    ui.colored_label(ui.visuals().warn_fg_color, note);
                }
                ui.label(if dialog.purpose.is_open() {
                    "File to open:"
                } else {
                    "File to write:"
                });
                let edit = ui.add(
                    egui::TextEdit::singleline(&mut dialog.text)
                        .desired_width(520.0)
                        .hint_text("/path/to/file"),
                );
                let edit = edit.accessible_name("path");
                if !edit.has_focus()
                    && dialog.problem.is_none()
                    && ui.memory(|m| m.focused().is_none())
                {
                    edit.request_focus();
                }
                if let Some(p) = &dialog.problem {
                    ui.colored_label(ui.visuals().error_fg_color, p);
                }
                let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                ui.horizontal(|ui| {
                    let ok_label = if dialog.purpose.is_open() {
                        "Open"
                    } else {
                        "Save"
                    };
                    if ui.button(ok_label).clicked() || enter {
                        let path = PathBuf::from(dialog.text.trim());
                        match check_path(&dialog.purpose, &path) {
                            Ok(()) => result = Some((dialog.purpose.clone(), path)),
                            Err(e) => dialog.problem = Some(e),
                        }
                    }
                    if ui.button("Cancel").clicked()
                        || ui.input(|i| i.key_pressed(egui::Key::Escape))
                    {
                        close = true;
                    }
                });
                ui.checkbox(
                    &mut always_typed,
                    "Always type paths (skip the system file dialog)",
                );
            });
        self.mode = if always_typed {
            DialogMode::TypedPath
        } else {
            DialogMode::Native
        };
        if let Some((_, path)) = &result {
            self.remember_dir(&path.clone());
            close = true;
        }
        if close {
            self.typed = None;
        }
        result
    }
}

/// Checks a typed path before it is used.
pub fn check_path(purpose: &FilePurpose, path: &Path) -> Result<(), String> {
    if path.as_os_str().is_empty() {
        return Err("type a path".into());
    }
    if purpose.is_open() {
        if !path.is_file() {
            return Err(format!("{} is not a file", path.display()));
        }
    } else {
        if path.is_dir() {
            return Err(format!("{} is a folder; add a file name", path.display()));
        }
        let parent = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if !parent.is_dir() {
            return Err(format!("the folder {} does not exist", parent.display()));
        }
    }
    Ok(())
}
