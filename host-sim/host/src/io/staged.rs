//! Output files written atomically: each to a temporary file in its destination directory,
//! renamed into place only when every output succeeded, so a failure leaves no half-written
//! file.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Output files written to temporaries in their destination directories and renamed into
/// place by [`Staged::commit`]; dropped without commit, the temporaries are removed.
#[derive(Debug, Default)]
pub struct Staged {
    items: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    /// No files yet.
    pub fn new() -> Self {
        Staged::default()
    }

    /// A temporary path next to `dest` with the same extension (writers choose formats by
    /// it); checks that the destination directory exists.
    pub fn stage(&mut self, dest: &Path) -> Result<PathBuf> {
        let dir = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(Error::bad(format!(
                "{}: the directory {} does not exist",
                dest.display(),
                dir.display()
            )));
        }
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

    /// Renames every temporary into place.
    pub fn commit(mut self) -> Result {
        let items = std::mem::take(&mut self.items);
        for (i, (tmp, dest)) in items.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dest) {
                for (t, _) in &items[i..] {
                    let _ = std::fs::remove_file(t);
                }
                return Err(Error::bad(format!("{}: cannot write: {e}", dest.display())));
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
