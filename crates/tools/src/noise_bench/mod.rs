//! The noisy-DVL bench (issue #39, item 4): every fill method, through the
//! engine the node runs, on DVLs whose beams are noisy compared with how much
//! the vehicle's velocity changes between pings.
//!
//! * **Cells** ([`cells`]): the simulator at beam noise 0.001 / 0.01 / 0.03
//!   m/s × 0.3 and 2 m/s × 1, 3 and 10 Hz, and the shared recordings
//!   (MissBeamNet test split, BeamsNet missions 8–9, the three Water Linked A50
//!   bags) with added white beam noise of 0.01 and 0.03 m/s; the truth is the
//!   simulator's velocity, or the recording's own velocity before the noise.
//! * **Masks** ([`score`]): in the second half of each run (the first half
//!   lets the engine learn) each ping loses, with probability
//!   [`MASK_PROBABILITY`], the beams of a 2- or a 3-missing pattern (the count
//!   drawn first, then the pattern), otherwise it keeps all four; seeds
//!   [`SEEDS`], each with its own noise, trajectory and masks.
//! * **Methods**: every [`Method::ALL`], each an [`Engine`] of its own
//!   stepping through every ping ([`Engine::step`]): no fill is re-implemented
//!   here. The model method gets the shipped bank where it loads for the
//!   cell's geometry and period, else runs with what loaded (an empty bank:
//!   the adaptive hold with the self-scoring among the holds); each cell says which.
//! * **Scores**, per cell, method and missing count (2 or 3), pooled over the
//!   seeds: the RMS length of the published velocity's error projected on the
//!   pattern's open directions ([`Engine::open_basis`]), and the mean NEES per
//!   dimension of that error under the published covariance
//!   ([`open_nees`](dvl_gapfill_core::consistency::open_nees)); and the ratio
//!   of the default method's RMSE to the best of hold, adaptive hold and
//!   average ([`Ratio`]), the acceptance line.
//!
//! Everything is seeded, so a run prints the same figures every time (run it
//! with `RAYON_NUM_THREADS=1`, the project's convention for candle). The
//! command is `cargo run --release --example noisy_bench -- [--quick] [--json OUT]`
//! (`docs/evaluation.md`, "Noisy-DVL bench").

use std::path::PathBuf;

use serde::Serialize;

use dvl_gapfill_core::engine::{Engine, EngineError, Method};

pub mod cells;
pub mod score;
pub mod table;

pub use cells::{recording_cells, sim_cell, Cell, CellSource, SimCellSpec};
pub use score::{score_cell, CellResult, MethodScore, Ratio};
pub use table::{cell_table, report_text, summary_table};

/// The seeds every cell runs with (noise, trajectory and masks); the scores pool them.
pub const SEEDS: [u64; 3] = [1, 2, 3];

/// Probability that a ping of a run's second half loses the beams of a 2- or 3-missing pattern.
pub const MASK_PROBABILITY: f64 = 0.3;

/// The missing-beam counts scored (one beam missing leaves no open direction).
pub const MISSING_COUNTS: [usize; 2] = [2, 3];

/// The methods the default method is compared with in [`Ratio`]: the holds and the moving average.
pub const BASELINES: [Method; 3] = [Method::Hold, Method::AdaptiveHold, Method::Average];

/// Simulated seconds per sim cell in the full bench.
pub const FULL_SIM_DURATION_S: f64 = 1800.0;

/// Simulated seconds per sim cell with [`BenchOptions::quick`].
pub const QUICK_SIM_DURATION_S: f64 = 300.0;

/// Why the bench could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The engine refused the configuration or a ping.
    #[error("{cell}, {method}: {source}")]
    Engine {
        /// The cell.
        cell: String,
        /// The method.
        method: Method,
        /// The engine's error.
        #[source]
        source: EngineError,
    },
    /// A beam geometry is invalid.
    #[error("geometry: {0}")]
    Geometry(#[from] dvl_gapfill_core::geometry::GeometryError),
    /// A MissBeamNet-format CSV could not be read.
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
    /// A bag could not be read.
    #[error("{}: {source}", .path.display())]
    Bag {
        /// The bag.
        path: PathBuf,
        /// The cause.
        #[source]
        source: crate::bag::BagError,
    },
    /// A bag's pings could not be read as a recording.
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// A params file (the A50 preset) could not be read.
    #[error("{}: {source}", .path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: dvl_gapfill_ros::params::ConfigError,
    },
    /// The JSON output could not be written.
    #[error("{}: {source}", .path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// What to run and where the inputs are.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Only the three sim noise levels at 0.3 m/s and 3 Hz (the noisy
    /// DVL: 0.27 m/s at 2.85 Hz), [`QUICK_SIM_DURATION_S`] each; no recordings.
    pub quick: bool,
    /// The shared data folder (`missbeamnet/`, `beamsnet/`, `waterlinked_a50/`);
    /// when it is missing the recording cells are skipped.
    pub data_dir: PathBuf,
    /// The shipped MissBeamNet-geometry bank; the A50 bank is its `water_linked_a50/`.
    pub models_dir: PathBuf,
    /// The A50 preset (input topic and type, geometry, period).
    pub a50_preset: PathBuf,
    /// The seeds ([`SEEDS`]).
    pub seeds: Vec<u64>,
}

impl Default for BenchOptions {
    /// The paths as seen from the repository root, where `cargo run` runs.
    fn default() -> Self {
        BenchOptions {
            quick: false,
            data_dir: PathBuf::from("../shared/data"),
            models_dir: PathBuf::from("models"),
            a50_preset: PathBuf::from("config/presets/water_linked_a50.yaml"),
            seeds: SEEDS.to_vec(),
        }
    }
}

/// The bench's figures (the `--json` schema).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// True for the quick subset.
    pub quick: bool,
    /// The seeds, pooled in every score.
    pub seeds: Vec<u64>,
    /// [`MASK_PROBABILITY`].
    pub mask_probability: f64,
    /// The mask in words.
    pub mask: String,
    /// One entry per cell, in run order.
    pub cells: Vec<CellResult>,
    /// Cells not run, and why (shared data missing).
    pub skipped: Vec<String>,
}

/// The mask in words, for the report.
pub const MASK_TEXT: &str = "second half of each run: each ping with probability 0.3 loses a 2- or 3-missing pattern's beams (count drawn first, then the pattern), else keeps all four";

/// The sim cells of a run: the full grid, or the quick subset
/// ([`BenchOptions::quick`]).
pub fn sim_specs(quick: bool) -> Vec<SimCellSpec> {
    const NOISE_MPS: [f64; 3] = [0.001, 0.01, 0.03];
    if quick {
        return NOISE_MPS
            .iter()
            .map(|&beam_noise_mps| SimCellSpec { beam_noise_mps, speed_mps: 0.3, rate_hz: 3.0, duration_s: QUICK_SIM_DURATION_S })
            .collect();
    }
    let mut specs = Vec::new();
    for beam_noise_mps in NOISE_MPS {
        for speed_mps in [0.3, 2.0] {
            for rate_hz in [1.0, 3.0, 10.0] {
                specs.push(SimCellSpec { beam_noise_mps, speed_mps, rate_hz, duration_s: FULL_SIM_DURATION_S });
            }
        }
    }
    specs
}

/// Runs the bench: the sim cells, then (unless quick) the recording cells,
/// each scored over the seeds. `progress` hears each cell's name as it starts.
pub fn run_bench(o: &BenchOptions, mut progress: impl FnMut(&str)) -> Result<BenchReport, BenchError> {
    let mut cells = Vec::new();
    let mut skipped = Vec::new();
    for spec in sim_specs(o.quick) {
        cells.push(sim_cell(&spec, o)?);
    }
    if !o.quick {
        let (found, missing) = recording_cells(o)?;
        cells.extend(found);
        skipped = missing;
    }
    let mut results = Vec::with_capacity(cells.len());
    for cell in &cells {
        progress(&cell.name);
        results.push(score_cell(cell, &o.seeds)?);
    }
    Ok(BenchReport {
        quick: o.quick,
        seeds: o.seeds.clone(),
        mask_probability: MASK_PROBABILITY,
        mask: MASK_TEXT.to_string(),
        cells: results,
        skipped,
    })
}

/// Writes the report as pretty JSON to `path`.
pub fn write_json(report: &BenchReport, path: &std::path::Path) -> Result<(), BenchError> {
    let text = serde_json::to_string_pretty(report).map_err(|e| BenchError::Output { path: path.to_path_buf(), source: e.into() })?;
    std::fs::write(path, text + "\n").map_err(|source| BenchError::Output { path: path.to_path_buf(), source })
}

/// An engine for `cell` with `method` (the cell's configuration and bank).
pub(crate) fn engine_for(cell: &Cell, method: Method) -> Result<Engine, BenchError> {
    let mut config = cell.engine.clone();
    config.method = method;
    Engine::new(config, cell.bank.clone()).map_err(|source| BenchError::Engine { cell: cell.name.clone(), method, source })
}
