//! Loading and validating a model directory: `model.toml` + the URDF (`urdf = ..`) or the
//! OpenSim model (`osim = ..`) it names.
//!
//! The result, [`LoadedModel`], is a fixed-base tree of moving joints in tool order
//! (depth-first from the root, children in URDF joint order, or JointSet order for an
//! `.osim`) with fixed and `[locked]` joints merged into their moving parent, and every
//! sensor re-expressed on the body that carries it.
//!
//! The steps, each in its own module: `tree` (names, root, `[locked]`, the walk and the
//! inertia lumping, with `inertia`), `osim` (the same tree from an `.osim`), `sensors`
//! (placing the IMUs and markers),
//! `magnitude` (every number within what the f32 estimator carries) and `degenerate` (the
//! regularity of the mass matrix); `error` holds [`LoadError`].

mod degenerate;
mod error;
mod inertia;
mod magnitude;
mod model_toml;
mod osim;
mod sensors;
mod tree;

pub use crate::model::{JointInfo, LoadedModel, ModelFormat, SensorInfo};
pub use error::{LoadError, LoadErrorKind};
pub use inertia::symmetric_eigenvalues;
pub use magnitude::{MAX_GRAVITY, MAX_INERTIA, MAX_LENGTH, MAX_MASS};

use crate::files::{read_text_capped, MODEL_TOML_LIMIT, OSIM_LIMIT, URDF_LIMIT};
use error::{err, vec3, warn};
use model_toml::ModelToml;
use std::path::Path;

/// Options of [`load_model_dir`].
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadOptions {
    /// Turn warnings (suspicious inertia) into errors.
    pub strict: bool,
}

/// Loads `DIR/model.toml` and the URDF or `.osim` it names, validates and merges them. Each
/// must be a regular file (or a pipe) of at most [`MODEL_TOML_LIMIT`] / [`URDF_LIMIT`] /
/// [`OSIM_LIMIT`] bytes.
pub fn load_model_dir(dir: &Path, opts: LoadOptions) -> Result<LoadedModel, LoadError> {
    let toml_path = dir.join("model.toml");
    let text = read_text_capped(&toml_path, MODEL_TOML_LIMIT, "model.toml")
        .map_err(|e| err(&toml_path, LoadErrorKind::Io(e)))?;
    let (mt, format, file) = parse_toml(&toml_path, &text)?;
    let path = dir.join(file);
    let (limit, what) = match format {
        ModelFormat::Urdf => (URDF_LIMIT, "URDF"),
        ModelFormat::Osim => (OSIM_LIMIT, "OpenSim model"),
    };
    let model_text =
        read_text_capped(&path, limit, what).map_err(|e| err(&path, LoadErrorKind::Io(e)))?;
    load_from_strings(dir, &toml_path, mt, format, &path, &model_text, opts)
}

/// Loads a model from in-memory strings (for tests and tools): `toml_text` with the file
/// its `urdf` or `osim` key names not read, `model_text` that file's text (a URDF or an
/// `.osim`, as the key says). `dir` is used in messages only.
pub fn load_from_text(
    dir: &Path,
    toml_text: &str,
    model_text: &str,
    opts: LoadOptions,
) -> Result<LoadedModel, LoadError> {
    let toml_path = dir.join("model.toml");
    let (mt, format, file) = parse_toml(&toml_path, toml_text)?;
    let path = dir.join(file);
    load_from_strings(dir, &toml_path, mt, format, &path, model_text, opts)
}

/// `model.toml`'s tables from its text (read from `toml_path`), the format of the model
/// file it names and that file's name.
fn parse_toml(toml_path: &Path, text: &str) -> Result<(ModelToml, ModelFormat, String), LoadError> {
    let mt: ModelToml =
        toml::from_str(text).map_err(|e| err(toml_path, LoadErrorKind::Toml(e.to_string())))?;
    let (format, file) = match (&mt.urdf, &mt.osim) {
        (Some(u), None) => (ModelFormat::Urdf, u.clone()),
        (None, Some(o)) => (ModelFormat::Osim, o.clone()),
        (u, _) => {
            let d = if u.is_some() {
                "give urdf or osim, not both"
            } else {
                "missing the model file: `urdf = \"model.urdf\"` or `osim = \"model.osim\"`"
            };
            return Err(err(toml_path, LoadErrorKind::Toml(d.into())));
        }
    };
    Ok((mt, format, file))
}

/// The tree, name, gravity (model.toml's, else the file's) and ignored parts of the
/// model file `text` (read from `path`), with the warnings so far.
struct Read {
    tree: tree::Tree,
    name: String,
    gravity: [f64; 3],
    ignored: Vec<String>,
    warnings: Vec<String>,
}

/// Reads the URDF or `.osim` text into the tree, and settles gravity.
fn read_model_file(
    toml_path: &Path,
    mt: &ModelToml,
    format: ModelFormat,
    path: &Path,
    text: &str,
    strict: bool,
) -> Result<Read, LoadError> {
    let mut warnings = Vec::new();
    let toml_gravity = mt
        .gravity
        .as_ref()
        .map(|g| vec3(toml_path, "gravity", g))
        .transpose()?;
    let (tree, name, file_gravity, ignored) = match format {
        ModelFormat::Urdf if mt.world.is_some() => {
            let d = "world names an .osim body fixed to ground; a URDF's world is its root link";
            return Err(err(toml_path, LoadErrorKind::Toml(d.into())));
        }
        ModelFormat::Urdf => {
            let robot = urdf_rs::read_from_string(text)
                .map_err(|e| err(path, LoadErrorKind::Urdf(e.to_string())))?;
            let tree = tree::walk_tree(&robot, mt, toml_path, path, strict, &mut warnings)?;
            (tree, robot.name, None, Vec::new())
        }
        ModelFormat::Osim => {
            let o = osim::read_osim(text, path, mt, toml_path, strict, &mut warnings)?;
            (o.tree, o.name, Some(o.gravity), o.ignored)
        }
    };
    let gravity = match (toml_gravity, file_gravity) {
        (Some(g), Some(f)) => {
            let d = (0..3).map(|i| (g[i] - f[i]).abs()).fold(0.0, f64::max);
            if d > 1e-9 * (1.0 + f.iter().map(|x| x.abs()).fold(0.0, f64::max)) {
                let w = format!(
                    "model.toml's gravity {g:?} differs from the .osim's <gravity> {f:?}; \
                     using model.toml's"
                );
                warn(strict, toml_path, w, &mut warnings)?;
            }
            g
        }
        (Some(g), None) | (None, Some(g)) => g,
        (None, None) => {
            let w = "model.toml has no gravity; using [0, 0, -9.81]".to_string();
            warn(strict, toml_path, w, &mut warnings)?;
            [0.0, 0.0, -9.81]
        }
    };
    Ok(Read {
        tree,
        name,
        gravity,
        ignored,
        warnings,
    })
}

/// Validates and merges the parsed `model.toml` and the model file's text.
fn load_from_strings(
    dir: &Path,
    toml_path: &Path,
    mt: ModelToml,
    format: ModelFormat,
    urdf_path: &Path,
    text: &str,
    opts: LoadOptions,
) -> Result<LoadedModel, LoadError> {
    let Read {
        tree,
        name,
        gravity,
        ignored,
        warnings,
    } = read_model_file(toml_path, &mt, format, urdf_path, text, opts.strict)?;
    let sensors = sensors::place_sensors(&mt, &tree, toml_path)?;
    let model = LoadedModel {
        name,
        dir: dir.to_path_buf(),
        urdf_path: urdf_path.to_path_buf(),
        format,
        ignored,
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
        coupling: tree.coupling,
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
