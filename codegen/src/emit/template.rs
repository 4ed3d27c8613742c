//! The text of the generated module around the kernel bodies: the header naming the model
//! and its input files, the constants, the helpers the kernels call and the
//! [`DynamicsModel`](dynamocap_estimator::DynamicsModel) implementation.

use super::hash::sha256_hex;
use super::kernels::{kernels, Kernels};
use super::names::module_name_for;
use crate::model::{LoadedModel, ModelFormat, SensorInfo};
use dynamocap_estimator::BodyRef;
use std::fmt::Write as _;

/// `["a", "b"]`: a Rust array literal of strings.
fn str_array(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The model's input files as `dir/file` with their SHA-256 (`unreadable` if a file cannot
/// be read again).
fn input_files(model: &LoadedModel) -> Vec<(String, String)> {
    let dirname = model
        .dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut files = vec![model.urdf_path.clone()];
    let toml = model.dir.join("model.toml");
    if toml.is_file() {
        files.push(toml);
    }
    files
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let hash = std::fs::read(p)
                .map(|b| sha256_hex(&b))
                .unwrap_or_else(|_| "unreadable".into());
            (format!("{dirname}/{name}"), hash)
        })
        .collect()
}

/// The header comment line of sensor `k` of `kind`: its name, link and body, and `rows`, its
/// readings in the sensor vector `y`, `what` they are.
fn sensor_comment(
    s: &mut String,
    kind: &str,
    k: usize,
    info: &SensorInfo,
    rows: std::ops::Range<usize>,
    what: &str,
) {
    let _ = writeln!(
        s,
        "//   {kind} {k}: {} on {} (body {}), y[{}..{}]{what}",
        info.name, info.link, info.body_link, rows.start, rows.end
    );
}

/// The indentation of a statement in a generated method body.
const BODY: &str = "            ";

/// The generated lines that end a factoring method's body: the scratch of the factor of `M`,
/// the call of `kernel` (on `q`, `qd`, `tau`, writing to `out`) and the check of the factor.
fn factored_call(kernel: &str, out: &str, n: usize) -> String {
    [
        format!("let mut diag = [R::from_f64(0.0); {n}];"),
        format!("let mut pivots = [R::from_f64(0.0); {n}];"),
        format!("{kernel}(q, qd, tau, {out}, &mut diag, &mut pivots);"),
        "check_factor(&diag, &pivots)".to_string(),
    ]
    .map(|line| format!("{BODY}{line}"))
    .join("\n")
}

/// [`factored_call`] of a derivatives kernel, after its output struct `arrays` with each of
/// `fields` the slice of that name in `out` as an array.
fn derivatives_call(arrays: &str, fields: &[&str], kernel: &str, n: usize) -> String {
    let mut s = format!("{BODY}let mut o = {arrays} {{\n");
    for f in fields {
        let _ = writeln!(s, "{BODY}    {f}: arr_mut(\"{f}\", out.{f})?,");
    }
    let _ = writeln!(s, "{BODY}}};");
    s + &factored_call(kernel, "&mut o", n)
}

/// Emits the Rust source of a `no_std` module `<snake(type_name)>` implementing
/// [`dynamocap_estimator::DynamicsModel`] for `pub struct <type_name>;` with the model's
/// constants folded in. The result is meant for `include!` (or as a module file) in a
/// crate that depends on `dynamocap-estimator`.
///
/// Refuses a model whose coordinates drive its joints through a
/// [`crate::model::Coupling`] (an `.osim`'s slopes and couplers): the generated kernels are
/// one joint per coordinate; such a model runs on the host's run-time path.
pub fn emit_rust(model: &LoadedModel, type_name: &str) -> Result<String, UnsupportedModel> {
    if let Some(c) = &model.coupling {
        let names: Vec<&str> = c.coordinates.iter().map(|j| j.name.as_str()).collect();
        return Err(UnsupportedModel(format!(
            "{}: its {} coordinates ({}) drive {} joints through slopes or couplers, and \
             generated code is one joint per coordinate at unit rate; run it on the host \
             (dynamocap run loads it at run time), or re-parameterize the .osim (slope 1, no \
             CoordinateCouplerConstraint)",
            model.urdf_path.display(),
            names.len(),
            names.join(", "),
            model.joints.len()
        )));
    }
    Ok(emit_checked(model, type_name))
}

/// Why a model cannot be generated as straight-line code.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnsupportedModel(pub String);

impl std::fmt::Display for UnsupportedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UnsupportedModel {}

/// [`emit_rust`] for a model with one joint per coordinate.
fn emit_checked(model: &LoadedModel, type_name: &str) -> String {
    let n = model.dof();
    let ny = model.multibody().sensor_len();
    let nn = n * n;
    let link_of = |b: BodyRef| match b {
        BodyRef::Root => model.root_link.clone(),
        BodyRef::Joint(i) => model.joint_info[i].child_link.clone(),
    };
    let k: Kernels = kernels(model);

    // ----- assemble the module text -----
    let module = module_name_for(type_name);
    let files = input_files(model);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// @generated by dynamocap-codegen {} (codegen::emit::emit_rust). Do not edit by hand:",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "// regenerate with `dynamocap codegen --model-dir DIR --out FILE.rs` or the build script."
    );
    let _ = writeln!(
        s,
        "// Model: {:?} ({}), type {type_name}",
        model.name,
        match model.format {
            ModelFormat::Urdf => "URDF robot name",
            ModelFormat::Osim => ".osim model name",
        }
    );
    let _ = writeln!(s, "// Inputs (sha256):");
    for (f, h) in &files {
        let _ = writeln!(s, "//   {f}  {h}");
    }
    let _ = writeln!(s, "// Root link: {}", model.root_link);
    let _ = writeln!(
        s,
        "// Joints (tool order): index, URDF joint, type, parent link -> child link [merged links]"
    );
    for (i, j) in model.joint_info.iter().enumerate() {
        let merged = if j.merged_links.is_empty() {
            String::new()
        } else {
            format!(" [{}]", j.merged_links.join(", "))
        };
        let _ = writeln!(
            s,
            "//   {i}: {} ({}) {} -> {}{merged}",
            j.name, j.urdf_type, j.parent_link, j.child_link
        );
    }
    for (k, imu) in model.imu_info.iter().enumerate() {
        sensor_comment(
            &mut s,
            "imu",
            k,
            imu,
            6 * k..6 * k + 6,
            " = gyro, accelerometer",
        );
    }
    let off = 6 * model.imus.len();
    for (k, mk) in model.marker_info.iter().enumerate() {
        sensor_comment(&mut s, "marker", k, mk, off + 3 * k..off + 3 * k + 3, "");
    }
    let _ = writeln!(
        s,
        "// Emitted arithmetic statements: mass matrix {}, inverse dynamics {}, sensors {}, \
         forward dynamics {}, forward-dynamics derivatives {}, derivatives {}.",
        k.mass_matrix.1,
        k.inverse_dynamics.1,
        k.sensors.1,
        k.forward_dynamics.1,
        k.forward_dynamics_derivatives.1,
        k.derivatives.1
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "/// Generated dynamics of the model `{}` ({n} DoF, {} IMUs, {} markers): see [`{module}::{type_name}`].",
        model.name,
        model.imus.len(),
        model.markers.len()
    );
    // Lints inherent to generated straight-line code: literals are printed with f64's
    // shortest round-trip representation (clippy::excessive_precision,
    // clippy::approx_constant: folded model constants may look like pi fractions) and the
    // kernels are long (clippy::too_many_lines).
    let _ = writeln!(
        s,
        "#[allow(clippy::excessive_precision, clippy::approx_constant, clippy::too_many_lines, clippy::needless_range_loop)]"
    );
    let _ = writeln!(s, "pub mod {module} {{");
    let _ = writeln!(
        s,
        "    use dynamocap_estimator::dynamics::{{check_len, Derivatives, DynamicsError, DynamicsModel}};"
    );
    let _ = writeln!(s, "    use dynamocap_estimator::linalg::FactorError;");
    let _ = writeln!(s, "    use dynamocap_estimator::{{Real, Scalar}};");
    let _ = writeln!(s);
    let _ = writeln!(s, "    /// Degrees of freedom.");
    let _ = writeln!(s, "    pub const DOF: usize = {n};");
    let _ = writeln!(s, "    /// Length of the sensor vector.");
    let _ = writeln!(s, "    pub const NY: usize = {ny};");
    let _ = writeln!(s, "    /// URDF joint names, tool order.");
    let _ = writeln!(
        s,
        "    pub const JOINT_NAMES: [&str; {n}] = {};",
        str_array(&model.joint_names())
    );
    let _ = writeln!(s, "    /// URDF link moved by each joint (its child link).");
    let child: Vec<String> = model
        .joint_info
        .iter()
        .map(|j| j.child_link.clone())
        .collect();
    let _ = writeln!(
        s,
        "    pub const LINK_NAMES: [&str; {n}] = {};",
        str_array(&child)
    );
    let _ = writeln!(s, "    /// The root link (world frame).");
    let _ = writeln!(s, "    pub const ROOT_LINK: &str = {:?};", model.root_link);
    let _ = writeln!(s, "    /// IMU names, model.toml order.");
    let _ = writeln!(
        s,
        "    pub const IMU_NAMES: [&str; {}] = {};",
        model.imus.len(),
        str_array(&model.imu_names())
    );
    let imu_links: Vec<String> = model.imus.iter().map(|i| link_of(i.body)).collect();
    let _ = writeln!(s, "    /// Body link of each IMU.");
    let _ = writeln!(
        s,
        "    pub const IMU_LINKS: [&str; {}] = {};",
        model.imus.len(),
        str_array(&imu_links)
    );
    let _ = writeln!(s, "    /// Marker names, model.toml order.");
    let _ = writeln!(
        s,
        "    pub const MARKER_NAMES: [&str; {}] = {};",
        model.markers.len(),
        str_array(&model.marker_names())
    );
    let _ = writeln!(s, "    /// Gravity in the world frame, m/s^2.");
    let _ = writeln!(s, "    pub const GRAVITY: [f64; 3] = {:?};", model.gravity);
    let _ = writeln!(s);
    let _ = write!(
        s,
        r#"    /// The model `{name}` with its constants folded in; implements [`DynamicsModel`]
    /// for `f32` and `f64` without heap or scratch storage.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
    pub struct {ty};

    #[inline(always)]
    fn r<R: Real>(x: f64) -> R {{
        R::from_f64(x)
    }}

    fn arr<'a, T, const K: usize>(what: &'static str, s: &'a [T]) -> Result<&'a [T; K], DynamicsError> {{
        check_len(what, s, K)?;
        s.try_into().map_err(|_| DynamicsError::Dimension {{ what, expected: K, actual: s.len() }})
    }}

    fn arr_mut<'a, T, const K: usize>(what: &'static str, s: &'a mut [T]) -> Result<&'a mut [T; K], DynamicsError> {{
        check_len(what, s, K)?;
        let actual = s.len();
        s.try_into().map_err(|_| DynamicsError::Dimension {{ what, expected: K, actual }})
    }}

    /// The generic core's pivot test: fails on a non-finite diagonal or a pivot
    /// `<= n eps max|diag|`.
    fn check_factor<R: Real>(diag: &[R; {n}], pivots: &[R; {n}]) -> Result<(), DynamicsError> {{
        let mut dmax = R::from_f64(0.0);
        for d in diag {{
            if !d.is_finite() {{
                return Err(DynamicsError::SingularMassMatrix(FactorError::NotFinite));
            }}
            if d.abs() > dmax {{
                dmax = d.abs();
            }}
        }}
        let tol = dmax * R::EPSILON * R::from_f64({n}.0);
        for (pivot, d) in pivots.iter().enumerate() {{
            if d.partial_cmp(&tol) != Some(core::cmp::Ordering::Greater) {{
                return Err(DynamicsError::SingularMassMatrix(if d.is_finite() {{
                    FactorError::NotPositiveDefinite {{ pivot }}
                }} else {{
                    FactorError::NotFinite
                }}));
            }}
        }}
        Ok(())
    }}

    /// `out = -a b[.., off..off + {n}]` (`d qdd/dx = -M^-1 d tau/dx` for one block of the
    /// directions of `b[i][d] = d tau[i] / d x[d]`).
    #[inline(never)]
    fn neg_mul_cols<S: Scalar>(a: &[S; {nn}], b: &[[S; {nd}]; {n}], off: usize, out: &mut [S; {nn}]) {{
        for i in 0..{n} {{
            for c in 0..{n} {{
                let mut s = S::zero();
                for k in 0..{n} {{
                    s -= a[i * {n} + k] * b[k][off + c];
                }}
                out[i * {n} + c] = s;
            }}
        }}
    }}

    /// The total sensor Jacobians from the partials `dy[r][d]` (directions q, qd, qdd):
    /// `d y/dx = dy/dx + dy/d qdd d qdd/dx`, `d y/d tau = dy/d qdd M^-1` (row-major `r * {n} + c`).
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn sensor_assembly<S: Scalar>(
        dy: &[[S; {n3}]; {ny}],
        dqdd_dq: &[S; {nn}],
        dqdd_dqd: &[S; {nn}],
        minv: &[S; {nn}],
        dy_dq: &mut [S; {nyn}],
        dy_dqd: &mut [S; {nyn}],
        dy_dtau: &mut [S; {nyn}],
    ) {{
        for r in 0..{ny} {{
            for c in 0..{n} {{
                let mut sq = dy[r][c];
                let mut sqd = dy[r][{n} + c];
                let mut st = S::zero();
                for k in 0..{n} {{
                    let a = dy[r][{n2} + k];
                    sq += a * dqdd_dq[k * {n} + c];
                    sqd += a * dqdd_dqd[k * {n} + c];
                    st += a * minv[k * {n} + c];
                }}
                dy_dq[r * {n} + c] = sq;
                dy_dqd[r * {n} + c] = sqd;
                dy_dtau[r * {n} + c] = st;
            }}
        }}
    }}

    /// Output arrays of [`forward_dynamics_derivatives_kernel`].
    pub struct FdDerivativeArrays<'a, S> {{
        /// Forward dynamics.
        pub qdd: &'a mut [S; {n}],
        /// `d qdd / d q`.
        pub dqdd_dq: &'a mut [S; {nn}],
        /// `d qdd / d qd`.
        pub dqdd_dqd: &'a mut [S; {nn}],
        /// `d qdd / d tau = M^-1`.
        pub dqdd_dtau: &'a mut [S; {nn}],
    }}

    /// Output arrays of [`derivatives_kernel`] (see [`Derivatives`] for their meaning).
    pub struct DerivativeArrays<'a, S> {{
        /// Forward dynamics.
        pub qdd: &'a mut [S; {n}],
        /// Lower Cholesky factor of `M`.
        pub mass_chol: &'a mut [S; {nn}],
        /// `d qdd / d q`.
        pub dqdd_dq: &'a mut [S; {nn}],
        /// `d qdd / d qd`.
        pub dqdd_dqd: &'a mut [S; {nn}],
        /// `M^-1`.
        pub dqdd_dtau: &'a mut [S; {nn}],
        /// Sensor readings.
        pub y: &'a mut [S; {ny}],
        /// `d y / d q`.
        pub dy_dq: &'a mut [S; {nyn}],
        /// `d y / d qd`.
        pub dy_dqd: &'a mut [S; {nyn}],
        /// `d y / d tau`.
        pub dy_dtau: &'a mut [S; {nyn}],
    }}

"#,
        name = model.name,
        ty = type_name,
        nyn = ny * n,
        nd = 2 * n,
        n2 = 2 * n,
        n3 = 3 * n,
    );
    let kernels = [
        (
            "Joint-space mass matrix `M(q)`, row-major (lower triangle computed, mirrored).",
            format!("pub fn mass_matrix_kernel<S: Scalar>(q: &[S; {n}], m: &mut [S; {nn}])"),
            k.mass_matrix.0,
        ),
        (
            "Inverse dynamics `tau = RNEA(q, qd, qdd)`.",
            format!("pub fn inverse_dynamics_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], qdd: &[S; {n}], tau: &mut [S; {n}])"),
            k.inverse_dynamics.0,
        ),
        (
            "Sensor readings at `(q, qd, qdd)`: per IMU gyro then accelerometer, then marker positions.",
            format!("pub fn sensors_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], qdd: &[S; {n}], y: &mut [S; {ny}])"),
            k.sensors.0,
        ),
        (
            "Forward dynamics through an unrolled Cholesky factor of `M`; writes `M`'s diagonal and the\n    /// pivots to `diag` and `pivots` for [`check_factor`].",
            format!("pub fn forward_dynamics_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], tau: &[S; {n}], qdd: &mut [S; {n}], diag: &mut [S; {n}], pivots: &mut [S; {n}])"),
            k.forward_dynamics.0,
        ),
        (
            "Forward dynamics, sensor readings and their exact first derivatives (`d tau/d(q, qd)` of\n    /// RNEA and the sensor partials in loops over the directions, then `d qdd/dx = -M^-1 d tau/dx`\n    /// and `d y/dx += d y/d qdd d qdd/dx`); writes `M`'s diagonal and the pivots to `diag` and\n    /// `pivots` for [`check_factor`].",
            format!("pub fn derivatives_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], tau: &[S; {n}], o: &mut DerivativeArrays<'_, S>, diag: &mut [S; {n}], pivots: &mut [S; {n}])"),
            k.derivatives.0,
        ),
        (
            "Forward dynamics and its derivatives only (what Pinocchio's `computeABADerivatives`\n    /// computes: `qdd`, `d qdd/dq`, `d qdd/dqd`, `M^-1`), without the sensor models.",
            format!("pub fn forward_dynamics_derivatives_kernel<S: Scalar>(q: &[S; {n}], qd: &[S; {n}], tau: &[S; {n}], o: &mut FdDerivativeArrays<'_, S>, diag: &mut [S; {n}], pivots: &mut [S; {n}])"),
            k.forward_dynamics_derivatives.0,
        ),
    ];
    for (doc, sig, body) in kernels {
        let _ = writeln!(s, "    /// {doc}");
        let _ = writeln!(s, "    #[inline(never)]");
        let _ = writeln!(s, "    {sig} {{");
        for line in body.lines() {
            let _ = writeln!(s, "    {line}");
        }
        let _ = writeln!(s, "    }}\n");
    }
    let _ = write!(
        s,
        r#"    impl {ty} {{
        /// Forward dynamics and its derivatives without the sensor models (slices of length
        /// n and n x n, row-major), like Pinocchio's `computeABADerivatives`.
        pub fn forward_dynamics_derivatives<R: Real>(
            &mut self,
            q: &[R],
            qd: &[R],
            tau: &[R],
            out: &mut Derivatives<'_, R>,
        ) -> Result<(), DynamicsError> {{
            let (q, qd, tau) = (arr("q", q)?, arr("qd", qd)?, arr("tau", tau)?);
{fdd_call}
        }}
    }}

    impl<R: Real> DynamicsModel<R> for {ty} {{
        fn dof(&self) -> usize {{
            DOF
        }}
        fn imu_count(&self) -> usize {{
            {nimu}
        }}
        fn marker_count(&self) -> usize {{
            {nmk}
        }}
        fn mass_matrix(&mut self, q: &[R], m: &mut [R]) -> Result<(), DynamicsError> {{
            let q = arr("q", q)?;
            let m = arr_mut("M", m)?;
            mass_matrix_kernel(q, m);
            Ok(())
        }}
        fn inverse_dynamics(&mut self, q: &[R], qd: &[R], qdd: &[R], tau: &mut [R]) -> Result<(), DynamicsError> {{
            let (q, qd, qdd) = (arr("q", q)?, arr("qd", qd)?, arr("qdd", qdd)?);
            inverse_dynamics_kernel(q, qd, qdd, arr_mut("tau", tau)?);
            Ok(())
        }}
        fn forward_dynamics(&mut self, q: &[R], qd: &[R], tau: &[R], qdd: &mut [R]) -> Result<(), DynamicsError> {{
            let (q, qd, tau) = (arr("q", q)?, arr("qd", qd)?, arr("tau", tau)?);
            let qdd = arr_mut("qdd", qdd)?;
{fd_call}
        }}
        fn sensors(&mut self, q: &[R], qd: &[R], qdd: &[R], y: &mut [R]) -> Result<(), DynamicsError> {{
            let (q, qd, qdd) = (arr("q", q)?, arr("qd", qd)?, arr("qdd", qdd)?);
            sensors_kernel(q, qd, qdd, arr_mut("y", y)?);
            Ok(())
        }}
        fn derivatives(&mut self, q: &[R], qd: &[R], tau: &[R], out: &mut Derivatives<'_, R>) -> Result<(), DynamicsError> {{
            let (q, qd, tau) = (arr("q", q)?, arr("qd", qd)?, arr("tau", tau)?);
            out.check(DOF, NY)?;
{d_call}
        }}
    }}
}}
"#,
        ty = type_name,
        nimu = model.imus.len(),
        nmk = model.markers.len(),
        fd_call = factored_call("forward_dynamics_kernel", "qdd", n),
        fdd_call = derivatives_call(
            "FdDerivativeArrays",
            &["qdd", "dqdd_dq", "dqdd_dqd", "dqdd_dtau"],
            "forward_dynamics_derivatives_kernel",
            n
        ),
        d_call = derivatives_call(
            "DerivativeArrays",
            &[
                "qdd",
                "mass_chol",
                "dqdd_dq",
                "dqdd_dqd",
                "dqdd_dtau",
                "y",
                "dy_dq",
                "dy_dqd",
                "dy_dtau"
            ],
            "derivatives_kernel",
            n
        ),
    );
    s
}
