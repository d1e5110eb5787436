//! Where the files shipped with dvl_gapfill (model banks, `config/`, presets) are,
//! relative to the running executable: an installed package's share folder, or the
//! source tree the binary was built in.

use std::path::{Path, PathBuf};

/// The folders that may hold the shipped files, in the order they are tried, for an
/// executable in `dir`: `<prefix>/share/dvl_gapfill` for a binary in `<prefix>/bin`
/// or in `<prefix>/lib/dvl_gapfill` (the ROS 2 layout `colcon build` installs, where
/// `ros2 run dvl_gapfill dvl_gapfill` finds it), the executable's own folder, and the
/// source tree of a binary built there (`target/<profile>/dvl_gapfill`).
pub fn roots_for(dir: &Path) -> [PathBuf; 4] {
    [dir.join("../share/dvl_gapfill"), dir.join("../../share/dvl_gapfill"), dir.to_path_buf(), dir.join("../..")]
}

/// [`roots_for`] the running executable's folder (none when it cannot be found).
pub fn roots() -> Vec<PathBuf> {
    let exe = std::env::current_exe().ok();
    exe.as_deref().and_then(Path::parent).map(|d| roots_for(d).to_vec()).unwrap_or_default()
}

/// The first shipped file `rel` (e.g. `config/presets/water_linked_a50.yaml`) found under [`roots`].
pub fn file(rel: &Path) -> Option<PathBuf> {
    roots().into_iter().map(|r| r.join(rel)).find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_installed_ros_package_layout_is_found_from_lib_and_bin() {
        let prefix = tempfile::tempdir().unwrap();
        let share = prefix.path().join("share/dvl_gapfill/config");
        std::fs::create_dir_all(&share).unwrap();
        std::fs::write(share.join("params.yaml"), "").unwrap();
        for exe_dir in [prefix.path().join("lib/dvl_gapfill"), prefix.path().join("bin")] {
            std::fs::create_dir_all(&exe_dir).unwrap();
            let found = roots_for(&exe_dir).into_iter().map(|r| r.join("config/params.yaml")).find(|p| p.is_file());
            let found = found.and_then(|p| p.canonicalize().ok());
            assert_eq!(found, share.join("params.yaml").canonicalize().ok(), "{}", exe_dir.display());
        }
    }
}
