//! Undo / redo of document edits.
//!
//! Each edit records the document as it was before. Edits that carry the same merge key while
//! that key is still open (a drag in progress, a text field being typed into) fold into one step,
//! so a drag is one undo step however many frames it lasted.

use super::document::Document;

/// Identifies a continuous edit (a widget or a 3D drag); edits with the same open key merge.
pub type MergeKey = egui::Id;

/// The undo and redo stacks.
#[derive(Debug, Default)]
pub struct History {
    undo: Vec<Document>,
    redo: Vec<Document>,
    open: Option<MergeKey>,
}

/// How many steps are kept.
const MAX_STEPS: usize = 200;

impl History {
    /// Records `before` as the state to return to, unless the edit continues the open one.
    pub fn record(&mut self, before: &Document, merge: Option<MergeKey>) {
        if merge.is_some() && merge == self.open {
            return;
        }
        self.undo.push(before.clone());
        if self.undo.len() > MAX_STEPS {
            self.undo.remove(0);
        }
        self.redo.clear();
        self.open = merge;
    }

    /// The key of the edit still in progress.
    pub fn open_key(&self) -> Option<MergeKey> {
        self.open
    }

    /// Ends the continuous edit: the next edit is a new step.
    pub fn close(&mut self) {
        self.open = None;
    }

    /// Steps back: returns the document to restore, given the current one.
    pub fn undo(&mut self, current: &Document) -> Option<Document> {
        self.open = None;
        let prev = self.undo.pop()?;
        self.redo.push(current.clone());
        Some(prev)
    }

    /// Steps forward again.
    pub fn redo(&mut self, current: &Document) -> Option<Document> {
        self.open = None;
        let next = self.redo.pop()?;
        self.undo.push(current.clone());
        Some(next)
    }

    /// True when there is something to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// True when there is something to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc_with_x(x: f64) -> Document {
        let mut d = Document::default();
        d.layout.coils[0].position.x = x;
        d
    }

    #[test]
    fn a_merged_drag_is_one_step_and_redo_returns() {
        let mut h = History::default();
        let key = egui::Id::unique("drag");
        let mut cur = doc_with_x(0.0);
        for i in 1..=10 {
            h.record(&cur, Some(key));
            cur = doc_with_x(i as f64);
        }
        h.close();
        h.record(&cur, None);
        cur = doc_with_x(99.0);
        let back1 = h.undo(&cur).unwrap();
        assert_eq!(back1.layout.coils[0].position.x, 10.0);
        let back2 = h.undo(&back1).unwrap();
        assert_eq!(back2.layout.coils[0].position.x, 0.0);
        assert!(!h.can_undo());
        let fwd = h.redo(&back2).unwrap();
        assert_eq!(fwd.layout.coils[0].position.x, 10.0);
    }
}
