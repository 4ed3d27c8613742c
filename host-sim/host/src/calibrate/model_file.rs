//! The calibrated model directory: model.toml with the corrected IMU rotations (and the
//! estimated gravity), next to a copy of the URDF.

use super::result::Calibration;
use crate::pipeline::RunError;
use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::Mat3;
use std::path::Path;

/// Writes `out_dir/model.toml` (and a copy of the URDF) with the calibrated rotations.
pub fn write_calibrated_model(
    model: &LoadedModel,
    cal: &Calibration,
    out_dir: &Path,
) -> Result<(), RunError> {
    let src = model.dir.join("model.toml");
    let text =
        std::fs::read_to_string(&src).map_err(|e| RunError(format!("{}: {e}", src.display())))?;
    let mut doc: toml::Value =
        toml::from_str(&text).map_err(|e| RunError(format!("{}: {e}", src.display())))?;
    std::fs::create_dir_all(out_dir)
        .map_err(|e| RunError(format!("{}: {e}", out_dir.display())))?;
    let urdf_name = model
        .urdf_path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "model.urdf".into());
    let urdf_out = out_dir.join(&urdf_name);
    if urdf_out != model.urdf_path {
        std::fs::copy(&model.urdf_path, &urdf_out)
            .map_err(|e| RunError(format!("{}: {e}", urdf_out.display())))?;
    }
    let table = doc
        .as_table_mut()
        .ok_or_else(|| RunError("model.toml is not a table".into()))?;
    // the key that names the model file: `urdf`, or `osim` for an OpenSim model
    table.insert(model.format.key().into(), toml::Value::String(urdf_name));
    if let Some(g) = cal.accepted_gravity() {
        table.insert(
            "gravity".into(),
            toml::Value::Array(g.gravity.iter().map(|v| toml::Value::Float(*v)).collect()),
        );
    }
    if let Some(toml::Value::Array(imus)) = table.get_mut("imu") {
        for entry in imus.iter_mut() {
            let Some(t) = entry.as_table_mut() else {
                continue;
            };
            let Some(name) = t
                .get("name")
                .and_then(|v| v.as_str())
                .map(|s| s.to_string())
            else {
                continue;
            };
            let Some(c) = cal.imus.iter().find(|c| c.name == name) else {
                continue;
            };
            let r = rotation_of_entry(t);
            set_rotation(t, &r.mul_mat(&c.correction));
            let k = cal.imus.iter().position(|c| c.name == name);
            match k.and_then(|k| cal.rotation_std(k)) {
                Some(sd) => {
                    t.insert(
                        "rotation_std_deg".into(),
                        toml::Value::Float(sd.to_degrees()),
                    );
                }
                None => {
                    t.remove("rotation_std_deg");
                }
            }
        }
    }
    let header = format!(
        "# Calibrated by `dynamocap calibrate` from {}.\n# IMU rotations re-estimated from IMU data (rotation_std_deg: their uncertainty, the prior of\n# the filter's registration states){}; everything else as in the original.\n",
        src.display(),
        match cal.accepted_gravity() {
            Some(g) => format!(
                ",\n# gravity re-estimated (base tilt {:.3} deg from the original's)",
                g.tilt_deg
            ),
            None => String::new(),
        }
    );
    let body = toml::to_string_pretty(&doc).map_err(|e| RunError(e.to_string()))?;
    let dst = out_dir.join("model.toml");
    std::fs::write(&dst, header + &body)
        .map_err(|e| RunError(format!("{}: {e}", dst.display())))?;
    Ok(())
}

/// Sets the rotation of a model.toml `[[imu]]` entry `t` to `m`, as a `rotation` matrix (row
/// by row) in place of any `rpy`.
pub fn set_rotation(t: &mut toml::map::Map<String, toml::Value>, m: &Mat3<f64>) {
    t.remove("rpy");
    let rows: Vec<toml::Value> =
        m.0.iter()
            .map(|row| toml::Value::Array(row.iter().map(|v| toml::Value::Float(*v)).collect()))
            .collect();
    t.insert("rotation".into(), toml::Value::Array(rows));
}

fn rotation_of_entry(t: &toml::map::Map<String, toml::Value>) -> Mat3<f64> {
    let num = |v: &toml::Value| {
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .unwrap_or(0.0)
    };
    if let Some(toml::Value::Array(rows)) = t.get("rotation") {
        let mut m = Mat3::identity();
        for (i, row) in rows.iter().take(3).enumerate() {
            if let toml::Value::Array(r) = row {
                for (j, v) in r.iter().take(3).enumerate() {
                    m.0[i][j] = num(v);
                }
            }
        }
        return m;
    }
    if let Some(toml::Value::Array(rpy)) = t.get("rpy") {
        if rpy.len() == 3 {
            return Mat3::from_rpy(num(&rpy[0]), num(&rpy[1]), num(&rpy[2]));
        }
    }
    Mat3::identity()
}
