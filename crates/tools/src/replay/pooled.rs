//! Recordings scored the way the node runs: masked replay
//! ([`crate::replay::replay`]) of each recording with a bank, every method on
//! the same masked pings, pooled per number of missing beams (`train --holdout`
//! on a freshly trained bank, `eval --bag` on any bank).

use std::path::Path;

use dvl_gapfill_core::engine::Method;
use dvl_gapfill_ros::params::NodeConfig;

use super::{replay, MaskSpec, ReplayError, ReplayOptions};
use crate::bag::Bag;

/// The masks recordings are scored with: hidden beams on random
/// single pings (three seeds) and 2 s outages every 8 s.
pub const SCORE_MASKS: [(&str, u64); 4] = [("random:0.3", 1), ("random:0.3", 2), ("random:0.3", 3), ("outage:2s:every=8s", 1)];

/// Pooled velocity RMSE of one method for one mask kind and missing count.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PooledScore {
    /// The mask kind (`random:0.3` pooled over its seeds, or the outage spec).
    pub mask: String,
    /// Missing beams (1, 2, 3).
    pub missing: usize,
    /// The method.
    pub method: String,
    /// Samples scored.
    pub samples: usize,
    /// Velocity RMSE pooled over x/y/z and samples, m/s.
    pub velocity_rmse: f64,
    /// Mean full-state NEES (dim 3) against the pings' four-beam solutions
    /// (`None` when the method gave no covariance).
    pub full_nees: Option<f64>,
    /// Share of those inside the 95 % χ²₃ ellipsoid.
    pub full_inside95: Option<f64>,
    /// Fills behind [`PooledScore::full_nees`].
    pub full_nees_samples: usize,
}

/// Running sums of one (mask, missing, method): squared error and samples,
/// then NEES, inside share and the samples behind them.
#[derive(Debug, Default, Clone, Copy)]
struct Sums {
    se: f64,
    n: usize,
    nees: f64,
    inside: f64,
    nees_n: usize,
}

/// Sums of squared errors and NEES per (mask, missing, method).
#[derive(Debug, Default, Clone)]
pub struct Pool {
    sums: std::collections::BTreeMap<(String, usize, String), Sums>,
}

impl Pool {
    /// Adds one replay's score rows under `mask`: the velocity error of rows
    /// with scored samples, the full-state NEES of rows that have one.
    pub fn add(&mut self, mask: &str, rows: &[crate::eval::Row]) {
        for r in rows {
            let scored = r.samples > 0 && r.velocity_rmse.is_finite();
            let nees = match (r.full_nees, r.full_inside95, r.full_nees_samples) {
                (Some(x), Some(i), Some(k)) => Some((x, i, k)),
                _ => None,
            };
            if !scored && nees.is_none() {
                continue;
            }
            let missing = r.pattern.split(',').count();
            let e = self.sums.entry((mask.to_string(), missing, r.method.clone())).or_default();
            if scored {
                e.se += r.velocity_rmse * r.velocity_rmse * r.samples as f64;
                e.n += r.samples;
            }
            if let Some((x, i, k)) = nees {
                e.nees += x * k as f64;
                e.inside += i * k as f64;
                e.nees_n += k;
            }
        }
    }

    /// The pooled scores.
    pub fn scores(&self) -> Vec<PooledScore> {
        self.sums
            .iter()
            .map(|((mask, missing, method), e)| PooledScore {
                mask: mask.clone(),
                missing: *missing,
                method: method.clone(),
                samples: e.n,
                velocity_rmse: (e.se / e.n.max(1) as f64).sqrt(),
                full_nees: (e.nees_n > 0).then(|| e.nees / e.nees_n as f64),
                full_inside95: (e.nees_n > 0).then(|| e.inside / e.nees_n as f64),
                full_nees_samples: e.nees_n,
            })
            .collect()
    }
}

/// Replays `bag` with every [`SCORE_MASKS`] mask, the bank in `model_dir`
/// and the default method of `config`, adding the score rows to `pool`.
pub fn score_recording(bag: &Bag, name: &str, config: &NodeConfig, model_dir: &Path, pool: &mut Pool) -> Result<(), ReplayError> {
    let mut cfg = config.clone();
    cfg.model_dir = Some(model_dir.to_path_buf());
    cfg.engine.method = Method::Model;
    for (spec, seed) in SCORE_MASKS {
        let mut o = ReplayOptions::new(cfg.clone());
        o.mask = Some(MaskSpec::parse(spec)?);
        o.seed = seed;
        o.keep_records = false;
        o.bag_name = name.to_string();
        let out = replay::<std::io::Cursor<Vec<u8>>>(bag, None, &o)?;
        pool.add(spec, &out.rows);
    }
    Ok(())
}

/// The pooled scores as a markdown table: per mask and missing count, the
/// plain hold, the adaptive hold and the default method (model).
pub fn pooled_table(scores: &[PooledScore]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("| mask | missing | samples | hold (m/s) | adaptive hold | model (default method) | model vs hold | full NEES (dim 3), inside 95 % |\n|---|---|---|---|---|---|---|---|\n");
    let mut keys: Vec<(String, usize)> = scores.iter().map(|x| (x.mask.clone(), x.missing)).collect();
    keys.dedup();
    for (mask, missing) in keys {
        let get = |m: &str| scores.iter().find(|x| x.mask == mask && x.missing == missing && x.method == m);
        let (Some(h), Some(a), Some(md)) = (get("hold"), get("adaptive_hold"), get("model")) else { continue };
        let gain =
            if h.velocity_rmse > 0.0 { format!("{:+.1} %", 100.0 * (md.velocity_rmse / h.velocity_rmse - 1.0)) } else { "–".into() };
        let nees = match (md.full_nees, md.full_inside95) {
            (Some(n), Some(i)) => format!("{n:.2}, {:.1} %", 100.0 * i),
            _ => "–".into(),
        };
        let _ = writeln!(
            s,
            "| {mask} | {missing} | {} | {:.4} | {:.4} | {:.4} | {gain} | {nees} |",
            md.samples, h.velocity_rmse, a.velocity_rmse, md.velocity_rmse
        );
    }
    s
}
