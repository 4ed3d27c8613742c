//! No command writes over one of its inputs, and no two outputs of one command name the same
//! file: [`InputFiles`] lists what a command reads, [`check_outputs`] refuses an output that
//! is one of them or another output, before any work is done. "The same file" is the same
//! device and inode on unix (so also through a symlink or a hard link), else the same
//! canonical path; an output that does not exist yet is compared by its canonical directory
//! and name.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The files a command reads, each with what it is (e.g. `--trial`, `the model's URDF`).
#[derive(Debug, Default, Clone)]
pub struct InputFiles {
    files: Vec<(String, PathBuf)>,
}

impl InputFiles {
    /// No inputs.
    pub fn new() -> Self {
        InputFiles::default()
    }

    /// Adds the input `path`, described as `what`.
    pub fn add(&mut self, what: impl Into<String>, path: &Path) -> &mut Self {
        self.files.push((what.into(), path.to_path_buf()));
        self
    }

    /// Adds the model directory's files: `model.toml`, the URDF or `.osim` it names, and its
    /// `filter.toml` when there is one.
    pub fn add_model(&mut self, model: &dynamocap_codegen::LoadedModel) -> &mut Self {
        self.add("the model's model.toml", &model.dir.join("model.toml"));
        let file = match model.format {
            dynamocap_codegen::model::ModelFormat::Urdf => "the model's URDF",
            dynamocap_codegen::model::ModelFormat::Osim => "the model's .osim",
        };
        self.add(file, &model.urdf_path);
        let cfg = model.dir.join(crate::inputs::MODEL_DIR_CONFIG);
        if cfg.exists() {
            self.add("the model directory's filter.toml", &cfg);
        }
        self
    }

    /// The inputs, with what each is.
    pub fn files(&self) -> &[(String, PathBuf)] {
        &self.files
    }

    /// The input that `path` is the same file as, if any.
    pub fn find(&self, path: &Path) -> Option<&(String, PathBuf)> {
        self.files.iter().find(|(_, p)| same_file(p, path))
    }
}

/// Refuses an output (each named by its flag, e.g. `--out`) that is the same file as one of
/// `inputs` or as another output: bad input naming both.
pub fn check_outputs(inputs: &InputFiles, outputs: &[(&str, &Path)]) -> Result {
    for (i, (flag, out)) in outputs.iter().enumerate() {
        if let Some((what, p)) = inputs.find(out) {
            return Err(Error::bad(format!(
                "{flag} {} is the same file as {what} {}: a command never writes over one of its \
                 inputs; choose another output path",
                out.display(),
                p.display()
            )));
        }
        if let Some((flag2, out2)) = outputs[..i].iter().find(|(_, o)| same_file(o, out)) {
            return Err(Error::bad(format!(
                "{flag} {} and {flag2} {} name the same file; give each output its own path",
                out.display(),
                out2.display()
            )));
        }
    }
    Ok(())
}

/// Whether `a` and `b` are the same file (see the module documentation).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (identity(a), identity(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// What identifies a file: device and inode of an existing file (unix), else its canonical
/// path (or, when it does not exist, its canonical directory and name).
#[derive(Debug, PartialEq, Eq)]
enum Identity {
    #[cfg(unix)]
    Inode(u64, u64),
    Path(PathBuf),
}

fn identity(p: &Path) -> Option<Identity> {
    if let Ok(m) = std::fs::metadata(p) {
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            return Some(Identity::Inode(m.dev(), m.ino()));
        }
        #[cfg(not(unix))]
        {
            let _ = m;
            return p.canonicalize().ok().map(Identity::Path);
        }
    }
    let name = p.file_name()?;
    let dir = parent_dir(p);
    let dir = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    Some(Identity::Path(dir.join(name)))
}

/// The directory a path puts its file in (`.` for a bare file name).
pub fn parent_dir(p: &Path) -> &Path {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A small trial `x.csv` written in `dir` and the inputs holding it as `what` (for the
/// tests of the output checks).
#[cfg(test)]
pub(crate) fn trial_input(dir: &Path, what: &str) -> (PathBuf, InputFiles) {
    let trial = dir.join("x.csv");
    std::fs::write(&trial, "t\n0\n").unwrap();
    let mut inputs = InputFiles::new();
    inputs.add(what, &trial);
    (trial, inputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_file_by_path_symlink_and_hard_link() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.csv");
        std::fs::write(&a, "t\n0\n").unwrap();
        assert!(same_file(&a, &d.path().join("./a.csv")));
        #[cfg(unix)]
        {
            let l = d.path().join("link.csv");
            std::os::unix::fs::symlink(&a, &l).unwrap();
            assert!(same_file(&a, &l));
            let h = d.path().join("hard.csv");
            std::fs::hard_link(&a, &h).unwrap();
            assert!(same_file(&a, &h));
        }
        let n1 = d.path().join("new.csv");
        assert!(same_file(&n1, &d.path().join(".").join("new.csv")));
        assert!(!same_file(&n1, &a));
    }

    #[test]
    fn outputs_that_are_inputs_or_each_other_are_refused_naming_both() {
        let d = tempfile::tempdir().unwrap();
        let (trial, inputs) = trial_input(d.path(), "--trial");
        let e = check_outputs(&inputs, &[("--out", &trial)]).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let m = e.message();
        assert!(
            m.contains("--out") && m.contains("--trial") && m.contains("x.csv"),
            "{m}"
        );
        let a = d.path().join("a.mot");
        let b = d.path().join("./a.mot");
        let e = check_outputs(&inputs, &[("--out", &a), ("--mot", &b)]).unwrap_err();
        assert!(e.message().contains("--out") && e.message().contains("--mot"));
        check_outputs(
            &inputs,
            &[("--out", &a), ("--mot", &d.path().join("b.mot"))],
        )
        .unwrap();
    }
}
