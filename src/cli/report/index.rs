//! The files of a report and its index pages (`index.html`, `index.md`).

use crate::figures::Figure;
use crate::sim::SimError;
use anyhow::{Context, Result};
use std::path::Path;

/// A function that writes one file (atomically) at the path it is given.
pub type FileWriter = Box<dyn Fn(&Path) -> std::result::Result<(), SimError> + Send + Sync>;

/// What a report file holds.
pub enum Contents {
    /// A figure, rendered before anything is written.
    Png {
        /// The figure description.
        figure: Figure,
        /// Its PNG bytes, once rendered.
        bytes: Option<Vec<u8>>,
    },
    /// Text (JSON, CSV made here).
    Text(String),
    /// A file written by a core writer (e.g. `csv_io::write_accuracy`), atomically.
    Writer(FileWriter),
}

/// One file of the report.
pub struct ReportFile {
    /// File name inside the output folder.
    pub name: String,
    /// One-line caption for the index.
    pub caption: String,
    /// The contents.
    pub contents: Contents,
}

impl ReportFile {
    /// A figure file.
    pub fn png(name: &str, caption: impl Into<String>, figure: Figure) -> Self {
        Self {
            name: name.into(),
            caption: caption.into(),
            contents: Contents::Png {
                figure,
                bytes: None,
            },
        }
    }

    /// A text file.
    pub fn text(name: &str, caption: impl Into<String>, text: String) -> Self {
        Self {
            name: name.into(),
            caption: caption.into(),
            contents: Contents::Text(text),
        }
    }

    /// A file written by `write(path)`.
    pub fn writer(
        name: &str,
        caption: impl Into<String>,
        write: impl Fn(&Path) -> std::result::Result<(), SimError> + Send + Sync + 'static,
    ) -> Self {
        Self {
            name: name.into(),
            caption: caption.into(),
            contents: Contents::Writer(Box::new(write)),
        }
    }

    /// True for a PNG figure.
    pub fn is_png(&self) -> bool {
        matches!(self.contents, Contents::Png { .. })
    }
}

/// A section of the report: a heading, summary numbers, an optional note, and its files.
pub struct Section {
    /// The heading.
    pub title: String,
    /// What was run (one paragraph).
    pub note: String,
    /// Summary numbers: (quantity, value with unit).
    pub numbers: Vec<(String, String)>,
    /// The files.
    pub files: Vec<ReportFile>,
}

/// A whole report.
pub struct Report {
    /// Title of the index pages.
    pub title: String,
    /// One paragraph about the run (layout, noise, seed).
    pub intro: String,
    /// The sections in order.
    pub sections: Vec<Section>,
}

impl Report {
    /// Renders every figure (in parallel). Nothing is written yet.
    pub fn render(&mut self) -> Result<()> {
        use rayon::prelude::*;
        let mut pngs: Vec<&mut ReportFile> = self
            .sections
            .iter_mut()
            .flat_map(|s| s.files.iter_mut())
            .filter(|f| f.is_png())
            .collect();
        pngs.par_iter_mut().try_for_each(|f| {
            if let Contents::Png { figure, bytes } = &mut f.contents {
                *bytes = Some(
                    figure
                        .render()
                        .with_context(|| format!("figure {}", f.name))?,
                );
            }
            Ok::<(), anyhow::Error>(())
        })
    }

    /// All files, in order.
    pub fn files(&self) -> impl Iterator<Item = &ReportFile> {
        self.sections.iter().flat_map(|s| s.files.iter())
    }

    /// Writes every file into `dir` (which must exist), each atomically, and the index pages
    /// last, so that an index exists only beside a complete report. Call [`Report::render`] first.
    pub fn write(&self, dir: &Path) -> Result<()> {
        for f in self.files() {
            let path = dir.join(&f.name);
            match &f.contents {
                Contents::Png { bytes: Some(b), .. } => crate::figures::write_png(&path, b)?,
                Contents::Png { bytes: None, .. } => {
                    anyhow::bail!("figure {} was not rendered", f.name)
                }
                Contents::Text(t) => crate::sim::atomic_write::write_string_atomic(&path, t)?,
                Contents::Writer(w) => w(&path)?,
            }
        }
        crate::sim::atomic_write::write_string_atomic(&dir.join("index.md"), &self.markdown())?;
        crate::sim::atomic_write::write_string_atomic(&dir.join("index.html"), &self.html())?;
        Ok(())
    }

    /// The Markdown index.
    pub fn markdown(&self) -> String {
        let mut md = format!("# {}\n\n{}\n\n", self.title, self.intro);
        for s in &self.sections {
            md += &format!("## {}\n\n{}\n\n", s.title, s.note);
            if !s.numbers.is_empty() {
                md += "| quantity | value |\n| --- | --- |\n";
                for (k, v) in &s.numbers {
                    md += &format!(
                        "| {} | {} |\n",
                        k.replace('|', "\\|"),
                        v.replace('|', "\\|")
                    );
                }
                md += "\n";
            }
            let data: Vec<&ReportFile> = s.files.iter().filter(|f| !f.is_png()).collect();
            for f in &data {
                md += &format!("- [`{}`]({}) — {}\n", f.name, f.name, f.caption);
            }
            if !data.is_empty() {
                md += "\n";
            }
            for f in s.files.iter().filter(|f| f.is_png()) {
                md += &format!(
                    "![{}]({})\n\n*{}* — `{}`\n\n",
                    f.caption, f.name, f.caption, f.name
                );
            }
            md += "\n";
        }
        md
    }

    /// The HTML index: a self-contained page embedding every PNG.
    pub fn html(&self) -> String {
        let mut h =
            String::from("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
        h += &format!("<title>{}</title>\n", esc(&self.title));
        h += "<style>\nbody{font-family:sans-serif;max-width:1280px;margin:2em auto;padding:0 1em;color:#1e1e1e}\n\
              table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #ccc;padding:0.25em 0.7em;text-align:left}\n\
              td.v{text-align:right;font-variant-numeric:tabular-nums}figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}\n\
              figcaption{margin-top:0.3em}code{background:#f3f3f3;padding:0 0.2em}\n</style>\n</head>\n<body>\n";
        h += &format!(
            "<h1>{}</h1>\n<p>{}</p>\n",
            esc(&self.title),
            esc(&self.intro)
        );
        for s in &self.sections {
            h += &format!("<h2>{}</h2>\n<p>{}</p>\n", esc(&s.title), esc(&s.note));
            if !s.numbers.is_empty() {
                h += "<table>\n";
                for (k, v) in &s.numbers {
                    h += &format!(
                        "<tr><td>{}</td><td class=\"v\">{}</td></tr>\n",
                        esc(k),
                        esc(v)
                    );
                }
                h += "</table>\n";
            }
            let data: Vec<&ReportFile> = s.files.iter().filter(|f| !f.is_png()).collect();
            if !data.is_empty() {
                h += "<ul>\n";
                for f in data {
                    h += &format!(
                        "<li><a href=\"{0}\"><code>{0}</code></a> — {1}</li>\n",
                        esc(&f.name),
                        esc(&f.caption)
                    );
                }
                h += "</ul>\n";
            }
            for f in s.files.iter().filter(|f| f.is_png()) {
                h += &format!(
                    "<figure id=\"{0}\"><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\"></a>\
                     <figcaption>{1} — <code>{0}</code></figcaption></figure>\n",
                    esc(&f.name),
                    esc(&f.caption)
                );
            }
        }
        h += "</body>\n</html>\n";
        h
    }
}

/// HTML escaping of text.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
