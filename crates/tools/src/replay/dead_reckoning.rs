//! What a fill does to position: the published velocity dead-reckoned
//! through every masked stretch, for each method and for the unmasked run.
//!
//! A *stretch* is a run of consecutive pings the mask hid beams of (one
//! outage of an `outage:` mask; every masked ping of a `pattern:` mask, when
//! consecutive). Through it each track integrates the horizontal part of
//! `R·v` (R = the ping's attitude, DVL frame to north-east-down; v = the
//! velocity, DVL frame) from zero at the stretch's first ping, **each ping's
//! velocity held over the step to the next ping's stamp** (a zero-order hold,
//! the way a filter fusing the twist at its stamp propagates it). The
//! stretch's last masked ping is held until the first ping after it, whose
//! stamp ends the stretch: a 10 s outage of a 1 Hz DVL is ten steps of ~1 s.
//!
//! The truth is the unmasked run: the same pings, all beams, stepped by the
//! same node logic. At the stretch's end the horizontal distance between a
//! method's position and the truth's is its end error, in metres and in % of
//! the truth's horizontal path length over the stretch. A ping a method
//! withheld keeps that method's previous velocity (counted); a stretch with a
//! ping without attitude is not scored (counted); a stretch still open when
//! the recording ends is kept but marked incomplete and left out of the
//! summary.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector2, Vector3};

/// The horizontal NED displacement (north, east), m, of `velocity_mps` (DVL
/// frame) rotated by `dvl_to_ned` and held for `dt_s`.
pub fn horizontal_step_m(dvl_to_ned: &UnitQuaternion<f64>, velocity_mps: &Vector3<f64>, dt_s: f64) -> Vector2<f64> {
    let ned = dvl_to_ned.transform_vector(velocity_mps);
    Vector2::new(ned.x, ned.y) * dt_s
}

/// One horizontal track through a stretch: position from the stretch's start
/// and path length.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Track {
    /// North, east from the stretch's start, m.
    pub position_m: Vector2<f64>,
    /// Horizontal path length, m.
    pub path_m: f64,
}

impl Track {
    /// Adds one step ([`horizontal_step_m`]).
    pub fn step(&mut self, dvl_to_ned: &UnitQuaternion<f64>, velocity_mps: &Vector3<f64>, dt_s: f64) {
        let d = horizontal_step_m(dvl_to_ned, velocity_mps, dt_s);
        self.position_m += d;
        self.path_m += d.norm();
    }
}

/// One ping as dead reckoning sees it: stamp, whether the mask hid beams,
/// attitude, and the velocities of the truth and of each method.
#[derive(Debug, Clone, Copy)]
pub struct PingVelocities<'a> {
    /// Header stamp, s.
    pub stamp_s: f64,
    /// The mask hid beams of this ping.
    pub masked: bool,
    /// The mask's pattern name (`m12`), for the stretch's row.
    pub pattern: &'a str,
    /// The attitude paired with the ping, DVL frame to NED.
    pub dvl_to_ned: Option<UnitQuaternion<f64>>,
    /// The unmasked run's published velocity, m/s, DVL frame (`None` = withheld).
    pub truth_mps: Option<Vector3<f64>>,
    /// Each method's published velocity on the masked ping, m/s, DVL frame.
    pub methods_mps: &'a [(&'a str, Option<Vector3<f64>>)],
}

/// One method's position error at a stretch's end.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MethodEnd {
    /// Method name.
    pub method: String,
    /// Horizontal distance to the truth's position at the end, m.
    pub end_error_m: f64,
    /// [`MethodEnd::end_error_m`] in % of the truth's path length (`None` when it did not move).
    pub end_error_pct: Option<f64>,
    /// North, east error (method − truth) at the end, m.
    pub end_error_ne_m: [f64; 2],
    /// Pings of the stretch this method withheld (its previous velocity held).
    pub withheld: usize,
}

/// One masked stretch dead-reckoned.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StretchResult {
    /// Stamp of its first masked ping, s.
    pub start_s: f64,
    /// Stamp its dead reckoning ends at (the first ping after it), s.
    pub end_s: f64,
    /// Masked pings in it.
    pub pings: usize,
    /// The mask's pattern on its first ping.
    pub pattern: String,
    /// The truth's horizontal path length over it, m.
    pub distance_m: f64,
    /// The truth's straight-line horizontal displacement over it, m.
    pub displacement_m: f64,
    /// False when the recording ended inside it (not in the summary).
    pub complete: bool,
    /// Pings without attitude (a stretch with any is not scored: no methods).
    pub without_attitude: usize,
    /// Pings the unmasked run withheld (its previous velocity held).
    pub truth_withheld: usize,
    /// The end error of every method (empty when not scored).
    pub methods: Vec<MethodEnd>,
}

/// The end errors of one method over the scored stretches.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MethodSummary {
    /// Method name.
    pub method: String,
    /// Stretches scored.
    pub stretches: usize,
    /// Mean end error, m.
    pub mean_m: f64,
    /// RMS end error, m.
    pub rms_m: f64,
    /// Largest end error, m.
    pub max_m: f64,
    /// Mean end error, % of distance travelled (stretches that moved).
    pub mean_pct: Option<f64>,
    /// RMS end error, %.
    pub rms_pct: Option<f64>,
    /// Largest end error, %.
    pub max_pct: Option<f64>,
}

/// Dead reckoning through the masked stretches of one replay (`--json`'s
/// `dead_reckoning`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DeadReckoning {
    /// How the velocity is integrated.
    pub integration: String,
    /// What the truth is.
    pub truth: String,
    /// The method the node publishes (configured).
    pub primary: String,
    /// Every stretch, in order.
    pub stretches: Vec<StretchResult>,
    /// Per method over the complete, scored stretches.
    pub summary: Vec<MethodSummary>,
    /// Stretches not scored for a ping without attitude.
    pub stretches_without_attitude: usize,
}

impl DeadReckoning {
    /// The stretches in the summary: complete, with attitude.
    pub fn scored(&self) -> impl Iterator<Item = &StretchResult> {
        self.stretches.iter().filter(|s| s.complete && !s.methods.is_empty())
    }

    /// The summary as text lines (the end of replay's printed summary).
    pub fn text(&self) -> String {
        let mut s = format!(
            "dead reckoning through {} masked stretches ({} scored, {} without attitude), horizontal end error vs the unmasked run:\n",
            self.stretches.len(),
            self.scored().count(),
            self.stretches_without_attitude
        );
        for m in &self.summary {
            let pct = |x: Option<f64>| x.map(|v| format!("{v:.1} %")).unwrap_or_else(|| "-".into());
            s.push_str(&format!(
                "  {:13} mean {:.2} m ({}), RMS {:.2} m ({}), max {:.2} m ({}) over {} stretches{}\n",
                m.method,
                m.mean_m,
                pct(m.mean_pct),
                m.rms_m,
                pct(m.rms_pct),
                m.max_m,
                pct(m.max_pct),
                m.stretches,
                if m.method == self.primary { " (published)" } else { "" }
            ));
        }
        s
    }

    /// The summary row of `method`.
    pub fn summary_of(&self, method: &str) -> Option<&MethodSummary> {
        self.summary.iter().find(|s| s.method == method)
    }
}

/// The ping whose velocity is held until the next stamp.
#[derive(Debug, Clone)]
struct Held {
    stamp_s: f64,
    dvl_to_ned: Option<UnitQuaternion<f64>>,
    truth_mps: Option<Vector3<f64>>,
    methods_mps: Vec<Option<Vector3<f64>>>,
}

/// A stretch being integrated.
#[derive(Debug, Clone)]
struct Open {
    start_s: f64,
    pattern: String,
    pings: usize,
    without_attitude: usize,
    truth_withheld: usize,
    truth: Track,
    methods: Vec<(String, Track, usize)>,
    held: Held,
}

/// Feeds pings in stamp order ([`DeadReckoner::on_ping`]) and hands back the
/// stretches ([`DeadReckoner::finish`]).
#[derive(Debug, Clone, Default)]
pub struct DeadReckoner {
    primary: String,
    open: Option<Open>,
    last_truth_mps: Option<Vector3<f64>>,
    last_method_mps: BTreeMap<String, Vector3<f64>>,
    done: Vec<StretchResult>,
}

impl DeadReckoner {
    /// A reckoner whose published method is `primary`.
    pub fn new(primary: &str) -> Self {
        DeadReckoner { primary: primary.to_string(), ..Default::default() }
    }

    /// One ping, in stamp order.
    pub fn on_ping(&mut self, p: &PingVelocities<'_>) {
        if let Some(open) = self.open.as_mut() {
            integrate_held(open, p.stamp_s);
        }
        if p.masked {
            let held = self.held(p);
            match self.open.as_mut() {
                Some(open) => {
                    count_ping(open, p, &held);
                    open.held = held;
                }
                None => self.open = Some(self.start(p, held)),
            }
        } else if let Some(open) = self.open.take() {
            self.done.push(close(open, p.stamp_s, true));
        }
        if let Some(v) = p.truth_mps {
            self.last_truth_mps = Some(v);
        }
        for (m, v) in p.methods_mps {
            if let Some(v) = v {
                self.last_method_mps.insert((*m).to_string(), *v);
            }
        }
    }

    /// The velocities `p` holds: a withheld one replaced by the previous one.
    fn held(&self, p: &PingVelocities<'_>) -> Held {
        Held {
            stamp_s: p.stamp_s,
            dvl_to_ned: p.dvl_to_ned,
            truth_mps: p.truth_mps.or(self.last_truth_mps),
            methods_mps: p.methods_mps.iter().map(|(m, v)| v.or_else(|| self.last_method_mps.get(*m).copied())).collect(),
        }
    }

    fn start(&self, p: &PingVelocities<'_>, held: Held) -> Open {
        let mut open = Open {
            start_s: p.stamp_s,
            pattern: p.pattern.to_string(),
            pings: 0,
            without_attitude: 0,
            truth_withheld: 0,
            truth: Track::default(),
            methods: p.methods_mps.iter().map(|(m, _)| ((*m).to_string(), Track::default(), 0)).collect(),
            held: held.clone(),
        };
        count_ping(&mut open, p, &held);
        open
    }

    /// The stretches and their summary (a stretch open at the end is closed
    /// at its last ping, incomplete).
    pub fn finish(mut self) -> DeadReckoning {
        if let Some(open) = self.open.take() {
            let end = open.held.stamp_s;
            self.done.push(close(open, end, false));
        }
        let mut names: Vec<String> = self.done.iter().flat_map(|s| s.methods.iter().map(|m| m.method.clone())).collect();
        names.sort();
        names.dedup();
        let stretches = self.done;
        let scored: Vec<&StretchResult> = stretches.iter().filter(|s| s.complete && !s.methods.is_empty()).collect();
        let summary = names.iter().map(|m| summarize(m, &scored)).collect();
        DeadReckoning {
            integration: "each ping's velocity (rotated to NED by its attitude) held over the step to the next ping's stamp, from the stretch's first masked ping to the first ping after it".into(),
            truth: "the unmasked run: the same pings with all beams, stepped by the node's logic".into(),
            primary: self.primary,
            stretches_without_attitude: stretches.iter().filter(|s| s.without_attitude > 0).count(),
            summary,
            stretches,
        }
    }
}

/// Counts `p` into `open`: pings, pings without attitude, withheld velocities.
fn count_ping(open: &mut Open, p: &PingVelocities<'_>, held: &Held) {
    open.pings += 1;
    open.without_attitude += usize::from(held.dvl_to_ned.is_none());
    open.truth_withheld += usize::from(p.truth_mps.is_none());
    for ((_, _, withheld), (_, v)) in open.methods.iter_mut().zip(p.methods_mps) {
        *withheld += usize::from(v.is_none());
    }
}

/// Integrates the held ping of `open` up to `stamp_s` (nothing when time does
/// not go forward or the ping has no attitude).
fn integrate_held(open: &mut Open, stamp_s: f64) {
    let h = &open.held;
    let dt_s = stamp_s - h.stamp_s;
    let Some(r) = h.dvl_to_ned.filter(|_| dt_s.is_finite() && dt_s > 0.0) else { return };
    if let Some(v) = h.truth_mps {
        open.truth.step(&r, &v, dt_s);
    }
    for ((_, track, _), v) in open.methods.iter_mut().zip(&h.methods_mps) {
        if let Some(v) = v {
            track.step(&r, v, dt_s);
        }
    }
}

/// The stretch's result at `end_s`.
fn close(open: Open, end_s: f64, complete: bool) -> StretchResult {
    let truth = open.truth;
    let scored = open.without_attitude == 0;
    let methods = if scored {
        open.methods
            .into_iter()
            .map(|(method, track, withheld)| {
                let e = track.position_m - truth.position_m;
                let end_error_m = e.norm();
                MethodEnd {
                    method,
                    end_error_m,
                    end_error_pct: (truth.path_m > 0.0).then(|| 100.0 * end_error_m / truth.path_m),
                    end_error_ne_m: [e.x, e.y],
                    withheld,
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    StretchResult {
        start_s: open.start_s,
        end_s,
        pings: open.pings,
        pattern: open.pattern,
        distance_m: truth.path_m,
        displacement_m: truth.position_m.norm(),
        complete,
        without_attitude: open.without_attitude,
        truth_withheld: open.truth_withheld,
        methods,
    }
}

/// Mean, RMS and max of `x` (`None` when empty).
fn stats(x: &[f64]) -> Option<(f64, f64, f64)> {
    if x.is_empty() {
        return None;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    Some((mean, rms, x.iter().copied().fold(0.0, f64::max)))
}

/// The summary of `method` over `scored` stretches.
fn summarize(method: &str, scored: &[&StretchResult]) -> MethodSummary {
    let ends: Vec<&MethodEnd> = scored.iter().filter_map(|s| s.methods.iter().find(|m| m.method == method)).collect();
    let m: Vec<f64> = ends.iter().map(|e| e.end_error_m).collect();
    let pct: Vec<f64> = ends.iter().filter_map(|e| e.end_error_pct).collect();
    let (mean_m, rms_m, max_m) = stats(&m).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    let p = stats(&pct);
    MethodSummary {
        method: method.to_string(),
        stretches: ends.len(),
        mean_m,
        rms_m,
        max_m,
        mean_pct: p.map(|x| x.0),
        rms_pct: p.map(|x| x.1),
        max_pct: p.map(|x| x.2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pings at 1 Hz from t = 0, masked for `masked` (a range of ping indices),
    /// truth `v` and one method `v + bias`, all at attitude `q`; the reckoning.
    fn run(n: usize, masked: std::ops::Range<usize>, q: UnitQuaternion<f64>, v: Vector3<f64>, bias: Vector3<f64>) -> DeadReckoning {
        let mut dr = DeadReckoner::new("model");
        for k in 0..n {
            let m = masked.contains(&k);
            let est = if m { v + bias } else { v };
            let methods = [("model", Some(est))];
            dr.on_ping(&PingVelocities {
                stamp_s: k as f64,
                masked: m,
                pattern: "m12",
                dvl_to_ned: Some(q),
                truth_mps: Some(v),
                methods_mps: &methods,
            });
        }
        dr.finish()
    }

    #[test]
    fn constant_velocity_masked_equal_to_truth_gives_zero_error() {
        let heading = UnitQuaternion::from_euler_angles(0.0, 0.0, 30f64.to_radians());
        let dr = run(30, 5..15, heading, Vector3::new(2.0, 0.1, 0.05), Vector3::zeros());
        assert_eq!(dr.stretches.len(), 1);
        let s = &dr.stretches[0];
        assert!(s.complete);
        assert_eq!((s.start_s, s.end_s, s.pings), (5.0, 15.0, 10));
        let speed = (2.0f64.powi(2) + 0.1f64.powi(2)).sqrt();
        assert!((s.distance_m - 10.0 * speed).abs() < 1e-9, "{}", s.distance_m);
        assert!(s.methods[0].end_error_m < 1e-12);
        assert_eq!(dr.summary_of("model").map(|x| x.stretches), Some(1));
    }

    #[test]
    fn a_velocity_bias_gives_bias_times_duration() {
        let bias = Vector3::new(0.0, 0.05, 0.0);
        let dr = run(40, 10..20, UnitQuaternion::identity(), Vector3::new(1.5, 0.0, 0.0), bias);
        let e = &dr.stretches[0].methods[0];
        assert!((e.end_error_m - 0.05 * 10.0).abs() < 1e-12, "{}", e.end_error_m);
        assert!((e.end_error_ne_m[1] - 0.5).abs() < 1e-12);
        assert!((e.end_error_pct.unwrap() - 100.0 * 0.5 / 15.0).abs() < 1e-9);
        let s = dr.summary_of("model").unwrap();
        assert!((s.rms_m - 0.5).abs() < 1e-12 && (s.max_m - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_rotated_attitude_rotates_the_track() {
        let v = Vector3::new(1.0, 0.0, 0.0);
        let yaw90 = UnitQuaternion::from_euler_angles(0.0, 0.0, 90f64.to_radians());
        let d = horizontal_step_m(&yaw90, &v, 2.0);
        assert!((d - Vector2::new(0.0, 2.0)).norm() < 1e-12, "{d}");
        // a bias along the DVL's x axis shows east when the vehicle heads east
        let dr = run(20, 2..7, yaw90, v, Vector3::new(0.1, 0.0, 0.0));
        let e = dr.stretches[0].methods[0].end_error_ne_m;
        assert!(e[0].abs() < 1e-12 && (e[1] - 0.5).abs() < 1e-12, "{e:?}");
        // pitched 90° nose down: all of the forward velocity goes down, none horizontal
        let down = UnitQuaternion::from_euler_angles(0.0, -90f64.to_radians(), 0.0);
        assert!(horizontal_step_m(&down, &v, 1.0).norm() < 1e-12);
    }

    #[test]
    fn withheld_holds_the_previous_velocity_and_no_attitude_is_not_scored() {
        let mut dr = DeadReckoner::new("hold");
        let v = Vector3::new(1.0, 0.0, 0.0);
        for k in 0..10 {
            let m = (2..6).contains(&k);
            let methods = [("hold", if k == 3 { None } else { Some(v) })];
            let q = if k >= 8 { None } else { Some(UnitQuaternion::identity()) };
            dr.on_ping(&PingVelocities {
                stamp_s: k as f64,
                masked: m || k == 8,
                pattern: "m1",
                dvl_to_ned: q,
                truth_mps: Some(v),
                methods_mps: &methods,
            });
        }
        let d = dr.finish();
        assert_eq!(d.stretches.len(), 2);
        assert_eq!(d.stretches[0].methods[0].withheld, 1);
        assert!(d.stretches[0].methods[0].end_error_m < 1e-12);
        assert!(d.stretches[1].methods.is_empty() && d.stretches[1].without_attitude == 1);
        assert_eq!(d.stretches_without_attitude, 1);
        assert_eq!(d.scored().count(), 1);
    }
}
