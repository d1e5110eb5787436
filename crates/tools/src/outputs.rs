//! Outputs that never touch an input: `replay`, `train` and the rest refuse an
//! output path that is an input or lies inside one (a recording's rosbag2
//! folder counts as the input when one of its files is given), and write files
//! through a temporary sibling renamed into place, so an interrupted run leaves
//! no half-written file under the final name.

use std::path::{Path, PathBuf};

/// An output path that would change an input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputError {
    /// The output is the input itself.
    #[error("output {output} is the input {input}: choose another path (an input recording is never rewritten)")]
    IsInput {
        /// The output as given.
        output: PathBuf,
        /// The input it equals.
        input: PathBuf,
    },
    /// The output lies inside an input folder (a rosbag2 directory or a bag's folder).
    #[error("output {output} lies inside the input {input}: write it outside that folder (an input recording is never changed)")]
    InsideInput {
        /// The output as given.
        output: PathBuf,
        /// The input folder it lies in.
        input: PathBuf,
    },
}

/// `path` made absolute and free of `.`/`..` and links as far as it exists:
/// the existing part canonicalized, the rest appended.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    while let Some(parent) = existing.parent() {
        if let Some(name) = existing.file_name() {
            rest.push(name.to_owned());
        }
        existing = parent;
        if let Ok(base) = existing.canonicalize() {
            return rest.iter().rev().fold(base, |acc, n| acc.join(n));
        }
    }
    absolute
}

/// What an input covers: a folder as itself; a file in a rosbag2 folder
/// (one with `metadata.yaml`) as that folder; any other file as itself.
fn input_scope(input: &Path) -> PathBuf {
    let p = resolved(input);
    match p.parent() {
        Some(dir) if p.is_file() && dir.join("metadata.yaml").is_file() => dir.to_path_buf(),
        _ => p,
    }
}

/// Refuses `output` when it is one of `inputs` or lies inside one (see the module docs).
pub fn check_apart(output: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    let out = resolved(output);
    for input in inputs {
        let exact = resolved(input);
        let scope = input_scope(input);
        if out == exact || out == scope {
            return Err(OutputError::IsInput { output: output.to_path_buf(), input: input.to_path_buf() });
        }
        if scope.is_dir() && out.starts_with(&scope) {
            return Err(OutputError::InsideInput { output: output.to_path_buf(), input: scope });
        }
    }
    Ok(())
}

/// A file written under a temporary sibling name and renamed to its final
/// path by [`StagedFile::commit`]; dropped uncommitted, the temporary is removed.
#[derive(Debug)]
pub struct StagedFile {
    temp: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl StagedFile {
    /// Stages `dest`: write to [`StagedFile::path`], then [`StagedFile::commit`].
    pub fn new(dest: &Path) -> Self {
        let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "output".into());
        let temp = dest.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        StagedFile { temp, dest: dest.to_path_buf(), committed: false }
    }

    /// Where to write meanwhile.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// Renames the written temporary to the final path.
    pub fn commit(mut self) -> std::io::Result<()> {
        std::fs::rename(&self.temp, &self.dest)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for StagedFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_equal_to_or_inside_an_input_is_refused_and_a_sibling_is_not() {
        let d = tempfile::tempdir().unwrap();
        let bag_dir = d.path().join("rec");
        std::fs::create_dir(&bag_dir).unwrap();
        std::fs::write(bag_dir.join("metadata.yaml"), "rosbag2_bagfile_information: {}\n").unwrap();
        let mcap = bag_dir.join("rec_0.mcap");
        std::fs::write(&mcap, b"x").unwrap();
        let single = d.path().join("single.mcap");
        std::fs::write(&single, b"x").unwrap();
        let is_input = |o: &Path, i: &Path| matches!(check_apart(o, &[i]), Err(OutputError::IsInput { .. }));
        let inside = |o: &Path, i: &Path| matches!(check_apart(o, &[i]), Err(OutputError::InsideInput { .. }));
        assert!(is_input(&single, &single));
        assert!(is_input(&d.path().join("./single.mcap"), &single), "the same file by another spelling");
        assert!(is_input(&mcap, &mcap));
        assert!(is_input(&bag_dir, &mcap), "the bag folder of the given file");
        assert!(inside(&bag_dir.join("out.mcap"), &mcap), "a new file in the input's bag folder");
        assert!(inside(&bag_dir.join("out.mcap"), &bag_dir));
        assert!(inside(&bag_dir.join("new/deeper.mcap"), &bag_dir), "a folder that does not exist yet");
        assert!(check_apart(&d.path().join("out.mcap"), &[&single, &mcap]).is_ok());
        assert!(check_apart(&d.path().join("other/out.mcap"), &[&bag_dir]).is_ok());
        let e = check_apart(&single, &[&single]).unwrap_err().to_string();
        assert!(e.contains("single.mcap") && e.contains("never rewritten"), "{e}");
    }

    #[test]
    fn a_staged_file_appears_only_when_committed() {
        let d = tempfile::tempdir().unwrap();
        let dest = d.path().join("out.json");
        let staged = StagedFile::new(&dest);
        std::fs::write(staged.path(), b"{}").unwrap();
        assert!(!dest.exists());
        staged.commit().unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"{}");
        let dropped = StagedFile::new(&d.path().join("never.json"));
        std::fs::write(dropped.path(), b"half").unwrap();
        let temp = dropped.path().to_path_buf();
        drop(dropped);
        assert!(!temp.exists() && !d.path().join("never.json").exists(), "an uncommitted file leaves nothing");
    }
}
