//! Loading and validating a model directory: `model.toml` + the URDF it names.
//!
//! The result, [`LoadedModel`], is a fixed-base tree of moving joints in tool order
//! (depth-first from the root, children in URDF joint order) with fixed and `[locked]`
//! joints merged into their moving parent, and every sensor re-expressed on the body
//! that carries it.
//!
//! The steps, each in its own module: `tree` (names, root, `[locked]`, the walk and the
//! inertia lumping, with `inertia`), `sensors` (placing the IMUs and markers),
//! `magnitude` (every number within what the f32 estimator carries) and `degenerate` (the
//! regularity of the mass matrix); `error` holds [`LoadError`].

mod degenerate;
mod error;
mod inertia;
mod magnitude;
mod model_toml;
mod sensors;
mod tree;

pub use crate::model::{JointInfo, LoadedModel, SensorInfo};
pub use error::{LoadError, LoadErrorKind};
pub use inertia::symmetric_eigenvalues;
pub use magnitude::{MAX_GRAVITY, MAX_INERTIA, MAX_LENGTH, MAX_MASS};

use crate::files::{read_text_capped, MODEL_TOML_LIMIT, URDF_LIMIT};
use error::{err, vec3, warn};
use model_toml::ModelToml;
use std::path::Path;

/// Options of [`load_model_dir`].
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadOptions {
    /// Turn warnings (suspicious inertia) into errors.
    pub strict: bool,
}

/// Loads `DIR/model.toml` and the URDF it names, validates and merges them. Each must be a
/// regular file (or a pipe) of at most [`MODEL_TOML_LIMIT`] / [`URDF_LIMIT`] bytes.
pub fn load_model_dir(dir: &Path, opts: LoadOptions) -> Result<LoadedModel, LoadError> {
    let toml_path = dir.join("model.toml");
    let text = read_text_capped(&toml_path, MODEL_TOML_LIMIT, "model.toml")
        .map_err(|e| err(&toml_path, LoadErrorKind::Io(e)))?;
    let mt = parse_toml(&toml_path, &text)?;
    let urdf_path = dir.join(&mt.urdf);
    let urdf_text = read_text_capped(&urdf_path, URDF_LIMIT, "URDF")
        .map_err(|e| err(&urdf_path, LoadErrorKind::Io(e)))?;
    load_from_strings(dir, &toml_path, mt, &urdf_path, &urdf_text, opts)
}

/// Loads a model from in-memory strings (for tests and tools): `toml_text` with its `urdf`
/// key ignored, `urdf_text` the URDF. `dir` is used in messages only.
pub fn load_from_text(
    dir: &Path,
    toml_text: &str,
    urdf_text: &str,
    opts: LoadOptions,
) -> Result<LoadedModel, LoadError> {
    let toml_path = dir.join("model.toml");
    let mt = parse_toml(&toml_path, toml_text)?;
    let urdf_path = dir.join(&mt.urdf);
    load_from_strings(dir, &toml_path, mt, &urdf_path, urdf_text, opts)
}

/// `model.toml`'s tables from its text (read from `toml_path`).
fn parse_toml(toml_path: &Path, text: &str) -> Result<ModelToml, LoadError> {
    toml::from_str(text).map_err(|e| err(toml_path, LoadErrorKind::Toml(e.to_string())))
}

/// Validates and merges the parsed `model.toml` and the URDF text.
fn load_from_strings(
    dir: &Path,
    toml_path: &Path,
    mt: ModelToml,
    urdf_path: &Path,
    urdf_text: &str,
    opts: LoadOptions,
) -> Result<LoadedModel, LoadError> {
    let robot = urdf_rs::read_from_string(urdf_text)
        .map_err(|e| err(urdf_path, LoadErrorKind::Urdf(e.to_string())))?;
    let mut warnings = Vec::new();
    let tree = tree::walk_tree(
        &robot,
        &mt,
        toml_path,
        urdf_path,
        opts.strict,
        &mut warnings,
    )?;
    let sensors = sensors::place_sensors(&mt, &tree, toml_path)?;
    let gravity = match &mt.gravity {
        Some(g) => vec3(toml_path, "gravity", g)?,
        None => {
            let w = "model.toml has no gravity; using [0, 0, -9.81]".to_string();
            warn(opts.strict, toml_path, w, &mut warnings)?;
            [0.0, 0.0, -9.81]
        }
    };
    let model = LoadedModel {
        name: robot.name.clone(),
        dir: dir.to_path_buf(),
        urdf_path: urdf_path.to_path_buf(),
        root_link: tree.root_link,
        joint_info: tree.joint_info,
        root_merged_links: tree.root_merged,
        locked: tree.locked,
        joints: tree.joints,
        imu_info: sensors.imu_info,
        imus: sensors.imus,
        marker_info: sensors.marker_info,
        markers: sensors.markers,
        gravity,
        warnings,
    };
    magnitude::check_magnitudes(&model, toml_path, urdf_path)?;
    if let Err(e) = degenerate::check_degenerate(&model, urdf_path) {
        // a mass matrix that is not positive definite because of a negative inertia: say so
        let bad_inertia = model
            .warnings
            .iter()
            .find(|w| w.contains("not positive semi-definite"));
        if let (LoadErrorKind::Degenerate { joint }, Some(w)) = (&e.kind, bad_inertia) {
            return Err(err(
                urdf_path,
                LoadErrorKind::BadValue(format!(
                    "the mass matrix is not positive definite at joint \"{joint}\" because of \
                     a non-physical inertia: {w}"
                )),
            ));
        }
        return Err(e);
    }
    Ok(model)
}
