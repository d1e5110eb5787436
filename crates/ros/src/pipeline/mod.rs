//! The node's message logic without DDS, shared by the live node and `replay`:
//! payload → [`input::decode_input`] → [`NodeCore::on_message`] (engine step;
//! with an attitude source a ping first waits for the aiding stamped after it,
//! `wait`; a suspect four-beam ping is deferred to the next one, `defer`)
//! → twist + [`GapFillStatus`](dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus)
//! (+ `/diagnostics` on a timer). What replay measures offline is what the
//! node publishes at sea (`tests/it/replay_live.rs`).

pub mod aiding;
pub mod attitude;
pub mod beams_out;
pub mod convert;
mod core;
mod counters;
mod defer;
mod guard;
pub mod input;
mod status;
mod wait;

pub use self::attitude::{decode_attitude, AttitudeEvent, AttitudeSource};
pub use self::core::{level, Counters, NodeCore, Outputs};
pub use self::input::{decode_depth, decode_input, DepthEvent, InputType};
pub use self::status::{beam_covariance_row_major, twist_covariance};

use dvl_gapfill_core::engine::{Engine, EngineError};
use std::path::{Path, PathBuf};

use dvl_gapfill_core::model::{self, Expectation, ModelBank, ProblemKind};
use dvl_gapfill_core::pattern::Pattern;

use crate::params::NodeConfig;

/// The `model_dir` value that means "the models shipped with dvl_gapfill".
pub const SHIPPED_MODELS: &str = "shipped";

/// Where the shipped models are, relative to the running executable
/// ([`crate::shipped::roots`]): an installed `<prefix>/share/dvl_gapfill/models`
/// (binary in `<prefix>/bin` or, as `colcon build` installs it, `<prefix>/lib/dvl_gapfill`),
/// `models/` beside the binary, or the source tree's `models/` for a binary
/// built there (`target/<profile>/dvl_gapfill`). The first folder that holds a
/// model file wins; `None` when there is none.
pub fn shipped_model_dir() -> Option<PathBuf> {
    let first = format!("{}.safetensors", model::file_stem(Pattern::partial()[0]));
    crate::shipped::roots().into_iter().map(|r| r.join("models")).find(|d| d.join(&first).is_file())
}

/// The model folder `model_dir` names: [`SHIPPED_MODELS`] resolved by
/// [`shipped_model_dir`], `shipped/<bank>` a bank shipped in a subfolder of it
/// (e.g. `shipped/water_linked_a50`, the bank the A50 preset loads), a path as
/// given, `None` for empty (physics hold only).
pub fn resolve_model_dir(model_dir: Option<&Path>) -> Result<Option<PathBuf>, ModelDirError> {
    match model_dir {
        None => Ok(None),
        Some(d) if d.as_os_str() == SHIPPED_MODELS => shipped_model_dir().map(Some).ok_or(ModelDirError::ShippedNotFound),
        Some(d) => match d.strip_prefix(SHIPPED_MODELS) {
            Ok(sub) if !sub.as_os_str().is_empty() => {
                shipped_model_dir().map(|dir| Some(dir.join(sub))).ok_or(ModelDirError::ShippedNotFound)
            }
            _ => Ok(Some(d.to_path_buf())),
        },
    }
}

/// The shipped models could not be found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ModelDirError {
    /// No shipped model folder next to the executable.
    #[error("model_dir `shipped`: no models/ folder found beside the executable, in its ../share/dvl_gapfill/models or ../../share/dvl_gapfill/models (installed) or in the source tree: set model_dir to the folder with the lstm_<pattern>.safetensors files (physics hold only until then)")]
    ShippedNotFound,
}

/// Builds the engine from the configuration (models from `model_dir`, see
/// [`resolve_model_dir`]). Problems are logged once: one WARN when the folder
/// is missing or holds no model, one WARN naming the refused models and the
/// first reason otherwise.
pub fn build_engine(config: &NodeConfig) -> Result<Engine, EngineError> {
    Engine::new(config.engine.clone(), load_models(config))
}

/// The model bank `model_dir` names, checked against the configuration (see
/// [`build_engine`], which logs the same problems). Tools that run several
/// engines on one configuration load it once and clone it.
pub fn load_models(config: &NodeConfig) -> ModelBank {
    match resolve_model_dir(config.model_dir.as_deref()) {
        Ok(Some(dir)) => load_bank(&dir, config),
        Ok(None) => ModelBank::empty(),
        Err(e) => {
            log::warn!("{e}");
            ModelBank::empty()
        }
    }
}

fn load_bank(dir: &Path, config: &NodeConfig) -> ModelBank {
    let expect = Expectation {
        geometry: config.engine.geometry.clone(),
        window_len: config.engine.window.length,
        sample_period_s: Some(config.engine.sample_period_s),
    };
    if !dir.is_dir() {
        log::warn!("model folder {} does not exist: physics hold only (set model_dir)", dir.display());
        return ModelBank::load_dir(dir, &expect, config.backend);
    }
    let bank = ModelBank::load_dir(dir, &expect, config.backend);
    let missing = bank.problems.values().filter(|why| why.kind == ProblemKind::Missing).count();
    if bank.is_empty() && missing == bank.problems.len() {
        log::warn!("model folder {} holds no lstm_<pattern>.safetensors file: physics hold only", dir.display());
    } else if let Some((p, why)) = bank.problems.iter().next() {
        log::warn!(
            "{} of {} models in {} not used ({} missing); first, pattern {p}: {why}",
            bank.problems.len(),
            bank.problems.len() + bank.len(),
            dir.display(),
            missing
        );
    }
    bank
}
