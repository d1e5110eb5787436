//! `monitor` driven in a pseudo-terminal (tmux, on a private tmux socket):
//! `monitor --bag` on a replayed synthetic bag shows the bag's last numbers;
//! live `monitor` against `demo` (inside `unshare -n`, loopback only) shows
//! data arriving; `q` quits and the process exits.
//! Needs `tmux` (`apt-get install tmux`); fails with that hint when missing.

use std::process::Command;
use std::time::{Duration, Instant};

use dvl_gapfill_core::geometry::BeamGeometry;
use dvl_gapfill_ros::params::{NodeConfig, RosEnv};
use dvl_gapfill_sim::{SimConfig, Simulator};
use dvl_gapfill_tools::bag::{read_bag, McapBagWriter};
use dvl_gapfill_tools::monitor::state_speed_sigma;
use dvl_gapfill_tools::replay::{pings_bag, replay, ReplayOptions};

struct Tmux {
    socket: String,
    session: String,
}

impl Tmux {
    fn start(name: &str, cmd: &str) -> Tmux {
        let ok = Command::new("tmux").arg("-V").output().map(|o| o.status.success()).unwrap_or(false);
        assert!(ok, "tmux is required for the monitor tests: install it (`apt-get install -y tmux`)");
        let t = Tmux { socket: format!("dvlgf_{}_{name}", std::process::id()), session: name.to_string() };
        let st = Command::new("tmux")
            .args(["-L", &t.socket, "-f", "/dev/null", "new-session", "-d", "-x", "130", "-y", "42", "-s", &t.session, cmd])
            .status()
            .unwrap();
        assert!(st.success(), "tmux new-session failed");
        t
    }

    fn capture(&self) -> String {
        let o = Command::new("tmux").args(["-L", &self.socket, "capture-pane", "-p", "-t", &self.session]).output().unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    }

    /// Polls the screen until `pred` holds (or panics after `secs` with the last screen).
    fn wait_for(&self, secs: u64, what: &str, pred: impl Fn(&str) -> bool) -> String {
        let t0 = Instant::now();
        loop {
            let s = self.capture();
            if pred(&s) {
                return s;
            }
            assert!(t0.elapsed() < Duration::from_secs(secs), "screen never showed {what}:\n{s}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn alive(&self) -> bool {
        Command::new("tmux")
            .args(["-L", &self.socket, "has-session", "-t", &self.session])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    }

    fn quit_and_wait(&self) {
        Command::new("tmux").args(["-L", &self.socket, "send-keys", "-t", &self.session, "q"]).status().unwrap();
        let t0 = Instant::now();
        while self.alive() {
            assert!(t0.elapsed() < Duration::from_secs(10), "monitor did not exit on q:\n{}", self.capture());
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux").args(["-L", &self.socket, "kill-server"]).output();
    }
}

#[test]
fn monitor_plays_an_output_bag_and_shows_its_last_numbers() {
    let sim = SimConfig {
        seed: 4,
        rate_hz: 5.0,
        single_dropout_prob: 0.05,
        outage_rate_per_s: 0.05,
        outage_s: [1.0, 3.0],
        beam_noise_mps: 0.005,
        ..SimConfig::default()
    };
    let mut pings = Simulator::new(sim, BeamGeometry::new(Default::default()).unwrap()).take_pings(200);
    // end on a known state: beams 1 and 2 lost on the last 3 pings
    for p in pings.iter_mut().rev().take(3) {
        p.pattern = dvl_gapfill_core::pattern::Pattern::parse("m12").unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    // no bank on either side: the in-process replay and the binary's would find different ones
    let mut cfg = NodeConfig::defaults(&RosEnv::default()).unwrap();
    cfg.model_dir = None;
    let no_bank = dir.path().join("no_bank.yaml");
    std::fs::write(&no_bank, "dvl_gapfill:\n  ros__parameters:\n    model_dir: \"\"\n").unwrap();
    let bag = pings_bag(&pings, "/dvl/beams").unwrap();
    let mut w = McapBagWriter::create(&out).unwrap();
    let r = replay(&bag, Some(&mut w), &ReplayOptions::new(cfg)).unwrap();
    w.finish().unwrap();
    assert!(read_bag(&out).unwrap().topic_index("/dvl/twist").is_some());
    assert!(read_bag(&out).unwrap().topic_index("/dvl/beams_completed").is_some());
    let last_status = &r.records.last().unwrap().outputs.status;
    let beam_sigma = dvl_gapfill_tools::monitor::beam_sigma_text(last_status);
    assert!(!beam_sigma.contains('-'), "m12 with a velocity gives every beam a sigma: {beam_sigma}");
    let last = r.records.iter().rev().find_map(|x| x.outputs.twist.clone()).unwrap();
    let (speed, sigma) = state_speed_sigma(&last);
    let l = &last.twist.twist.linear;

    let bin = env!("CARGO_BIN_EXE_dvl_gapfill");
    let t = Tmux::start("bag", &format!("{bin} monitor --bag {} --speed 20", out.display()));
    let screen = t.wait_for(30, "[end of bag]", |s| s.contains("[end of bag]"));
    for want in [
        format!("speed {speed:.3} m/s"),
        format!("± {sigma:.4} m/s"),
        format!("x {:>8.3}  y {:>8.3}  z {:>8.3}", l.x, l.y, l.z),
        "pattern m12".to_string(),
        "beam 1: FILLED".to_string(),
        "beam 3: measured".to_string(),
        beam_sigma,
        "statuses 200".to_string(),
        "input rate 5.00 Hz".to_string(),
        "DVL gap fill".to_string(),
        "speed, last 60 s".to_string(),
        // the live self-score of the current pattern (from /diagnostics)
        "self-score m12:".to_string(),
        // and from the status message: the method chosen for it, its covariance factor
        "self-scoring: using ".to_string(),
        " cov x".to_string(),
    ] {
        assert!(screen.contains(&want), "screen lacks `{want}`:\n{screen}");
    }
    t.quit_and_wait();
    drop(t);

    // an input bag (DVL topic only) is replayed through the engine first: same screen
    let input = dir.path().join("input.mcap");
    dvl_gapfill_tools::bag::write_mcap(&bag, &input).unwrap();
    let t = Tmux::start("inbag", &format!("{bin} monitor --bag {} --speed 20 --config {}", input.display(), no_bank.display()));
    let screen = t.wait_for(30, "[end of bag]", |s| s.contains("[end of bag]"));
    for want in [format!("speed {speed:.3} m/s"), "pattern m12".to_string(), "statuses 200".to_string(), "DVL gap fill".to_string()] {
        assert!(screen.contains(&want), "input bag: screen lacks `{want}`:\n{screen}");
    }
    t.quit_and_wait();
}

#[test]
fn monitor_live_against_demo_in_a_private_network_namespace() {
    let bin = env!("CARGO_BIN_EXE_dvl_gapfill");
    let root = Command::new("id").arg("-u").output().map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0").unwrap_or(false);
    let flags = if root { "-n" } else { "-rn" };
    let domain = crate::common::unique_domain();
    let cmd = format!(
        "unshare {flags} sh -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo 2>/dev/null; {bin} demo --duration 60 --rate-hz 5 --quiet --domain {domain} >/dev/null 2>&1 & ROS_LOCALHOST_ONLY=1 exec {bin} monitor --domain {domain}'"
    );
    let t = Tmux::start("live", &cmd);
    // the demo publishes at 5 Hz; the rate shows once a diagnostics period has passed
    // (on a loaded machine the first diagnostics may still say 0.00 Hz), so wait for it too
    let rate_5hz = |s: &str| s.contains("input rate 4.") || s.contains("input rate 5.");
    let screen = t.wait_for(60, "live twists, diagnostics and a 5 Hz input rate", |s| {
        s.contains("speed ") && s.contains(" m/s  ± ") && s.contains("DVL gap fill") && rate_5hz(s)
    });
    assert!(screen.contains(&format!("live, domain {domain} (loopback only)")), "{screen}");
    assert!(screen.contains("beam 1: "), "{screen}");
    t.quit_and_wait();
}
