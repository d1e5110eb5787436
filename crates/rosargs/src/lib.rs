//! The `--ros-args` command line, parsed the way rcl parses it.
//!
//! ros2-client does not read the command line, so this module does: everything
//! between `--ros-args` and the next `--` (or the end) is a ROS argument; there
//! may be several such blocks and everything else is left to the program.
//!
//! Supported (rcl names):
//! * `-r/--remap [node:]from:=to` — topic remaps; `__node:=name` (also the old
//!   `__name`) renames the node, `__ns:=/ns` sets its namespace. A `node:`
//!   prefix limits the rule to that node name.
//! * `-p/--param [node:]name:=value` — the value is YAML: `1` is an integer,
//!   `1.0` a double, `true` a bool, `[1, 2]` a list, anything else a string.
//! * `--params-file FILE` — a YAML file whose top keys are node patterns
//!   (`dvl_gapfill`, `/ns/dvl_gapfill`, `/**`, `/ns/*`, `/**/dvl_gapfill`) each
//!   holding `ros__parameters:`; nested maps become dotted names.
//! * `--log-level LEVEL` or `--log-level logger:=LEVEL`.
//! * `-e/--enclave X` — the DDS Security enclave (used when
//!   `ROS_SECURITY_ENABLE=true`, see `RosEnv::security` of the node crate).
//! * accepted and ignored: `--log-config-file X`,
//!   `--log-file-name X`, `--{enable,disable}-{rosout,stdout,external-lib}-logs`.
//!
//! Any other flag inside a `--ros-args` block is an error (as in rcl).
//! Parameters from files and `-p` apply in command-line order (later wins),
//! then [`resolve_params`] checks every value against a declared table of
//! [`ParamSpec`]s: an unknown name, a wrong type or an out-of-range value is an
//! error that names the parameter and where it came from (file and line, or the
//! `-p` argument). Integers are accepted where a double is declared.

mod args;
mod error;
mod names;
mod params_file;
mod resolve;
mod spec;
mod value;

pub use args::{LogLevel, ParamSource, Remap, RosArgs};
pub use error::{Origin, RosArgsError};
pub use names::{expand_name, node_key_matches};
pub use params_file::{params_from_yaml, read_params_file, Assigned};
pub use resolve::{resolve_params, ResolvedParams};
pub use spec::{ParamKind, ParamSpec};
pub use value::ParamValue;

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn table() -> Vec<ParamSpec> {
        let spec =
            |name, kind, default, range| ParamSpec { name, kind, default, unit: "", description: "", range, choices: &[], len: None };
        vec![
            spec("a", ParamKind::Int, ParamValue::Int(0), Some((0.0, 10.0))),
            spec("rate", ParamKind::Double, ParamValue::Double(1.0), Some((0.0, 100.0))),
            spec("flag", ParamKind::Bool, ParamValue::Bool(false), None),
            spec("name", ParamKind::Str, ParamValue::Str("x".into()), None),
            spec("geometry.azimuths_deg", ParamKind::DoubleArray, ParamValue::DoubleArray(vec![0.0; 4]), Some((-360.0, 360.0))),
            ParamSpec { choices: &["one", "two"], ..spec("mode", ParamKind::Str, ParamValue::Str("one".into()), None) },
        ]
    }

    fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn launch_ros_command_line() {
        let dir = tempfile::tempdir().unwrap();
        let f = write(&dir, "launch_params_abc", "/**:\n  ros__parameters:\n    rate: 5\n    name: from_file\n    a: 3\n");
        let argv =
            ["--ros-args", "-r", "__node:=x", "-r", "__ns:=/y", "--params-file", f.to_str().unwrap(), "-p", "a:=1", "-r", "/in:=/out"];
        let ra = RosArgs::parse(argv).unwrap();
        assert_eq!(ra.node_identity("dvl_gapfill", "/"), ("x".to_string(), "/y".to_string()));
        assert_eq!(ra.remap_topic("/in", "x", "/y"), "/out");
        assert_eq!(ra.remap_topic("/other", "x", "/y"), "/other");
        assert_eq!(ra.remap_topic("rel", "x", "/y"), "/y/rel");
        let p = resolve_params(&ra, "/y/x", &table()).unwrap();
        // -p after the file wins
        assert_eq!(p.get("a"), Some(&ParamValue::Int(1)));
        assert!(matches!(p.origin("a"), Origin::Arg(_)));
        // integer in the file coerced to the declared double
        assert_eq!(p.get("rate"), Some(&ParamValue::Double(5.0)));
        assert_eq!(p.get("name"), Some(&ParamValue::Str("from_file".into())));
        assert_eq!(p.get("flag"), Some(&ParamValue::Bool(false)));
        assert!(ra.other.is_empty());
    }

    #[test]
    fn launch_ros_with_use_sim_time_false_is_accepted() {
        let ra = RosArgs::parse(["--ros-args", "-p", "use_sim_time:=False"]).unwrap();
        assert!(resolve_params(&ra, "/dvl_gapfill", &table()).is_ok());
        let ra = RosArgs::parse(["--ros-args", "-p", "use_sim_time:=true"]).unwrap();
        assert!(resolve_params(&ra, "/dvl_gapfill", &table()).is_err());
    }

    #[test]
    fn yaml_typed_values() {
        let ra = RosArgs::parse([
            "--ros-args",
            "-p",
            "a:=1",
            "-p",
            "b:=1.5",
            "-p",
            "c:=true",
            "-p",
            "d:=hello",
            "-p",
            "e:=[1, 2.5]",
            "-p",
            "f:=[a, b]",
            "-p",
            "g:='3'",
            "-p",
            "h:=[1,2]",
        ])
        .unwrap();
        let vals: Vec<ParamValue> =
            ra.params.iter().map(|p| if let ParamSource::Arg { value, .. } = p { value.clone() } else { unreachable!() }).collect();
        assert_eq!(
            vals,
            vec![
                ParamValue::Int(1),
                ParamValue::Double(1.5),
                ParamValue::Bool(true),
                ParamValue::Str("hello".into()),
                ParamValue::DoubleArray(vec![1.0, 2.5]),
                ParamValue::StrArray(vec!["a".into(), "b".into()]),
                ParamValue::Str("3".into()),
                ParamValue::IntArray(vec![1, 2]),
            ]
        );
    }

    #[test]
    fn remap_long_form_node_prefixed_and_multiple_blocks() {
        let argv = [
            "prog_arg",
            "--ros-args",
            "--remap",
            "dvl_gapfill:in:=/dvl/in",
            "-r",
            "other:__node:=nope",
            "--",
            "middle",
            "--ros-args",
            "--log-level",
            "debug",
            "--log-level",
            "rcl:=WARN",
            "-r",
            "__name:=renamed",
        ];
        let ra = RosArgs::parse(argv).unwrap();
        assert_eq!(ra.other, vec!["prog_arg", "middle"]);
        assert_eq!(ra.node_identity("dvl_gapfill", "/"), ("renamed".into(), "/".into()));
        // the node-prefixed remap applies to node name `dvl_gapfill` only
        assert_eq!(ra.remap_topic("in", "dvl_gapfill", "/"), "/dvl/in");
        assert_eq!(ra.remap_topic("in", "renamed", "/"), "/in");
        assert_eq!(ra.default_log_level(), Some("debug"));
        assert_eq!(ra.log_levels[1], LogLevel { logger: Some("rcl".into()), level: "warn".into() });
    }

    #[test]
    fn node_prefixed_rename_applies_to_its_node_only() {
        let ra = RosArgs::parse(["--ros-args", "-r", "other:__node:=nope", "-r", "dvl_gapfill:__ns:=/a/b"]).unwrap();
        assert_eq!(ra.node_identity("dvl_gapfill", "/"), ("dvl_gapfill".into(), "/a/b".into()));
    }

    #[test]
    fn private_names_expand_with_the_node_name() {
        let ra = RosArgs::parse(["--ros-args", "-r", "~/status:=/s"]).unwrap();
        assert_eq!(ra.remap_topic("~/status", "n", "/ns"), "/s");
        assert_eq!(expand_name("~/x", "n", "/"), "/n/x");
        assert_eq!(expand_name("x", "n", "/"), "/x");
    }

    #[test]
    fn unknown_flags_and_bad_rules_are_errors() {
        assert_eq!(RosArgs::parse(["--ros-args", "--bogus"]), Err(RosArgsError::UnknownFlag("--bogus".into())));
        assert!(matches!(RosArgs::parse(["--ros-args", "-r", "nocolon"]), Err(RosArgsError::BadRemap(_))));
        assert!(matches!(RosArgs::parse(["--ros-args", "-p", "x=1"]), Err(RosArgsError::BadParamRule(_))));
        assert!(matches!(RosArgs::parse(["--ros-args", "-p"]), Err(RosArgsError::MissingValue(_))));
        assert!(matches!(RosArgs::parse(["--ros-args", "--log-level", "loud"]), Err(RosArgsError::BadLogLevel(_))));
        assert!(matches!(RosArgs::parse(["--ros-args", "-r", "__node:=9bad"]), Err(RosArgsError::BadName { .. })));
        assert!(matches!(RosArgs::parse(["--ros-args", "-r", "__ns:=/a//b"]), Err(RosArgsError::BadName { .. })));
        // flags outside a block are the program's, not errors
        assert!(RosArgs::parse(["--bogus"]).is_ok());
        // accepted-and-ignored rcl flags
        assert!(RosArgs::parse(["--ros-args", "--disable-rosout-logs", "-e", "/enc", "--log-config-file", "x"]).is_ok());
    }

    #[test]
    fn unknown_key_in_file_names_key_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let f = write(&dir, "p.yaml", "dvl_gapfill:\n  ros__parameters:\n    a: 2\n    # comment\n    rtae: 3.0\n");
        let ra = RosArgs::parse(["--ros-args", "--params-file", f.to_str().unwrap()]).unwrap();
        let e = resolve_params(&ra, "/dvl_gapfill", &table()).unwrap_err();
        match &e {
            RosArgsError::UnknownParam { key, origin: Origin::File { file, line }, hint } => {
                assert_eq!(key, "rtae");
                assert_eq!(file, &f);
                assert_eq!(*line, Some(5));
                assert!(hint.contains("rate"), "{hint}");
            }
            other => panic!("{other:?}"),
        }
        let msg = e.to_string();
        assert!(msg.contains("rtae") && msg.contains("p.yaml") && msg.contains("line 5"), "{msg}");
    }

    #[test]
    fn bad_type_and_range_and_choice_are_errors_naming_the_key() {
        for (rule, key) in [
            ("a:=11", "a"),
            ("a:=1.5", "a"),
            ("flag:=1", "flag"),
            ("mode:=three", "mode"),
            ("geometry.azimuths_deg:=[1, 400]", "geometry.azimuths_deg"),
            ("rate:=abc", "rate"),
        ] {
            let ra = RosArgs::parse(["--ros-args", "-p", rule]).unwrap();
            let e = resolve_params(&ra, "/dvl_gapfill", &table()).unwrap_err();
            assert!(matches!(&e, RosArgsError::BadValue { key: k, .. } if k == key), "{rule}: {e}");
            assert!(e.to_string().contains(rule), "{e}");
        }
        let ra = RosArgs::parse(["--ros-args", "-p", "nope:=1"]).unwrap();
        assert!(matches!(resolve_params(&ra, "/n", &table()), Err(RosArgsError::UnknownParam { .. })));
    }

    #[test]
    fn node_keys_and_nesting_in_params_files() {
        let dir = tempfile::tempdir().unwrap();
        let text = "/**:\n  ros__parameters:\n    a: 1\n/y/x:\n  ros__parameters:\n    a: 2\n    geometry:\n      azimuths_deg: [45, 135, 225, 315]\nsomeone_else:\n  ros__parameters:\n    a: 9\n    unknown_here: 1\n/y/*:\n  ros__parameters:\n    flag: true\n";
        let f = write(&dir, "p.yaml", text);
        let ra = RosArgs::parse(["--ros-args", "--params-file", f.to_str().unwrap()]).unwrap();
        let p = resolve_params(&ra, "/y/x", &table()).unwrap();
        assert_eq!(p.get("a"), Some(&ParamValue::Int(2)));
        assert_eq!(p.get("flag"), Some(&ParamValue::Bool(true)));
        assert_eq!(p.get("geometry.azimuths_deg"), Some(&ParamValue::DoubleArray(vec![45.0, 135.0, 225.0, 315.0])));
        assert_eq!(p.origin("geometry.azimuths_deg"), Origin::File { file: f.clone(), line: Some(8) });
        assert!(node_key_matches("dvl_gapfill", "/dvl_gapfill"));
        assert!(!node_key_matches("dvl_gapfill", "/ns/dvl_gapfill"));
        assert!(node_key_matches("/**/dvl_gapfill", "/ns/a/dvl_gapfill"));
        assert!(node_key_matches("/**", "/dvl_gapfill"));
        assert!(!node_key_matches("/ns/*", "/ns/a/b"));
    }

    #[test]
    fn malformed_params_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        for text in ["just a string", "n:\n  params:\n    a: 1\n", "n:\n  ros__parameters:\n    a: [1, [2]]\n", "n: [1\n"] {
            let f = write(&dir, "bad.yaml", text);
            let ra = RosArgs::parse(["--ros-args", "--params-file", f.to_str().unwrap()]).unwrap();
            let e = resolve_params(&ra, "/n", &table()).unwrap_err();
            assert!(matches!(e, RosArgsError::FileFormat { .. }), "{text}: {e}");
            assert!(e.to_string().contains("bad.yaml"));
        }
        let ra = RosArgs::parse(["--ros-args", "--params-file", "/nonexistent/p.yaml"]).unwrap();
        assert!(matches!(resolve_params(&ra, "/n", &table()), Err(RosArgsError::FileRead { .. })));
    }
}
