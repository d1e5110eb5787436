//! Simulated pings as input messages, for the demo, the tests and the benchmark.
//! A dropped beam is encoded the way each message type marks it (`valid =
//! false`; NaN velocity for `marine_acoustic_msgs/Dvl`, which has no per-beam flag).

use dvl_gapfill_msgs::builtin_interfaces::Time;
use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_msgs::std_msgs::Header;
use dvl_gapfill_msgs::{dvl_msgs, marine_acoustic_msgs};
use dvl_gapfill_sim::SimPing;

fn header(p: &SimPing, frame: &str) -> Header {
    Header { stamp: Time::from_secs_f64(p.stamp).unwrap_or_default(), frame_id: frame.to_string() }
}

/// The ping as `dvl_gapfill_msgs/DvlBeams`.
pub fn dvl_beams(p: &SimPing, frame: &str) -> DvlBeams {
    let mut valid = [false; 4];
    let mut velocity = [0.0; 4];
    for i in 0..4 {
        valid[i] = !p.pattern.is_missing(i);
        velocity[i] = if valid[i] { p.beams[i] } else { 0.0 };
    }
    DvlBeams { header: header(p, frame), velocity, valid, range: [f64::NAN; 4], velocity_variance: [0.0; 4], altitude: p.altitude }
}

/// The ping as `marine_acoustic_msgs/Dvl` (beam velocities are float32 there).
pub fn marine_dvl(p: &SimPing, frame: &str) -> marine_acoustic_msgs::Dvl {
    let mut m = marine_acoustic_msgs::Dvl {
        header: header(p, frame),
        velocity_mode: 1,
        altitude: p.altitude,
        beam_velocities_valid: true,
        beam_ranges_valid: false,
        sound_speed: 1500.0,
        ..Default::default()
    };
    for i in 0..4 {
        m.beam_velocity[i] = if p.pattern.is_missing(i) { f32::NAN } else { p.beams[i] as f32 };
        m.beam_velocity_covar[i] = -1.0;
        m.range[i] = f64::NAN;
    }
    m.num_good_beams = p.pattern.measured_count() as u8;
    m.velocity_covar = [-1.0; 9];
    m
}

/// The ping as Water Linked `dvl_msgs/DVL` (transducer ids 0..=3).
pub fn waterlinked_dvl(p: &SimPing, frame: &str) -> dvl_msgs::Dvl {
    let beams = (0..4)
        .map(|i| dvl_msgs::DvlBeam {
            id: i as i64,
            velocity: if p.pattern.is_missing(i) { 0.0 } else { p.beams[i] },
            distance: p.altitude,
            rssi: -40.0,
            nsd: -90.0,
            valid: !p.pattern.is_missing(i),
        })
        .collect();
    dvl_msgs::Dvl {
        header: header(p, frame),
        altitude: p.altitude,
        beams,
        velocity: dvl_gapfill_msgs::geometry_msgs::Vector3::new(p.velocity.x, p.velocity.y, p.velocity.z),
        velocity_valid: p.pattern.measured_count() >= 3,
        covariance: vec![0.0; 9],
        form: "json_v3".into(),
        ..Default::default()
    }
}
