//! Validation of model directories: every rejection and every warning of the loader has a
//! malformed URDF/TOML here, and the message is checked to name the offending element.

mod common;
use common::*;
use dynamocap_codegen::{load_model_dir, LoadErrorKind, LoadOptions};

/// base -> j1 (revolute z) -> l1 -> j2 (revolute y) -> l2: a valid two-link arm.
fn arm() -> String {
    robot_of(&[
        body("base"),
        body("l1"),
        body("l2"),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        rev("j2", "l1", "l2", [0.0, 1.0, 0.0]),
    ])
}

/// Asserts that `model_toml` with [`arm`] is rejected with a message that mentions every
/// one of `parts`.
fn assert_toml_rejected(model_toml: &str, parts: &[&str]) {
    assert_mentions(&load_err(model_toml, &arm()), parts);
}

#[test]
fn valid_arm_loads_without_warnings() {
    let m = load_ok(&toml(""), &arm());
    assert_eq!(m.joint_names(), ["j1", "j2"]);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

// ---------------------------------------------------------------- URDF syntax

#[test]
fn unparseable_xml_is_rejected() {
    let msg = load_err(&toml(""), "<robot name=\"t\"><link name=\"a\">");
    assert_mentions(&msg, &["model.urdf", "invalid URDF"]);
    let msg = load_err(&toml(""), "this is not xml");
    assert_mentions(&msg, &["invalid URDF"]);
    let msg = load_err(&toml(""), "");
    assert_mentions(&msg, &["invalid URDF"]);
}

#[test]
fn unparseable_number_is_rejected() {
    let u = arm().replace("xyz=\"0.2 0 0\"", "xyz=\"0.2 zero 0\"");
    assert_ne!(u, arm());
    assert_urdf_rejected(&u, &["invalid URDF"]);
    let u = arm().replacen("<mass value=\"1\"/>", "<mass value=\"heavy\"/>", 1);
    assert_ne!(u, arm());
    assert_urdf_rejected(&u, &["invalid URDF"]);
}

#[test]
fn empty_robot_is_rejected() {
    let msg = load_err(&toml(""), &robot(""));
    assert_mentions(&msg, &["no links"]);
}

// ---------------------------------------------------------------- tree structure

/// A revolute joint about z: `(name, parent, child)`.
type ZJoint = (&'static str, &'static str, &'static str);

/// A malformed tree: what is wrong, the links (each a [`body`]), the joints, and what the
/// rejection must mention.
type BadTree = (
    &'static str,
    &'static [&'static str],
    &'static [ZJoint],
    &'static [&'static str],
);

/// The malformed trees the loader must reject.
const BAD_TREES: &[BadTree] = &[
    (
        "a cycle without a root",
        &["a", "b"],
        &[("ab", "a", "b"), ("ba", "b", "a")],
        &["tree", "cycle"],
    ),
    (
        "a cycle beside the root",
        &["root", "a", "b", "c"],
        &[("ab", "a", "b"), ("ba", "b", "a")],
        &["tree"],
    ),
    (
        "a self-loop",
        &["root", "a"],
        &[("j", "root", "a"), ("loop", "a", "a")],
        &["link \"a\"", "more than one joint"],
    ),
    (
        "a closed loop through two parents",
        &["base", "a", "b"],
        &[("j1", "base", "a"), ("j2", "base", "b"), ("j3", "a", "b")],
        &["link \"b\"", "more than one joint"],
    ),
    (
        "two roots",
        &["base", "l1", "loose"],
        &[("j1", "base", "l1")],
        &["more than one root", "base", "loose"],
    ),
    (
        "a duplicate link name",
        &["base", "l1", "l1"],
        &[("j1", "base", "l1")],
        &["duplicate link name \"l1\""],
    ),
    (
        "a duplicate joint name",
        &["base", "l1", "l2"],
        &[("j1", "base", "l1"), ("j1", "l1", "l2")],
        &["duplicate joint name \"j1\""],
    ),
    (
        "a joint to an unknown link",
        &["base", "l1"],
        &[("j1", "base", "l_missing")],
        &["joint \"j1\"", "unknown link \"l_missing\""],
    ),
];

#[test]
fn malformed_trees_are_rejected() {
    for (what, links, joints, mentions) in BAD_TREES {
        let parts: Vec<String> = links
            .iter()
            .map(|l| body(l))
            .chain(joints.iter().map(|(j, p, c)| rev(j, p, c, [0.0, 0.0, 1.0])))
            .collect();
        let msg = load_err(&toml(""), &robot_of(&parts));
        for m in *mentions {
            assert!(msg.contains(m), "{what}: {msg:?} should mention {m:?}");
        }
    }
}

// ---------------------------------------------------------------- joints

#[test]
fn zero_axis_is_rejected() {
    let u = arm().replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 0 0\"/>");
    assert_urdf_rejected(&u, &["joint \"j2\"", "zero axis"]);
    // also on a joint that is locked (the lock rotates about that axis)
    let msg = load_err(&toml("[locked]\nj2 = 0.3"), &u);
    assert_mentions(&msg, &["joint \"j2\"", "zero axis"]);
}

#[test]
fn floating_and_planar_joints_are_rejected_as_not_supported_yet() {
    for ty in ["floating", "planar"] {
        let u = arm().replacen("type=\"revolute\"", &format!("type=\"{ty}\""), 1);
        assert_urdf_rejected(&u, &["joint \"j1\"", ty, "not supported yet"]);
    }
}

#[test]
fn unknown_joint_type_is_rejected() {
    let u = arm().replacen("type=\"revolute\"", "type=\"hinge\"", 1);
    assert_urdf_rejected(&u, &["invalid URDF"]);
}

#[test]
fn non_unit_axis_is_normalized_with_a_warning_and_strict_error() {
    let u = arm().replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 3 4\"/>");
    let m = load_ok(&toml(""), &u);
    let a = m.joints[1].axis.0;
    assert!((a[0]).abs() < 1e-15 && (a[1] - 0.6).abs() < 1e-15 && (a[2] - 0.8).abs() < 1e-15);
    assert_eq!(m.joint_info[1].axis_urdf, [0.0, 3.0, 4.0]);
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert_mentions(&m.warnings[0], &["joint \"j2\"", "normalized"]);
    let msg = load_strict(&toml(""), &u).unwrap_err().to_string();
    assert_mentions(&msg, &["joint \"j2\"", "normalized", "--strict"]);
}

#[test]
fn missing_axis_defaults_to_x() {
    let u = arm().replace("<axis xyz=\"0 1 0\"/>", "");
    let m = load_ok(&toml(""), &u);
    assert_eq!(m.joints[1].axis.0, [1.0, 0.0, 0.0]);
    assert!(m.warnings.is_empty());
}

#[test]
fn unlocked_mimic_joints_are_rejected_and_named() {
    let mimic = |name: &str| {
        format!(
            "<joint name=\"{name}\" type=\"revolute\"><parent link=\"l1\"/><child link=\"{name}_l\"/>\
             <axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>\
             <mimic joint=\"j2\" multiplier=\"-1\" offset=\"0\"/></joint>"
        )
    };
    let u = robot_of(&[
        body("base"),
        body("l1"),
        body("l2"),
        body("f1_l"),
        body("f2_l"),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        rev("j2", "l1", "l2", [0.0, 1.0, 0.0]),
        mimic("f1") + &mimic("f2"),
    ]);
    assert_urdf_rejected(&u, &["mimic", "f1", "f2", "[locked]"]);
    // locking one leaves the other named
    let msg = load_err(&toml("[locked]\nf1 = 0.0"), &u);
    assert_mentions(&msg, &["mimic", "f2", "[locked]"]);
    assert!(!msg.contains("f1,"), "{msg}");
    // locking both is accepted
    let m = load_ok(&toml("[locked]\nf1 = 0.1\nf2 = -0.1"), &u);
    assert_eq!(m.joint_names(), ["j1", "j2"]);
    assert_eq!(
        m.locked,
        [("f1".to_string(), 0.1), ("f2".to_string(), -0.1)]
    );
}

// ---------------------------------------------------------------- model.toml

#[test]
fn unknown_link_of_a_sensor_is_rejected() {
    assert_toml_rejected(
        &toml("[[imu]]\nname = \"imu_a\"\nlink = \"nope\"\nxyz = [0.0, 0.0, 0.0]"),
        &["model.toml", "imu \"imu_a\"", "unknown name \"nope\""],
    );
    assert_toml_rejected(
        &toml("[[marker]]\nname = \"m\"\nlink = \"nope2\"\nxyz = [0.0, 0.0, 0.0]"),
        &["marker \"m\"", "unknown name \"nope2\""],
    );
}

#[test]
fn unknown_locked_joint_is_rejected() {
    assert_toml_rejected(
        &toml("[locked]\nelbow = 0.5"),
        &["model.toml", "[locked]", "unknown name \"elbow\""],
    );
}

#[test]
fn locking_a_fixed_joint_is_rejected() {
    let u = robot_of(&[
        body("base"),
        body("l1"),
        body("tool"),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        joint(
            "tool_joint",
            "fixed",
            "l1",
            "tool",
            [0.1, 0.0, 0.0],
            [0.0; 3],
            None,
        ),
    ]);
    assert!(load(&toml(""), &u).is_ok());
    let msg = load_err(&toml("[locked]\ntool_joint = 0.4"), &u);
    assert_mentions(&msg, &["[locked]", "tool_joint", "fixed"]);
}

#[test]
fn non_finite_locked_value_is_rejected() {
    assert_toml_rejected(&toml("[locked]\nj2 = nan"), &["[locked] j2", "not finite"]);
}

#[test]
fn non_orthonormal_rotation_is_rejected() {
    let imu = |rot: &str| {
        toml(&format!(
            "[[imu]]\nname = \"imu_x\"\nlink = \"l2\"\nxyz = [0.0, 0.0, 0.0]\nrotation = {rot}"
        ))
    };
    assert_toml_rejected(
        &imu("[[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
        &["rotation of \"imu_x\"", "not a rotation matrix", "R^T R"],
    );
    assert_toml_rejected(
        &imu("[[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
        &["rotation of \"imu_x\""],
    );
    assert_toml_rejected(
        &imu("[[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
        &["rotation of \"imu_x\"", "reflection"],
    );
    assert_toml_rejected(
        &imu("[[1.0, 0.0], [0.0, 1.0]]"),
        &["rotation of \"imu_x\"", "3 rows of 3"],
    );
    assert_toml_rejected(
        &imu("[[nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
        &["rotation of \"imu_x\""],
    );
    // a proper rotation passes
    load_ok(
        &imu("[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]"),
        &arm(),
    );
}

#[test]
fn rotation_and_rpy_together_are_rejected() {
    assert_toml_rejected(&toml(
            "[[imu]]\nname = \"imu_x\"\nlink = \"l2\"\nxyz = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]\n\
             rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        ), &["imu \"imu_x\"", "not both"]);
}

#[test]
fn rotation_uncertainty_is_read_and_validated() {
    let base = "[[imu]]\nname = \"imu_x\"\nlink = \"l2\"\nxyz = [0.0, 0.0, 0.0]\n";
    let m = load_ok(&toml(&format!("{base}rotation_std_deg = 0.5")), &arm());
    let sd = m.imu_info[0].rotation_std.expect("rotation_std read");
    assert!((sd - 0.5f64.to_radians()).abs() < 1e-15, "{sd}");
    let m = load_ok(&toml(base), &arm());
    assert_eq!(m.imu_info[0].rotation_std, None);
    for bad in ["-1.0", "0.0", "nan"] {
        assert_toml_rejected(
            &toml(&format!("{base}rotation_std_deg = {bad}")),
            &["imu \"imu_x\"", "rotation_std_deg"],
        );
    }
}

#[test]
fn bad_vectors_are_rejected() {
    assert_toml_rejected(
        &toml("[[imu]]\nname = \"imu_x\"\nlink = \"l2\"\nxyz = [0.0, 0.0]"),
        &["imu \"imu_x\" xyz", "3 finite numbers"],
    );
    assert_toml_rejected(
        &toml("[[marker]]\nname = \"mk\"\nlink = \"l2\"\nxyz = [0.0, inf, 0.0]"),
        &["marker \"mk\" xyz"],
    );
    assert_toml_rejected(
        "urdf = \"model.urdf\"\ngravity = [0.0, -9.81]\n",
        &["gravity"],
    );
    assert_toml_rejected(
        &toml("[[imu]]\nname = \"imu_x\"\nlink = \"l2\"\nxyz = [0.0, 0.0, 0.0]\nrpy = [0.0, 1.0]"),
        &["imu \"imu_x\" rpy"],
    );
}

#[test]
fn duplicate_sensor_names_are_rejected() {
    let s = "[[imu]]\nname = \"s\"\nlink = \"l2\"\nxyz = [0.0, 0.0, 0.0]\n\
             [[marker]]\nname = \"s\"\nlink = \"l1\"\nxyz = [0.0, 0.0, 0.0]";
    assert_toml_rejected(&toml(s), &["duplicate sensor name \"s\""]);
}

#[test]
fn invalid_toml_is_rejected() {
    assert_toml_rejected(
        "urdf = \"model.urdf\"\ngravity = [0.0, 0.0, -9.81",
        &["model.toml", "invalid model.toml"],
    );
    // unknown keys (typos) are errors, not silently ignored
    assert_toml_rejected(
        &toml("gravty = [0.0, 0.0, -9.81]"),
        &["invalid model.toml", "gravty"],
    );
    assert_toml_rejected(
        &toml("[[imu]]\nname = \"s\"\nlink = \"l2\"\nxyz = [0.0, 0.0, 0.0]\nrotaton = 1"),
        &["rotaton"],
    );
    // the urdf key is required
    assert_toml_rejected(
        "gravity = [0.0, 0.0, -9.81]\n",
        &["invalid model.toml", "urdf"],
    );
}

#[test]
fn missing_files_are_errors() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("validation_missing");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let e = load_model_dir(&dir, LoadOptions::default()).unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Io(_)));
    assert_mentions(&e.to_string(), &["model.toml", "cannot read"]);
    std::fs::write(dir.join("model.toml"), toml("")).unwrap();
    let e = load_model_dir(&dir, LoadOptions::default()).unwrap_err();
    assert_mentions(&e.to_string(), &["model.urdf", "cannot read"]);
    std::fs::write(dir.join("model.urdf"), arm()).unwrap();
    let m = load_model_dir(&dir, LoadOptions::default()).unwrap();
    assert_eq!(m.dof(), 2);
}

// ---------------------------------------------------------------- inertia

fn arm_with_l2_inertia(ixx: f64, iyy: f64, izz: f64, ixy: f64) -> String {
    arm().replacen(
        "<link name=\"l2\"><inertial><origin xyz=\"0.1 0 0\"/><mass value=\"1\"/>\
         <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"0.025\"/>",
        &format!(
            "<link name=\"l2\"><inertial><origin xyz=\"0.1 0 0\"/><mass value=\"1\"/>\
             <inertia ixx=\"{ixx}\" ixy=\"{ixy}\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"{izz}\"/>"
        ),
        1,
    )
}

#[test]
fn inertia_not_psd_is_a_warning_and_strict_error() {
    let u = arm_with_l2_inertia(0.01, 0.02, 0.025, 0.05);
    assert_ne!(u, arm());
    let m = load_ok(&toml(""), &u);
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert_mentions(&m.warnings[0], &["link \"l2\"", "positive semi-definite"]);
    let e = load_strict(&toml(""), &u).unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Strict(_)));
    assert_mentions(
        &e.to_string(),
        &["link \"l2\"", "positive semi-definite", "--strict"],
    );
    // a negative principal moment on the diagonal
    let m = load_ok(&toml(""), &arm_with_l2_inertia(-0.01, 0.02, 0.025, 0.0));
    assert_mentions(&m.warnings[0], &["link \"l2\"", "positive semi-definite"]);
}

#[test]
fn inertia_violating_triangle_inequality_is_a_warning_and_strict_error() {
    let u = arm_with_l2_inertia(0.01, 0.01, 0.05, 0.0);
    let m = load_ok(&toml(""), &u);
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert_mentions(&m.warnings[0], &["link \"l2\"", "triangle inequality"]);
    let msg = load_strict(&toml(""), &u).unwrap_err().to_string();
    assert_mentions(&msg, &["link \"l2\"", "triangle inequality", "--strict"]);
    // the limiting case (a thin rod, a + b = c) is physical and passes
    let m = load_ok(&toml(""), &arm_with_l2_inertia(0.02, 0.02, 0.04, 0.0));
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

#[test]
fn negative_mass_is_rejected() {
    let u = arm().replacen("<mass value=\"1\"/>", "<mass value=\"-1\"/>", 3);
    assert_urdf_rejected(&u, &["link", "negative mass"]);
    // also when only a link merged into a heavier body is negative
    let u = robot_of(&[
        body("base"),
        link("l1", Some((3.0, [0.1, 0.0, 0.0], [0.01, 0.02, 0.025]))),
        link("extra", Some((-1.0, [0.0; 3], [0.0; 3]))),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        joint("fx", "fixed", "l1", "extra", [0.0; 3], [0.0; 3], None),
    ]);
    assert_urdf_rejected(&u, &["link \"extra\"", "negative mass"]);
}

#[test]
fn non_finite_urdf_numbers_are_rejected() {
    let u = arm_with_l2_inertia(0.01, 0.02, 0.025, f64::NAN);
    assert!(u.contains("ixy=\"NaN\""));
    assert_urdf_rejected(&u, &["link \"l2\"", "not finite"]);
    let u = arm().replacen("<mass value=\"1\"/>", "<mass value=\"inf\"/>", 1);
    assert_urdf_rejected(&u, &["link \"base\"", "not finite"]);
    let u = arm().replacen("xyz=\"0.2 0 0\"", "xyz=\"0.2 inf 0\"", 1);
    assert_urdf_rejected(&u, &["joint \"j1\"", "not finite"]);
    let u = arm().replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 inf 0\"/>");
    assert_urdf_rejected(&u, &["joint \"j2\"", "axis", "not finite"]);
    // a NaN axis is named as such, not as a zero axis
    let u = arm().replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"NaN 1 0\"/>");
    let msg = load_err(&toml(""), &u);
    assert_mentions(&msg, &["joint \"j2\"", "axis", "NaN", "not finite"]);
    assert!(!msg.contains("zero axis"), "{msg}");
}

#[test]
fn a_negative_inertia_that_makes_the_mass_matrix_indefinite_is_named() {
    // l2 carries the only inertia about j2's axis (y); a negative iyy makes M indefinite
    let u = arm_with_l2_inertia(0.01, -1.0, 0.025, 0.0).replacen(
        "<origin xyz=\"0.1 0 0\"/><mass value=\"1\"/>",
        "<origin xyz=\"0 0 0\"/><mass value=\"1\"/>",
        1,
    );
    let msg = load_err(&toml(""), &u);
    assert_mentions(
        &msg,
        &[
            "link \"l2\"",
            "not positive semi-definite",
            "negative",
            "not positive definite",
        ],
    );
}

#[test]
fn a_device_or_directory_as_urdf_or_model_toml_is_refused_without_reading_it() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("validation_devices");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("model.toml"), "urdf = \"/dev/zero\"\n").unwrap();
    let e = load_model_dir(&dir, LoadOptions::default()).unwrap_err();
    assert!(matches!(e.kind, LoadErrorKind::Io(_)));
    assert_mentions(&e.to_string(), &["/dev/zero", "URDF", "character device"]);
    std::fs::write(dir.join("model.toml"), "urdf = \".\"\n").unwrap();
    let e = load_model_dir(&dir, LoadOptions::default()).unwrap_err();
    assert_mentions(&e.to_string(), &["URDF", "directory"]);
    std::fs::remove_file(dir.join("model.toml")).unwrap();
    std::fs::create_dir(dir.join("model.toml")).unwrap();
    let e = load_model_dir(&dir, LoadOptions::default()).unwrap_err();
    assert_mentions(&e.to_string(), &["model.toml", "directory"]);
}

#[test]
fn missing_gravity_is_a_warning_and_strict_error() {
    let m = load_ok("urdf = \"model.urdf\"\n", &arm());
    assert_eq!(m.gravity, [0.0, 0.0, -9.81]);
    assert_eq!(m.warnings.len(), 1);
    assert_mentions(&m.warnings[0], &["gravity"]);
    let msg = load_strict("urdf = \"model.urdf\"\n", &arm())
        .unwrap_err()
        .to_string();
    assert_mentions(&msg, &["model.toml", "gravity", "--strict"]);
    // a clean model passes --strict
    load_strict(&toml(""), &arm()).unwrap();
}

// ---------------------------------------------------------------- degenerate models

#[test]
fn massless_leaf_is_degenerate() {
    let u = robot_of(&[
        body("base"),
        body("l1"),
        link("l2", None),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        rev("j2", "l1", "l2", [0.0, 1.0, 0.0]),
    ]);
    assert_urdf_rejected(&u, &["degenerate", "joint \"j2\"", "singular"]);
}

#[test]
fn point_mass_on_the_axis_is_degenerate() {
    // l2: 1 kg on the j2 axis, no rotational inertia: nothing resists rotation about y
    let u = robot_of(&[
        body("base"),
        body("l1"),
        link("l2", Some((1.0, [0.0, 0.3, 0.0], [0.0, 0.0, 0.0]))),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        rev("j2", "l1", "l2", [0.0, 1.0, 0.0]),
    ]);
    assert_urdf_rejected(&u, &["degenerate", "joint \"j2\""]);
    // off the axis it is fine
    let u = u.replace("xyz=\"0 0.3 0\"", "xyz=\"0.3 0 0\"");
    load_ok(&toml(""), &u);
}

#[test]
fn massless_prismatic_subtree_is_degenerate() {
    let u = robot_of(&[
        body("base"),
        body("l1"),
        link("slider", Some((0.0, [0.0; 3], [0.1, 0.1, 0.1]))),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        joint(
            "slide",
            "prismatic",
            "l1",
            "slider",
            [0.1, 0.0, 0.0],
            [0.0; 3],
            Some([1.0, 0.0, 0.0]),
        ),
    ]);
    assert_urdf_rejected(&u, &["degenerate", "joint \"slide\""]);
}

#[test]
fn massless_joint_whose_child_carries_mass_is_fine() {
    // j2's own link is massless, but j3's link below it is heavy and off-axis
    let u = robot_of(&[
        body("base"),
        body("l1"),
        link("l2", None),
        body("l3"),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
        rev("j2", "l1", "l2", [0.0, 1.0, 0.0]),
        rev("j3", "l2", "l3", [1.0, 0.0, 0.0]),
    ]);
    let m = load_ok(&toml(""), &u);
    assert_eq!(m.dof(), 3);
    assert_eq!(m.joints[1].mass, 0.0);
}

#[test]
fn errors_are_values_never_panics_on_garbage() {
    // a handful of truncations and mutations of a valid URDF: each must either load or
    // return an error
    let base = arm();
    for cut in (0..base.len()).step_by(37) {
        let _ = load(&toml(""), &base[..cut]);
    }
    for (from, to) in [
        ("revolute", "continuous"),
        ("revolute", "prismatic"),
        ("revolute", "fixed"),
        ("revolute", "spherical"),
        ("<parent link=\"base\"/>", ""),
        ("<child link=\"l1\"/>", ""),
        ("name=\"l1\"", ""),
        ("<mass value=\"1\"/>", ""),
        ("0.025", "-1e308"),
        ("0.2 0 0", "1e308 1e308 1e308"),
    ] {
        let _ = load(&toml(""), &base.replace(from, to));
    }
}

// ---------------------------------------------------------------- magnitudes

/// Found by the model-loader fuzz target: a finite but absurd number (here gravity 1e300
/// m/s^2) loaded, and the f32 forward dynamics at rest was NaN. Every number of a model is
/// bounded ([`dynamocap_codegen::load::MAX_GRAVITY`] and the rest), with a message naming
/// the element.
#[test]
fn absurd_magnitudes_are_rejected_naming_the_element() {
    assert_toml_rejected(
        "urdf = \"model.urdf\"\ngravity = [1e300, -9.81, 0.0]\n",
        &["model.toml", "gravity", "1e300", "f32"],
    );
    assert_toml_rejected(
        &toml("[[imu]]\nname = \"imu_x\"\nlink = \"l2\"\nxyz = [0.0, 1e9, 0.0]\nrpy = [0, 0, 0]"),
        &["model.toml", "sensor \"imu_x\" on link \"l2\"", "position"],
    );
    let heavy = robot_of(&[
        body("base"),
        link("l1", Some((1e300, [0.1, 0.0, 0.0], [0.01, 0.02, 0.025]))),
        rev("j1", "base", "l1", [0.0, 0.0, 1.0]),
    ]);
    assert_mentions(
        &load_err(&toml(""), &heavy),
        &["model.urdf", "joint \"j1\" (link \"l1\"): mass", "1e300"],
    );
    let far = robot_of(&[
        body("base"),
        body("l1"),
        rev_at("j1", "base", "l1", [5e3, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ]);
    assert_mentions(&load_err(&toml(""), &far), &["joint \"j1\"", "origin"]);
    // the bounds leave room for any real mechanism: a 100 t body 50 m out loads
    let big = robot_of(&[
        body("base"),
        link("l1", Some((1e5, [50.0, 0.0, 0.0], [1e6, 1e6, 1e6]))),
        rev_at("j1", "base", "l1", [100.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ]);
    load(&toml(""), &big).unwrap();
}
