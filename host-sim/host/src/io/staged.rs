//! Output files written all or none: each to a temporary file in its destination directory,
//! renamed into place only when every output succeeded, so a failure leaves no half-written
//! file; a commit of several files that fails part-way puts back the files it had replaced.
//! An output that is one of the command's inputs ([`Staged::guarded`]) or another output of
//! the same commit is refused when it is staged.

use std::path::{Path, PathBuf};

use super::guard::{parent_dir, same_file, InputFiles};
use crate::error::{Error, Result};

/// The directory `dest` goes into (`.` for a bare file name); one that does not exist is
/// bad input `<dest>: the directory <dir> does not exist`.
pub fn existing_parent(dest: &Path) -> Result<&Path> {
    let dir = parent_dir(dest);
    if !dir.is_dir() {
        return Err(Error::bad(format!(
            "{}: the directory {} does not exist",
            dest.display(),
            dir.display()
        )));
    }
    Ok(dir)
}

/// Output files written to temporaries in their destination directories and renamed into
/// place by [`Staged::commit`]; dropped without commit, the temporaries are removed.
#[derive(Debug, Default)]
pub struct Staged {
    items: Vec<(PathBuf, PathBuf)>,
    inputs: InputFiles,
}

impl Staged {
    /// No files yet.
    pub fn new() -> Self {
        Staged::default()
    }

    /// No files yet; a destination that is the same file as one of `inputs` is refused.
    pub fn guarded(inputs: &InputFiles) -> Self {
        Staged {
            items: Vec::new(),
            inputs: inputs.clone(),
        }
    }

    /// Refuses `dest` when it is one of the inputs or an output staged already.
    fn check(&self, dest: &Path) -> Result {
        if let Some((what, p)) = self.inputs.find(dest) {
            return Err(Error::bad(format!(
                "{}: is the same file as {what} {}: a command never writes over one of its \
                 inputs; choose another output path",
                dest.display(),
                p.display()
            )));
        }
        if let Some((_, d)) = self.items.iter().find(|(_, d)| same_file(d, dest)) {
            return Err(Error::bad(format!(
                "{}: two outputs name the same file ({} and {}); give each output its own path",
                dest.display(),
                d.display(),
                dest.display()
            )));
        }
        Ok(())
    }

    /// A temporary path next to `dest` with the same extension (writers choose formats by
    /// it); checks that the destination directory exists and that `dest` is neither an
    /// input nor an output staged already.
    pub fn stage(&mut self, dest: &Path) -> Result<PathBuf> {
        let dir = existing_parent(dest)?;
        if dest.is_dir() {
            return Err(Error::bad(format!(
                "{}: is a directory; give a file name",
                dest.display()
            )));
        }
        self.check(dest)?;
        let name = dest
            .file_name()
            .ok_or_else(|| Error::bad(format!("{}: not a file name", dest.display())))?
            .to_string_lossy()
            .to_string();
        let ext = dest
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let tmp = dir.join(format!(
            ".{name}.{}.{}.tmp{ext}",
            std::process::id(),
            self.items.len()
        ));
        self.items.push((tmp.clone(), dest.to_path_buf()));
        Ok(tmp)
    }

    /// Takes over `written`, a file already written on the file system of `dest` (e.g. in a
    /// staging directory beside it), to be renamed to `dest` by [`Staged::commit`] (removed
    /// if dropped); `dest` is checked as by [`Staged::stage`].
    pub fn adopt(&mut self, written: PathBuf, dest: &Path) -> Result {
        if let Err(e) = self.check(dest) {
            let _ = std::fs::remove_file(&written);
            return Err(e);
        }
        self.items.push((written, dest.to_path_buf()));
        Ok(())
    }

    /// Stages `dest` and writes it with `write` (given the temporary path); a failure is bad
    /// input `<dest>: <message>`.
    pub fn write_file(
        &mut self,
        dest: &Path,
        write: impl FnOnce(&Path) -> std::result::Result<(), String>,
    ) -> Result {
        let tmp = self.stage(dest)?;
        write(&tmp).map_err(|e| Error::bad(format!("{}: {e}", dest.display())))
    }

    /// Renames every temporary into place. With several files, a destination that exists
    /// is first moved aside, and a rename that fails puts back every file replaced so far
    /// (and removes the new ones), so the set is replaced whole or not at all.
    pub fn commit(mut self) -> Result {
        let items = std::mem::take(&mut self.items);
        if let [(tmp, dest)] = items.as_slice() {
            // one file: the rename itself is atomic
            return std::fs::rename(tmp, dest).map_err(|e| {
                let _ = std::fs::remove_file(tmp);
                Error::bad(format!("{}: cannot write: {e}", dest.display()))
            });
        }
        let mut done: Vec<(&PathBuf, Option<PathBuf>)> = Vec::new();
        for (i, (tmp, dest)) in items.iter().enumerate() {
            let moved = (|| -> std::io::Result<Option<PathBuf>> {
                let backup = if dest.symlink_metadata().is_ok() {
                    let b = PathBuf::from(format!("{}.bak", tmp.display()));
                    std::fs::rename(dest, &b)?;
                    Some(b)
                } else {
                    None
                };
                if let Err(e) = std::fs::rename(tmp, dest) {
                    if let Some(b) = &backup {
                        let _ = std::fs::rename(b, dest);
                    }
                    return Err(e);
                }
                Ok(backup)
            })();
            match moved {
                Ok(backup) => done.push((dest, backup)),
                Err(e) => {
                    for (dest, backup) in done.iter().rev() {
                        match backup {
                            Some(b) => {
                                let _ = std::fs::rename(b, dest);
                            }
                            None => {
                                let _ = std::fs::remove_file(dest);
                            }
                        }
                    }
                    for (t, _) in &items[i..] {
                        let _ = std::fs::remove_file(t);
                    }
                    return Err(Error::bad(format!(
                        "{}: cannot write: {e} (no output was changed)",
                        dest.display()
                    )));
                }
            }
        }
        for (_, backup) in done {
            if let Some(b) = backup {
                let _ = std::fs::remove_file(b);
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.items {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// A temporary directory in the parent of a destination directory (so on its file system),
/// removed when dropped unless renamed away: a directory of outputs is written here first
/// and then renamed into place (a new directory) or its files committed as one [`Staged`]
/// set (an existing one).
pub struct StagingDir(pub PathBuf);

impl StagingDir {
    /// `.<dest name>.<what>.<pid>.tmp` beside `dest` (`what`: the command, for whoever
    /// finds one left by a killed process); `dest`'s parent must exist (bad input naming
    /// `--out`).
    pub fn beside(dest: &Path, what: &str) -> Result<Self> {
        let name = dest
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| what.into());
        let parent =
            existing_parent(dest).map_err(|e| Error::bad(format!("--out {}", e.message())))?;
        let dir = parent.join(format!(".{name}.{what}.{}.tmp", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| Error::bad(format!("{}: {e}", dir.display())))?;
        Ok(StagingDir(dir))
    }
}

impl Drop for StagingDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::guard::trial_input;
    use crate::testing::file_names;

    #[test]
    fn a_failed_commit_puts_back_every_replaced_file() {
        let d = tempfile::tempdir().unwrap();
        let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
        std::fs::write(&a, "old a").unwrap();
        std::fs::write(&b, "old b").unwrap();
        let mut s = Staged::new();
        for p in [&a, &c, &b] {
            s.write_file(p, |t| std::fs::write(t, "new").map_err(|e| e.to_string()))
                .unwrap();
        }
        // the last temporary vanishes: its rename fails after two renames succeeded
        std::fs::remove_file(&s.items[2].0).unwrap();
        let e = s.commit().unwrap_err();
        assert!(e.message().contains("no output was changed"), "{e}");
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "old b");
        assert!(!c.exists());
        assert_eq!(file_names(d.path()), ["a", "b"]);
    }

    #[test]
    fn a_commit_replaces_the_whole_set_and_leaves_no_temporaries() {
        let d = tempfile::tempdir().unwrap();
        let (a, b) = (d.path().join("a.csv"), d.path().join("b.csv"));
        std::fs::write(&a, "old").unwrap();
        let mut s = Staged::new();
        for p in [&a, &b] {
            s.write_file(p, |t| std::fs::write(t, "new").map_err(|e| e.to_string()))
                .unwrap();
        }
        s.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "new");
        assert_eq!(file_names(d.path()), ["a.csv", "b.csv"]);
    }

    #[test]
    fn inputs_and_repeated_outputs_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let (trial, inputs) = trial_input(d.path(), "the trial");
        let mut s = Staged::guarded(&inputs);
        let e = s.stage(&trial).unwrap_err();
        assert!(e.message().contains("the trial"), "{e}");
        let out = d.path().join("est.csv");
        s.stage(&out).unwrap();
        let e = s.stage(&d.path().join(".").join("est.csv")).unwrap_err();
        assert!(e.message().contains("two outputs"), "{e}");
        assert!(s.stage(d.path()).is_err());
    }
}
