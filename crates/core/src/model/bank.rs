//! The model bank: at most one model per partial pattern, loaded from a folder.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use super::error::ModelError;
use super::file::{file_stem, load, Expectation};
use super::gap_model::{Backend, GapModel};
use crate::pattern::Pattern;

/// What kind of problem left a pattern without a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemKind {
    /// No model was loaded at all (an empty bank).
    NotLoaded,
    /// The folder has no file for the pattern.
    Missing,
    /// The file was read but its metadata does not match the configuration
    /// (geometry, window, period, ...): a model for another DVL.
    Refused,
    /// The file could not be read or parsed.
    Unreadable,
}

/// Why a pattern has no model: the kind, and the message naming the file and cause.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelProblem {
    /// The kind.
    pub kind: ProblemKind,
    /// The message.
    pub text: String,
}

impl std::ops::Deref for ModelProblem {
    type Target = str;
    fn deref(&self) -> &str {
        &self.text
    }
}

impl std::fmt::Display for ModelProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl ModelProblem {
    fn new(kind: ProblemKind, text: String) -> Self {
        ModelProblem { kind, text }
    }
}

/// The model bank: at most one model per partial pattern.
#[derive(Debug, Clone, Default)]
pub struct ModelBank {
    models: BTreeMap<Pattern, Arc<GapModel>>,
    /// Why a pattern has no model (file missing, or the load error), per pattern.
    pub problems: BTreeMap<Pattern, ModelProblem>,
}

impl ModelBank {
    /// An empty bank: every pattern uses the physics hold.
    pub fn empty() -> Self {
        let mut b = ModelBank::default();
        for p in Pattern::partial() {
            b.problems.insert(p, ModelProblem::new(ProblemKind::NotLoaded, "no model loaded".into()));
        }
        b
    }

    /// Loads `lstm_<pattern>.safetensors` for every partial pattern from `dir`.
    /// A missing or invalid file is not fatal: the pattern is recorded in
    /// [`ModelBank::problems`] and falls back to the physics hold. Use
    /// [`ModelBank::load_dir_strict`] to fail instead.
    pub fn load_dir(dir: &Path, expect: &Expectation, backend: Backend) -> ModelBank {
        let mut bank = ModelBank::default();
        for p in Pattern::partial() {
            let f = dir.join(format!("{}.safetensors", file_stem(p)));
            if !f.exists() {
                let text = format!("{}: file missing; pattern {} uses the physics hold", f.display(), p);
                bank.problems.insert(p, ModelProblem::new(ProblemKind::Missing, text));
                continue;
            }
            match load(&f, expect, backend) {
                Ok(m) => {
                    bank.models.insert(p, Arc::new(m));
                }
                Err(e) => {
                    let kind = if matches!(e, ModelError::Mismatch { .. }) { ProblemKind::Refused } else { ProblemKind::Unreadable };
                    bank.problems.insert(p, ModelProblem::new(kind, format!("{e}; pattern {p} uses the physics hold")));
                }
            }
        }
        bank
    }

    /// Like [`ModelBank::load_dir`] but returns the first error.
    pub fn load_dir_strict(dir: &Path, expect: &Expectation, backend: Backend) -> Result<ModelBank, ModelError> {
        let mut bank = ModelBank::default();
        for p in Pattern::partial() {
            let f = dir.join(format!("{}.safetensors", file_stem(p)));
            bank.models.insert(p, Arc::new(load(&f, expect, backend)?));
        }
        Ok(bank)
    }

    /// Adds (or replaces) a model.
    pub fn insert(&mut self, m: GapModel) {
        if let Some(p) = m.meta.pattern() {
            self.problems.remove(&p);
            self.models.insert(p, Arc::new(m));
        }
    }

    /// The model for a pattern, if loaded.
    pub fn get(&self, p: Pattern) -> Option<Arc<GapModel>> {
        self.models.get(&p).cloned()
    }

    /// Number of loaded models.
    pub fn len(&self) -> usize {
        self.models.len()
    }

    /// True when no model is loaded.
    pub fn is_empty(&self) -> bool {
        self.models.is_empty()
    }

    /// Loaded models.
    pub fn iter(&self) -> impl Iterator<Item = (&Pattern, &GapModel)> {
        self.models.iter().map(|(p, m)| (p, m.as_ref()))
    }

    /// The sample period the loaded models share (the first one's), if any.
    pub fn sample_period_s(&self) -> Option<f64> {
        self.models.values().next().map(|m| m.meta.sample_period_s)
    }
}
