//! A-KIT probe (issue #40): the depth-rate row through the node's engine on
//! the A-KIT trajectories' CSVs directly (beams synthesized in the Workhorse
//! geometry, attitude and depth from `gt.csv` at a lag of `--lag` rows), every
//! partial pattern previewed on every four-beam ping, with the row on and off.
//!
//! `cargo run --release --example akit_probe -- [--lag ROWS | --tau S | --fit-tau] [--models DIR] TRAJECTORY_DIR...`
//!
//! `--fit-tau`: for each trajectory, the INS offset is fitted on the others
//! (a 0.25 s grid over 0–3 s, by the depth rate's RMS disagreement with the
//! DVL's world-vertical velocity: no fill is scored to choose it). Its
//! output is the table in `docs/journal.md`, 2026-12-25, "Depth and attitude".

use std::path::{Path, PathBuf};

use dvl_gapfill_core::engine::{DvlSample, Engine, EngineConfig, Method};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::model::{Backend, Expectation, ModelBank};
use dvl_gapfill_core::pattern::Pattern;
use nalgebra::{UnitQuaternion, Vector3};

struct Row {
    t: f64,
    v: Vector3<f64>,
    depth: f64,
    rpy: [f64; 3],
}

fn read(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().skip(1).map(|l| l.split(',').map(|x| x.trim().parse().unwrap_or(f64::NAN)).collect()).collect()
}

fn load(dir: &Path) -> Vec<Row> {
    let dvl = read(&dir.join("dvl.csv"));
    let gt = read(&dir.join("gt.csv"));
    dvl.iter().zip(&gt).map(|(d, g)| Row { t: d[0], v: Vector3::new(d[1], d[2], d[3]), depth: -g[3], rpy: [g[7], g[8], g[9]] }).collect()
}

/// Linear interpolation of `f` over `rows` at `x`.
fn at(rows: &[Row], x: f64, f: &dyn Fn(&Row) -> f64) -> f64 {
    let j = rows.partition_point(|w| w.t <= x).clamp(1, rows.len() - 1);
    let (w0, w1) = (&rows[j - 1], &rows[j]);
    f(w0) + (f(w1) - f(w0)) * (x - w0.t) / (w1.t - w0.t)
}

/// The attitude and the depth rate (over the second before) at `td`.
fn aiding(rows: &[Row], td: f64) -> (UnitQuaternion<f64>, f64) {
    let rpy: [f64; 3] = std::array::from_fn(|i| at(rows, td, &|w: &Row| w.rpy[i]));
    (UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]), at(rows, td, &|w: &Row| w.depth) - at(rows, td - 1.0, &|w: &Row| w.depth))
}

/// The offset (s, a grid of 0.25 s over 0..3) whose depth rate agrees best
/// with the DVL's world-vertical velocity over `sets` (RMS).
fn fit_tau(sets: &[&Vec<Row>]) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for step in 0..=12 {
        let tau = step as f64 * 0.25;
        let (mut sq, mut n) = (0.0, 0.0);
        for rows in sets {
            for r in rows.iter().skip(2).take(rows.len().saturating_sub(8)) {
                let (q, rate) = aiding(rows, r.t + tau);
                sq += (rate - dvl_gapfill_core::vertical::down_in_dvl(&q).dot(&r.v)).powi(2);
                n += 1.0;
            }
        }
        if (sq / n) < best.0 {
            best = (sq / n, tau);
        }
    }
    best.1
}

#[derive(Default, Clone)]
struct Acc {
    sq: f64,
    n: f64,
    nees: f64,
    k: f64,
}

fn main() {
    let mut lag = 1usize;
    let mut tau: Option<f64> = None;
    let mut tau_fit = false;
    let mut models = PathBuf::from("models");
    let mut dirs = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--lag" => lag = args.next().and_then(|x| x.parse().ok()).expect("--lag ROWS"),
            "--tau" => tau = args.next().and_then(|x| x.parse().ok()),
            "--fit-tau" => tau_fit = true,
            "--models" => models = PathBuf::from(args.next().expect("--models DIR")),
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    let geometry = GeometryConfig { tilt_deg: 30.0, azimuths_deg: [45.0, 135.0, 225.0, 315.0], signs: [1.0; BEAMS] };
    let g = BeamGeometry::new(geometry.clone()).expect("geometry");
    let base = EngineConfig { geometry: geometry.clone(), ..EngineConfig::default() };
    let expect = Expectation { geometry, window_len: base.window.length, sample_period_s: Some(1.0) };
    let bank = ModelBank::load_dir(&models, &expect, Backend::Fused);
    let methods = [Method::Model, Method::Hold, Method::StateSpace];
    let patterns = Pattern::partial();
    let mut acc = vec![vec![[Acc::default(), Acc::default()]; patterns.len()]; methods.len()];
    let all: Vec<Vec<Row>> = dirs.iter().map(|d| load(d)).collect();
    for (di, rows) in all.iter().enumerate() {
        let others: Vec<&Vec<Row>> = all.iter().enumerate().filter(|(j, _)| *j != di).map(|(_, r)| r).collect();
        let fitted = if others.is_empty() { 1.0 } else { fit_tau(&others) };
        let tau = if tau_fit { Some(fitted) } else { tau };
        eprintln!("{}: tau {:?}", dirs[di].display(), tau);
        for (mi, &m) in methods.iter().enumerate() {
            for (on, slot) in [(false, 0usize), (true, 1)] {
                let mut cfg = EngineConfig { method: m, ..base.clone() };
                cfg.depth_row.enabled = on;
                let mut e = Engine::new(cfg, if m == Method::Model { bank.clone() } else { ModelBank::empty() }).expect("engine");
                for k in 1..rows.len().saturating_sub(lag.max(4)) {
                    let r = &rows[k];
                    let a = &rows[k + lag];
                    let (q, rate) = match tau {
                        None => (
                            UnitQuaternion::from_euler_angles(a.rpy[0], a.rpy[1], a.rpy[2]),
                            (a.depth - rows[k + lag - 1].depth) / (a.t - rows[k + lag - 1].t),
                        ),
                        Some(tau) => aiding(rows, r.t + tau),
                    };
                    let beams: [Option<f64>; BEAMS] = std::array::from_fn(|i| Some(g.row(i).dot(&r.v)));
                    let s = DvlSample { dvl_to_ned: Some(q), depth_rate_mps: Some(rate), ..DvlSample::new(r.t, beams) };
                    if k > 40 {
                        for (pi, &p) in patterns.iter().enumerate() {
                            let est = e.preview(&s.clone().masked(p)).expect("preview");
                            let (Ok(v), Some(cov)) = (est.velocity, est.covariance) else { continue };
                            let n = g.open_basis(p);
                            let err = n.transpose() * nalgebra::DVector::from_column_slice((v - r.v).as_slice());
                            let c = n.transpose() * nalgebra::DMatrix::from_column_slice(3, 3, cov.as_slice()) * &n;
                            let a = &mut acc[mi][pi][slot];
                            a.sq += err.norm_squared();
                            a.n += 1.0;
                            if let Some(ci) = c.try_inverse() {
                                a.nees += (err.transpose() * ci * &err)[0];
                                a.k += n.ncols() as f64;
                            }
                        }
                    }
                    e.step(&s).expect("step");
                }
                let _ = (mi, slot);
            }
        }
    }
    for (mi, m) in methods.iter().enumerate() {
        println!("{}", m.name());
        for (pi, p) in patterns.iter().enumerate() {
            let [off, on] = &acc[mi][pi];
            let rms = |a: &Acc| (a.sq / a.n.max(1.0)).sqrt();
            println!(
                "  {:>5}  off {:.4}  on {:.4}  {:+6.1}%  nees/dim off {:.2} on {:.2}",
                p.to_string(),
                rms(off),
                rms(on),
                100.0 * (rms(on) / rms(off) - 1.0),
                off.nees / off.k.max(1.0),
                on.nees / on.k.max(1.0),
            );
        }
    }
}
