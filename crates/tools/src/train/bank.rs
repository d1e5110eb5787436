//! A whole bank: train every pattern, stage the files, install them.
//!
//! Nothing in the output folder changes until every pattern has trained: the
//! models are first written to a hidden staging folder inside it
//! (`.staging-<pid>`, where held-out replays read them), then each file is
//! renamed into place (a rename within one folder is atomic), `REPORT.md`
//! last. Interrupting training (Ctrl-C) therefore leaves the old bank as it
//! was; at worst a staging folder remains, which the next run removes.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use dvl_gapfill_core::geometry::GeometryConfig;
use dvl_gapfill_core::model::{self, write_atomic};
use dvl_gapfill_core::pattern::Pattern;

use super::{train_pattern, TrainContext, TrainError, TrainEvent, TrainOptions, Trained};
use crate::data::Record;

/// The rows of one training run.
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    /// Training segments.
    pub train: &'a [&'a [Record]],
    /// Validation segments (model selection).
    pub val: &'a [&'a [Record]],
    /// Calibration segments (covariance, outage growth).
    pub calib: &'a [&'a [Record]],
}

/// Trains `patterns` on `jobs` worker threads (each pattern seeded on its own
/// and fitted on one thread, so the models do not depend on `jobs`, and a
/// subset gives the same models as a full run). Results come back in the order
/// of `patterns`; the first failure (in that order) is returned and stops the
/// workers from starting further patterns.
pub fn train_bank(
    patterns: &[Pattern],
    geometry: &GeometryConfig,
    rows: Rows<'_>,
    ctx: &TrainContext<'_>,
    o: &TrainOptions,
    jobs: usize,
    progress: &mut (impl FnMut(&TrainEvent) + Send),
) -> Result<Vec<(Pattern, Trained)>, TrainError> {
    let progress = Mutex::new(progress);
    let report = |e: &TrainEvent| {
        if let Ok(mut f) = progress.lock() {
            (*f)(e);
        }
    };
    let results: Vec<Mutex<Option<Result<Trained, TrainError>>>> = patterns.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let worker = || loop {
        let i = next.fetch_add(1, Ordering::SeqCst);
        if i >= patterns.len() || failed.load(Ordering::SeqCst) {
            break;
        }
        let r = train_pattern(patterns[i], geometry, rows.train, rows.val, rows.calib, ctx, o, report);
        failed.fetch_or(r.is_err(), Ordering::SeqCst);
        if let Ok(mut slot) = results[i].lock() {
            *slot = Some(r);
        }
    };
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, patterns.len().max(1)) {
            s.spawn(worker);
        }
    });
    let mut out = Vec::with_capacity(patterns.len());
    for (&p, slot) in patterns.iter().zip(results) {
        match slot.into_inner().ok().flatten() {
            Some(Ok(t)) => out.push((p, t)),
            Some(Err(e)) => return Err(e),
            // not started because an earlier-started pattern failed: that error follows
            None => continue,
        }
    }
    if out.len() < patterns.len() {
        return Err(TrainError::Option("internal: a training worker stopped without a result".into()));
    }
    Ok(out)
}

/// Why a bank could not be staged or installed.
#[derive(Debug, thiserror::Error)]
pub enum InstallError {
    /// A folder or file could not be written, renamed or removed.
    #[error("{}: {source} (the old bank in the output folder is unchanged unless named here)", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A model could not be serialized.
    #[error(transparent)]
    Model(#[from] model::ModelError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> InstallError + '_ {
    move |source| InstallError::Io { path: path.to_path_buf(), source }
}

/// A staging folder holding a freshly trained bank, not yet installed.
#[derive(Debug)]
pub struct Staged {
    /// The staging folder (`<out>/.staging-<pid>`).
    pub dir: PathBuf,
    /// The output folder it will be installed into.
    pub out: PathBuf,
    files: Vec<PathBuf>,
}

/// Writes the trained models into a fresh staging folder inside `out`
/// (removing stale staging folders of earlier, interrupted runs).
pub fn stage(out: &Path, trained: &[(Pattern, Trained)]) -> Result<Staged, InstallError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    for e in std::fs::read_dir(out).map_err(io(out))?.flatten() {
        if e.file_name().to_string_lossy().starts_with(".staging-") {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    let dir = out.join(format!(".staging-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let mut files = Vec::new();
    for (p, t) in trained {
        let f = dir.join(format!("{}.safetensors", model::file_stem(*p)));
        model::save(&f, &t.meta, &t.weights)?;
        files.push(f);
    }
    Ok(Staged { dir, out: out.to_path_buf(), files })
}

impl Staged {
    /// Renames every staged model into the output folder, writes `report`
    /// as `REPORT.md` (atomically) and removes the staging folder.
    pub fn install(self, report: &str) -> Result<Vec<PathBuf>, InstallError> {
        let mut installed = Vec::new();
        for f in &self.files {
            let name = f.file_name().map(PathBuf::from).unwrap_or_default();
            let dest = self.out.join(name);
            std::fs::rename(f, &dest).map_err(io(&dest))?;
            installed.push(dest);
        }
        let report_file = self.out.join("REPORT.md");
        write_atomic(&report_file, report.as_bytes()).map_err(io(&report_file))?;
        std::fs::remove_dir_all(&self.dir).map_err(io(&self.dir))?;
        Ok(installed)
    }
}
