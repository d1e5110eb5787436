//! The bench's cells: where the pings come from, the engine configuration and
//! the bank each cell runs with.
//!
//! * **Sim cells** ([`sim_cell`]): the seeded simulator in the MissBeamNet
//!   geometry (so the shipped bank in `models/` loads where the period is its
//!   1 s), every beam measured (the simulator's own dropouts and outages off:
//!   the bench's masks are the only missing beams), survey legs at one forward
//!   speed, the given beam noise and ping rate. Truth: the simulated velocity.
//! * **Recording cells** ([`recording_cells`]): the shared recordings with
//!   white beam noise added per seed. Truth: the recording's own velocity
//!   (MissBeamNet and BeamsNet: the velocity column, whose beams are `A·v`;
//!   the A50: the four-beam solve of each consistent full ping in the preset's
//!   geometry, as `train --bag` labels them, [`recording_from_bag`]). A run is
//!   the MissBeamNet test split, one BeamsNet mission (8 or 9, boundaries found
//!   as `eval --missions` finds them), or one A50 recording's full pings back
//!   to back at its measured period.
//!
//! The configured beam σ (`engine.beam_sigma_mps`) is the cell's beam noise,
//! what a user would take from the datasheet; the rest is the node's defaults
//! (the A50: its preset).

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use dvl_gapfill_core::engine::{DvlSample, EngineConfig};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank, ProblemKind};
use dvl_gapfill_core::pattern::Pattern;
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_rosargs::RosArgs;
use dvl_gapfill_sim::{SimConfig, Simulator};

use super::{BenchError, BenchOptions};
use crate::bag::read_bag;
use crate::data::{self, MissionRule, Record};
use crate::recording::recording_from_bag;

/// The white beam noise added to the recordings, m/s.
pub const ADDED_NOISE_MPS: [f64; 2] = [0.01, 0.03];

/// The BeamsNet missions scored (the ones `eval --self-score` judges on).
pub const BEAMSNET_MISSIONS: &str = "8,9";

/// The three A50 recordings (folders under `waterlinked_a50/`).
pub const A50_RECORDINGS: [&str; 3] = ["wl_dvl_circle", "wl_dvl_fast_rectangle", "wl_dvl_slow_rectangle"];

/// Salt of a seed's noise generator for recordings (the masks use another).
const NOISE_SALT: u64 = 0x6e01_5e00_0000_0001;

/// One sim cell of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimCellSpec {
    /// Per-beam white noise σ, m/s.
    pub beam_noise_mps: f64,
    /// Forward speed of every survey leg, m/s.
    pub speed_mps: f64,
    /// Ping rate, Hz.
    pub rate_hz: f64,
    /// Length of each run, s.
    pub duration_s: f64,
}

/// Where a cell's pings come from (in the JSON: `kind` `sim` or `recording`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CellSource {
    /// The simulator.
    Sim {
        /// Forward speed of the survey legs, m/s.
        speed_mps: f64,
        /// Ping rate, Hz.
        rate_hz: f64,
        /// Length of each run, s.
        duration_s: f64,
    },
    /// A shared recording with added noise.
    Recording {
        /// The data, as named in the table.
        data: String,
        /// Runs (each with an engine of its own and masks in its second half).
        runs: usize,
        /// Pings over all runs.
        pings: usize,
        /// Ping period, s.
        period_s: f64,
    },
}

/// One ping of a run: what the DVL gave (noise included) and the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchPing {
    /// Stamp, s.
    pub stamp_s: f64,
    /// All four beams, m/s.
    pub beams: [f64; BEAMS],
    /// Altitude, m, if known.
    pub altitude_m: Option<f64>,
    /// Depth, m, if known.
    pub depth_m: Option<f64>,
    /// The true velocity, m/s.
    pub truth_mps: Vector3<f64>,
}

impl BenchPing {
    /// The ping as the engine sees it with `mask`'s beams missing.
    pub fn sample(&self, mask: Pattern) -> DvlSample {
        let mut s = DvlSample::new(self.stamp_s, [None; BEAMS]);
        for i in mask.measured_beams() {
            s.beams[i] = Some(self.beams[i]);
        }
        s.altitude = self.altitude_m;
        s.depth = self.depth_m;
        s
    }
}

/// One simulator run of `pings` pings per seed (the seed replaces `config.seed`).
#[derive(Debug, Clone)]
struct SimRun {
    config: SimConfig,
    geometry: BeamGeometry,
    pings: usize,
}

/// How a cell makes a seed's runs.
#[derive(Debug, Clone)]
enum Pings {
    /// The simulator.
    Sim(Box<SimRun>),
    /// The recording's runs, noise added per seed.
    Recorded { runs: Vec<Vec<BenchPing>> },
}

/// One cell: its pings, the engine configuration and bank every method runs with.
#[derive(Debug, Clone)]
pub struct Cell {
    /// Name in the table.
    pub name: String,
    /// Where the pings come from.
    pub source: CellSource,
    /// The beam noise σ: the simulator's, or the noise added to the recording, m/s.
    pub beam_noise_mps: f64,
    /// The engine configuration (the method is set per run).
    pub engine: EngineConfig,
    /// The bank the model method runs with.
    pub bank: ModelBank,
    /// Which bank that is, and how many of its models loaded.
    pub bank_note: String,
    pings: Pings,
}

impl Cell {
    /// The runs of one seed.
    pub fn runs(&self, seed: u64) -> Vec<Vec<BenchPing>> {
        match &self.pings {
            Pings::Sim(run) => {
                let mut sim = Simulator::new(SimConfig { seed, ..run.config.clone() }, run.geometry.clone());
                vec![sim.take_pings(run.pings).iter().map(sim_ping).collect()]
            }
            Pings::Recorded { runs } => {
                let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ NOISE_SALT);
                let noise = Normal::new(0.0, self.beam_noise_mps).ok().filter(|_| self.beam_noise_mps > 0.0);
                let mut out = runs.clone();
                for b in out.iter_mut().flatten().flat_map(|p| p.beams.iter_mut()) {
                    if let Some(n) = &noise {
                        *b += n.sample(&mut rng);
                    }
                }
                out
            }
        }
    }
}

fn sim_ping(p: &dvl_gapfill_sim::SimPing) -> BenchPing {
    BenchPing { stamp_s: p.stamp, beams: p.beams, altitude_m: Some(p.altitude), depth_m: Some(p.depth), truth_mps: p.velocity }
}

/// A sim cell: the MissBeamNet geometry at `spec`'s noise, speed and rate, the
/// bank in `o.models_dir` checked against that geometry and period.
pub fn sim_cell(spec: &SimCellSpec, o: &BenchOptions) -> Result<Cell, BenchError> {
    let geometry_config = GeometryConfig::missbeamnet();
    let geometry = BeamGeometry::new(geometry_config.clone())?;
    let engine = EngineConfig {
        geometry: geometry_config,
        sample_period_s: 1.0 / spec.rate_hz,
        beam_sigma_mps: spec.beam_noise_mps,
        ..EngineConfig::default()
    };
    let config = SimConfig {
        rate_hz: spec.rate_hz,
        beam_noise_mps: spec.beam_noise_mps,
        single_dropout_prob: 0.0,
        outage_rate_per_s: 0.0,
        speed_mps: [spec.speed_mps, spec.speed_mps],
        ..SimConfig::default()
    };
    let (bank, bank_note) = load_bank(&o.models_dir, &engine);
    Ok(Cell {
        name: format!("sim, beam noise {:.3} m/s, {} m/s, {} Hz", spec.beam_noise_mps, spec.speed_mps, spec.rate_hz),
        source: CellSource::Sim { speed_mps: spec.speed_mps, rate_hz: spec.rate_hz, duration_s: spec.duration_s },
        beam_noise_mps: spec.beam_noise_mps,
        engine,
        bank,
        bank_note,
        pings: Pings::Sim(Box::new(SimRun { config, geometry, pings: (spec.duration_s * spec.rate_hz).round() as usize })),
    })
}

/// The bank in `dir` as the engine `engine` would load it (geometry, window,
/// period checked), with a note saying how many models loaded.
fn load_bank(dir: &Path, engine: &EngineConfig) -> (ModelBank, String) {
    let expect =
        Expectation { geometry: engine.geometry.clone(), window_len: engine.window.length, sample_period_s: Some(engine.sample_period_s) };
    let bank = ModelBank::load_dir(dir, &expect, Backend::Fused);
    let count = |k: ProblemKind| bank.problems.values().filter(|p| p.kind == k).count();
    let (refused, missing, unreadable) = (count(ProblemKind::Refused), count(ProblemKind::Missing), count(ProblemKind::Unreadable));
    let total = Pattern::partial().len();
    let mut note = format!("{}: {} of {total} models loaded", dir.display(), bank.len());
    let refused_why = format!("refused ({} differs)", refused_fields(&bank).join(", "));
    for (n, why) in [(refused, refused_why.as_str()), (missing, "missing"), (unreadable, "unreadable")] {
        if n > 0 {
            note.push_str(&format!(", {n} {why}"));
        }
    }
    if bank.is_empty() {
        note.push_str(": the model method runs with an empty bank");
    }
    (bank, note)
}

/// The metadata fields the refused models of `bank` disagree on (`sample_period_s`, …),
/// read from the problems' text (``field `NAME` ``), each once.
fn refused_fields(bank: &ModelBank) -> Vec<String> {
    let mut fields: Vec<String> = bank
        .problems
        .values()
        .filter(|p| p.kind == ProblemKind::Refused)
        .filter_map(|p| p.text.split_once("field `").and_then(|(_, rest)| rest.split_once('`')).map(|(f, _)| f.to_string()))
        .collect();
    fields.sort();
    fields.dedup();
    if fields.is_empty() {
        fields.push("the metadata".to_string());
    }
    fields
}

/// A recording loaded once: its runs before noise, and how to run it.
#[derive(Debug, Clone)]
struct Recorded {
    label: String,
    engine: EngineConfig,
    bank_dir: PathBuf,
    runs: Vec<Vec<BenchPing>>,
    period_s: f64,
}

/// The recording cells: each shared recording found under `o.data_dir` at
/// every [`ADDED_NOISE_MPS`]; and a message for each one not found (all of
/// them when the folder is missing).
pub fn recording_cells(o: &BenchOptions) -> Result<(Vec<Cell>, Vec<String>), BenchError> {
    if !o.data_dir.is_dir() {
        let why = format!("{}: not found: the recording cells are skipped (the sim cells ran)", o.data_dir.display());
        return Ok((Vec::new(), vec![why]));
    }
    let mut cells = Vec::new();
    let mut skipped = Vec::new();
    let loaded = [missbeamnet(o)?, beamsnet(o)?, a50(o)?];
    for found in loaded {
        match found {
            Ok(rec) => cells.extend(ADDED_NOISE_MPS.iter().map(|&sigma| recording_cell(&rec, sigma))),
            Err(why) => skipped.push(why),
        }
    }
    Ok((cells, skipped))
}

/// `rec` with `sigma` m/s of added beam noise.
fn recording_cell(rec: &Recorded, sigma: f64) -> Cell {
    let engine = EngineConfig { beam_sigma_mps: sigma, ..rec.engine.clone() };
    let (bank, bank_note) = load_bank(&rec.bank_dir, &engine);
    Cell {
        name: format!("{} + beam noise {sigma:.3} m/s", rec.label),
        source: CellSource::Recording {
            data: rec.label.clone(),
            runs: rec.runs.len(),
            pings: rec.runs.iter().map(Vec::len).sum(),
            period_s: rec.period_s,
        },
        beam_noise_mps: sigma,
        engine,
        bank,
        bank_note,
        pings: Pings::Recorded { runs: rec.runs.clone() },
    }
}

/// Rows as a run of pings `period_s` apart, the rows' velocity as truth.
fn record_pings(rows: &[Record], period_s: f64) -> Vec<BenchPing> {
    rows.iter()
        .enumerate()
        .map(|(k, r)| BenchPing {
            stamp_s: k as f64 * period_s,
            beams: r.beams,
            altitude_m: Some(r.altitude),
            depth_m: None,
            truth_mps: r.velocity,
        })
        .collect()
}

/// A file the bench needs, or the message saying it is skipped.
fn required(path: PathBuf) -> Result<PathBuf, String> {
    if path.exists() {
        Ok(path)
    } else {
        Err(format!("{}: not found: skipped", path.display()))
    }
}

/// The MissBeamNet test split (one run at 1 s).
fn missbeamnet(o: &BenchOptions) -> Result<Result<Recorded, String>, BenchError> {
    let path = match required(o.data_dir.join("missbeamnet/test_data.csv")) {
        Ok(p) => p,
        Err(why) => return Ok(Err(why)),
    };
    let rows = data::load_csv(&path)?;
    let engine = EngineConfig::default();
    let runs = vec![record_pings(&rows, engine.sample_period_s)];
    let label = "MissBeamNet test split".to_string();
    Ok(Ok(Recorded { label, period_s: engine.sample_period_s, engine, bank_dir: o.models_dir.clone(), runs }))
}

/// BeamsNet missions 8 and 9 (one run each at 1 s).
fn beamsnet(o: &BenchOptions) -> Result<Result<Recorded, String>, BenchError> {
    let path = match required(o.data_dir.join("beamsnet/beamsnet_trainval.csv")) {
        Ok(p) => p,
        Err(why) => return Ok(Err(why)),
    };
    let rows = data::load_csv(&path)?;
    let found = data::missions(&rows, &MissionRule::default());
    let chosen = data::mission_numbers(BEAMSNET_MISSIONS, found.len(), &path)?;
    let engine = EngineConfig::default();
    let runs = chosen.iter().map(|&i| record_pings(&rows[found[i].clone()], engine.sample_period_s)).collect();
    let label = "BeamsNet missions 8-9".to_string();
    Ok(Ok(Recorded { label, period_s: engine.sample_period_s, engine, bank_dir: o.models_dir.clone(), runs }))
}

/// The three A50 recordings (one run each: the consistent full pings at the recording's period).
fn a50(o: &BenchOptions) -> Result<Result<Recorded, String>, BenchError> {
    let dir = o.data_dir.join("waterlinked_a50");
    let mut paths = Vec::new();
    for name in A50_RECORDINGS {
        match required(dir.join(name)) {
            Ok(p) => paths.push(p),
            Err(why) => return Ok(Err(why)),
        }
    }
    let config = preset_config(&o.a50_preset)?;
    let mut runs = Vec::new();
    let mut periods = Vec::new();
    for path in &paths {
        let bag = read_bag(path).map_err(|source| BenchError::Bag { path: path.clone(), source })?;
        let rec = recording_from_bag(&bag, path, &config)?;
        let rows: Vec<Record> = rec.segments.concat();
        runs.push(record_pings(&rows, rec.period_s));
        periods.push(rec.period_s);
    }
    periods.sort_by(f64::total_cmp);
    let period_s = periods.get(periods.len() / 2).copied().unwrap_or(config.engine.sample_period_s);
    let label = "A50 recordings (3)".to_string();
    let bank_dir = o.models_dir.join("water_linked_a50");
    Ok(Ok(Recorded { label, engine: config.engine, bank_dir, runs, period_s }))
}

/// The node configuration of a params file (defaults for what it does not set).
fn preset_config(path: &Path) -> Result<NodeConfig, BenchError> {
    let fail = |source| BenchError::Config { path: path.to_path_buf(), source };
    let file = path.display().to_string();
    let args = RosArgs::parse(["--ros-args", "--params-file", file.as_str()]).map_err(|e| fail(e.into()))?;
    NodeConfig::from_args(&args, &RosEnv::default()).map_err(fail)
}
