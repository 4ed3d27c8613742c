//! `dynamocap model human-arm`'s workflow: the model directory of a seated person's trunk
//! and arm ([`crate::human`]), loaded back through the project's loader before it is
//! written, and written all or nothing.

use std::path::Path;

use crate::error::{Error, Result};
use crate::human::{human_arm_files, ModelFiles, Person};
use crate::io::staged::{Staged, StagingDir};
use dynamocap_codegen::{load_from_text, LoadOptions, LoadedModel};

/// The files the generator writes into its directory.
pub const FILES: [&str; 3] = ["model.toml", "model.urdf", "filter.toml"];

/// The filter configuration written as the model directory's filter.toml: what `run` takes
/// without --config (its comments say where each value came from).
pub const FILTER_TOML: &str = include_str!("../../../configs/human_arm.toml");

/// What `model human-arm` is asked to do.
pub struct HumanArmRequest<'a> {
    /// The person.
    pub person: Person,
    /// The model directory to write (created if needed).
    pub out: &'a Path,
    /// Replace model.toml, model.urdf and filter.toml in an existing directory that holds
    /// files.
    pub force: bool,
}

/// A model written.
pub struct HumanArm {
    /// Its text.
    pub files: ModelFiles,
    /// The model as the project's loader reads it.
    pub model: LoadedModel,
}

/// Generates the model of `req.person` (refused outside the adult ranges, see
/// [`Person::check`]), checks that it loads (strictly: no warning), and writes `req.out`:
/// a new directory appears whole (written beside it and renamed); in an existing empty one
/// the files are renamed in as one set; an existing directory holding any file is refused
/// unless `req.force`, and then only the three [`FILES`] are replaced, as one set.
pub fn write_human_arm(req: &HumanArmRequest) -> Result<HumanArm> {
    let files = human_arm_files(&req.person)?;
    let model = load_from_text(
        req.out,
        &files.model_toml,
        &files.urdf,
        LoadOptions { strict: true },
    )
    .map_err(|e| Error::internal(format!("the generated model does not load: {e}")))?;
    let out = req.out;
    let existing = existing_entries(out)?;
    if !existing.is_empty() && !req.force {
        return Err(Error::bad(format!(
            "--out {} already holds {}; use --force to replace its model.toml, model.urdf and filter.toml, \
             or choose a new directory",
            out.display(),
            existing.join(", ")
        )));
    }
    let staging = StagingDir::beside(out, "human-arm")?;
    let texts = [files.model_toml.as_str(), files.urdf.as_str(), FILTER_TOML];
    for (name, text) in FILES.iter().zip(texts) {
        let p = staging.0.join(name);
        std::fs::write(&p, text).map_err(|e| Error::bad(format!("{}: {e}", p.display())))?;
    }
    if out.exists() {
        let mut staged = Staged::new();
        for name in FILES {
            staged.adopt(staging.0.join(name), &out.join(name))?;
        }
        staged.commit()?;
    } else {
        std::fs::rename(&staging.0, out)
            .map_err(|e| Error::bad(format!("--out {}: cannot create: {e}", out.display())))?;
    }
    Ok(HumanArm { files, model })
}

/// The names in `out` (sorted; none when it does not exist); a file that is not a
/// directory is refused.
fn existing_entries(out: &Path) -> Result<Vec<String>> {
    if !out.exists() {
        return Ok(Vec::new());
    }
    if !out.is_dir() {
        return Err(Error::bad(format!(
            "--out {}: exists and is not a directory",
            out.display()
        )));
    }
    let rd =
        std::fs::read_dir(out).map_err(|e| Error::bad(format!("--out {}: {e}", out.display())))?;
    let mut names: Vec<String> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    Ok(names)
}
