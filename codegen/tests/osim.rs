//! The `.osim` reader on small inline models: each joint type against its CustomJoint
//! equivalent, locked / prescribed / `[locked]` coordinates, frames and markers for sensors,
//! and every refused feature with its message (element, line, what to do).

mod common;

use common::{
    assert_close, assert_mentions, check_identities, eval, load, load_err, load_ok, load_strict,
    state,
};
use dynamocap_codegen::emit::emit_rust;
use dynamocap_codegen::HostModel;
use dynamocap_estimator::{DynamicsModel, Mat3, Vec3};

/// model.toml for an `.osim` model, with `rest` appended.
fn toml(rest: &str) -> String {
    format!("osim = \"m.osim\"\n{rest}\n")
}

/// An `.osim` document of the given bodies, joints and extra model elements.
fn osim(bodies: &str, joints: &str, extra: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument Version=\"40000\">\n\
         <Model name=\"mini\">\n<Ground name=\"ground\"/>\n<gravity>0 -9.81 0</gravity>\n\
         <BodySet name=\"bodyset\"><objects>\n{bodies}</objects></BodySet>\n\
         <JointSet name=\"jointset\"><objects>\n{joints}</objects></JointSet>\n{extra}\
         </Model>\n</OpenSimDocument>\n"
    )
}

/// A body with mass 1, its mass centre at (0.1, -0.3, 0.05) and a full inertia, and a
/// PhysicalOffsetFrame `<name>_imu`.
fn body(name: &str) -> String {
    format!(
        "<Body name=\"{name}\"><components><PhysicalOffsetFrame name=\"{name}_imu\">\
         <socket_parent>..</socket_parent><translation>0.02 -0.1 0.03</translation>\
         <orientation>0.3 -0.5 1.1</orientation></PhysicalOffsetFrame></components>\
         <mass>1</mass><mass_center>0.1 -0.3 0.05</mass_center>\
         <inertia>0.02 0.01 0.025 0.001 -0.002 0.0015</inertia></Body>\n"
    )
}

/// Coordinates named `names`, each with `flags` (e.g. `<locked>true</locked>`).
fn coords(names: &[&str], flags: &str) -> String {
    let c: String = names
        .iter()
        .map(|n| {
            format!(
                "<Coordinate name=\"{n}\"><default_value>0.2</default_value>{flags}</Coordinate>"
            )
        })
        .collect();
    format!("<coordinates>{c}</coordinates>")
}

/// A joint of type `ty` from `parent` (a path) to body `child`, its parent frame offset and
/// rotated, with `inner` (coordinates, SpatialTransform) inside.
fn joint(ty: &str, name: &str, parent: &str, child: &str, inner: &str) -> String {
    format!(
        "<{ty} name=\"{name}\"><socket_parent_frame>p</socket_parent_frame>\
         <socket_child_frame>c</socket_child_frame>{inner}<frames>\
         <PhysicalOffsetFrame name=\"p\"><socket_parent>{parent}</socket_parent>\
         <translation>0.1 0.4 -0.2</translation><orientation>0.2 0.1 -0.3</orientation></PhysicalOffsetFrame>\
         <PhysicalOffsetFrame name=\"c\"><socket_parent>/bodyset/{child}</socket_parent>\
         <translation>0 0.25 0</translation><orientation>0 0 0.1</orientation></PhysicalOffsetFrame>\
         </frames></{ty}>\n"
    )
}

/// A TransformAxis `name` about `axis` with `function` of `coord` (empty: none).
fn axis(name: &str, coord: &str, axis: &str, function: &str) -> String {
    format!(
        "<TransformAxis name=\"{name}\"><coordinates>{coord}</coordinates><axis>{axis}</axis>{function}</TransformAxis>"
    )
}

fn linear(slope: f64, intercept: f64) -> String {
    format!("<LinearFunction name=\"function\"><coefficients>{slope} {intercept}</coefficients></LinearFunction>")
}

fn constant(v: f64) -> String {
    format!("<Constant name=\"function\"><value>{v}</value></Constant>")
}

/// A CustomJoint whose six axes are `axes` (rotation1..3, translation1..3 as (coordinate,
/// axis, function)).
fn custom(
    name: &str,
    parent: &str,
    child: &str,
    coord_names: &[&str],
    axes: [(&str, &str, String); 6],
) -> String {
    let names = [
        "rotation1",
        "rotation2",
        "rotation3",
        "translation1",
        "translation2",
        "translation3",
    ];
    let st: String = names
        .iter()
        .zip(axes)
        .map(|(n, (c, a, f))| axis(n, c, a, &f))
        .collect();
    let inner = format!(
        "{}<SpatialTransform>{st}</SpatialTransform>",
        coords(coord_names, "")
    );
    joint("CustomJoint", name, parent, child, &inner)
}

/// A joint of type `ty` (three coordinates x, y, z) from ground to body a.
fn xyz_joint(ty: &str) -> String {
    joint(ty, "ja", "/ground", "a", &coords(&["x", "y", "z"], ""))
}

/// A PinJoint (coordinate q, with `flags`) from body a to body b.
fn pin_b(flags: &str) -> String {
    joint("PinJoint", "jb", "/bodyset/a", "b", &coords(&["q"], flags))
}

/// The IMUs on both bodies' frames.
const IMUS: &str =
    "[[imu]]\nname = \"a\"\nframe = \"a_imu\"\n[[imu]]\nname = \"b\"\nframe = \"b_imu\"\n";

/// Two bodies `a` (on ground) and `b` (on `a`) joined by `ja` and `jb`.
fn two(ja: &str, jb: &str) -> String {
    osim(&(body("a") + &body("b")), &(ja.to_string() + jb), "")
}

/// Asserts two models give the same dynamics and readings at a few states.
fn same_dynamics(m1: &dynamocap_codegen::LoadedModel, m2: &dynamocap_codegen::LoadedModel) {
    assert_eq!(m1.dof(), m2.dof());
    for seed in 0..3 {
        let (q, qd, tau) = state(m1.dof(), seed);
        let (e1, e2) = (eval(m1, &q, &qd, &tau), eval(m2, &q, &qd, &tau));
        assert_close("M", &e1.m, &e2.m, 1e-12);
        assert_close("bias", &e1.bias, &e2.bias, 1e-12);
        assert_close("qdd", &e1.qdd, &e2.qdd, 1e-12);
        assert_close("y", &e1.y, &e2.y, 1e-12);
        check_identities(m1, &q, &qd, &tau);
    }
}

const X: &str = "1 0 0";
const Y: &str = "0 1 0";
const Z: &str = "0 0 1";

fn none(a: &'static str) -> (&'static str, &'static str, String) {
    ("", a, constant(0.0))
}

/// A standard joint (type, name, parent, child) and the axes of its CustomJoint equivalent
/// (rotation1..3, translation1..3: the coordinate that moves it with slope 1, or `""`).
type Equivalent = (
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    [(&'static str, &'static str); 6],
);

/// Gimbal and Universal, Pin and Slider, each on ground and on body a.
#[rustfmt::skip]
const EQUIVALENT: [Equivalent; 4] = [
    ("GimbalJoint", "ja", "/ground", "a", [("x", X), ("y", Y), ("z", Z), ("", X), ("", Y), ("", Z)]),
    ("UniversalJoint", "jb", "/bodyset/a", "b", [("u", X), ("v", Y), ("", Z), ("", X), ("", Y), ("", Z)]),
    ("PinJoint", "ja", "/ground", "a", [("p", Z), ("", Y), ("", X), ("", X), ("", Y), ("", Z)]),
    ("SliderJoint", "jb", "/bodyset/a", "b", [("", X), ("", Y), ("", Z), ("s", X), ("", Y), ("", Z)]),
];

/// [`EQUIVALENT`]`[k]` as the standard joint and as its CustomJoint.
fn equivalent(k: usize) -> (String, String) {
    let (ty, name, parent, child, axes) = EQUIVALENT[k];
    let names: Vec<&str> = axes.iter().map(|a| a.0).filter(|c| !c.is_empty()).collect();
    let functions = axes.map(|(c, a)| match c {
        "" => none(a),
        c => (c, a, linear(1.0, 0.0)),
    });
    let standard = joint(ty, name, parent, child, &coords(&names, ""));
    (standard, custom(name, parent, child, &names, functions))
}

#[test]
fn standard_joints_equal_their_custom_joint() {
    let [(gimbal, gimbal_c), (universal, universal_c), (pin, pin_c), (slider, slider_c)] =
        [0, 1, 2, 3].map(equivalent);
    for (ja, jb, ja_c, jb_c) in [
        (&gimbal, &universal, &gimbal_c, &universal_c),
        (&pin, &slider, &pin_c, &slider_c),
    ] {
        let m1 = load_ok(&toml(IMUS), &two(ja, jb));
        let m2 = load_ok(&toml(IMUS), &two(ja_c, jb_c));
        same_dynamics(&m1, &m2);
    }
    let m = load_ok(&toml(IMUS), &two(&gimbal, &universal));
    assert_eq!(m.joint_names(), ["x", "y", "z", "u", "v"]);
    let links: Vec<&str> = m.joint_info.iter().map(|j| j.child_link.as_str()).collect();
    assert_eq!(links, ["ja:x", "ja:y", "a", "jb:u", "b"]);
}

#[test]
fn slope_minus_one_and_intercepts_are_fixed_rotations_and_flipped_axes() {
    // rotation1 = 0.4 - p about z (written 0 0 2), rotation3 = 0.3 about x, translation2 = 0.05
    let shifted = custom(
        "ja",
        "/ground",
        "a",
        &["p"],
        [
            ("p", "0 0 2", linear(-1.0, 0.4)),
            none(Y),
            ("", X, constant(0.3)),
            none(X),
            ("", Y, constant(0.05)),
            none(Z),
        ],
    );
    let imu = "[[imu]]\nname = \"o\"\nlink = \"a\"\nxyz = [0.0, 0.0, 0.0]\n";
    let m = load_ok(&toml(imu), &osim(&body("a"), &shifted, ""));
    assert_eq!(m.joints[0].axis.0, [0.0, 0.0, -1.0]);
    // body a's rotation in ground: R_ground_p Rz(0.4 - p) Rx(0.3) R_a_c^T, read through a
    // resting accelerometer at its origin: R^T (0, 9.81, 0)
    let rot = |a: [f64; 3], t: f64| Mat3::axis_angle(&Vec3(a), t.sin(), t.cos());
    let xyz = |a: f64, b: f64, c: f64| {
        rot([1.0, 0.0, 0.0], a)
            .mul_mat(&rot([0.0, 1.0, 0.0], b))
            .mul_mat(&rot([0.0, 0.0, 1.0], c))
    };
    let mut h = HostModel::<f64>::from_loaded(&m);
    for p in [-0.7, 0.0, 1.3] {
        let r = xyz(0.2, 0.1, -0.3)
            .mul_mat(&rot([0.0, 0.0, 1.0], 0.4 - p))
            .mul_mat(&rot([1.0, 0.0, 0.0], 0.3))
            .mul_mat(&xyz(0.0, 0.0, 0.1).transpose());
        let want = r.transpose().mul_vec(&Vec3([0.0, 9.81, 0.0]));
        let mut y = [0.0; 6];
        h.sensors(&[p], &[0.0], &[0.0], &mut y).unwrap();
        assert_close("acc at rest", &y[3..], &want.0, 1e-12);
    }
    let (q, qd, tau) = state(1, 7);
    check_identities(&m, &q, &qd, &tau);
}

#[test]
fn held_coordinates_merge_like_locked_joints() {
    let ja = joint("PinJoint", "ja", "/ground", "a", &coords(&["p"], ""));
    let locked = pin_b("<locked>true</locked>");
    let prescribed = pin_b(
        "<prescribed>true</prescribed><prescribed_function><Constant><value>0.2</value>\
         </Constant></prescribed_function>",
    );
    let free = pin_b("");
    let a = load_ok(&toml(IMUS), &two(&ja, &locked));
    let b = load_ok(&toml(IMUS), &two(&ja, &prescribed));
    let c = load_ok(
        &toml(&format!("{IMUS}[locked]\nq = 0.2\n")),
        &two(&ja, &free),
    );
    for m in [&a, &b, &c] {
        assert_eq!(m.joint_names(), ["p"]);
        assert_eq!(m.locked, [("q".to_string(), 0.2)]);
        assert_eq!(m.joint_info[0].merged_links, ["b"]);
    }
    same_dynamics(&a, &b);
    same_dynamics(&a, &c);
    let e = load_err(&toml("[locked]\nnope = 0.0\n"), &two(&ja, &free));
    assert_mentions(&e, &["[locked]", "\"nope\""]);
    let timed = prescribed.replace(
        "<Constant><value>0.2</value></Constant>",
        "<Sine><amplitude>1</amplitude></Sine>",
    );
    let e = load_err(&toml(""), &two(&ja, &timed));
    assert_mentions(
        &e,
        &[
            "<Sine>",
            "(line ",
            "function of time is not supported",
            "lock it",
        ],
    );
}

#[test]
fn locked_free_joint_is_a_fixed_base_and_an_unlocked_one_is_refused() {
    let locked = joint(
        "FreeJoint",
        "ja",
        "/ground",
        "a",
        &coords(
            &["r1", "r2", "r3", "t1", "t2", "t3"],
            "<locked>true</locked>",
        ),
    );
    let b = pin_b("");
    let m = load_ok(&toml(IMUS), &two(&locked, &b));
    assert_eq!(m.joint_names(), ["q"]);
    assert_eq!(m.root_merged_links, ["a"]);
    assert_eq!(m.locked.len(), 6);
    let free = locked.replacen("<locked>true</locked>", "", 1);
    let e = load_err(&toml(""), &two(&free, &b));
    assert_mentions(
        &e,
        &[
            "<Coordinate name=\"r1\"> of /jointset/ja",
            "(line ",
            "floating base is not supported",
            "lock all six",
        ],
    );
}

#[test]
fn ball_joint_is_euler_angles_with_a_warning() {
    let ball = xyz_joint("BallJoint");
    let gimbal = xyz_joint("GimbalJoint");
    let b = pin_b("");
    let m = load_ok(&toml(IMUS), &two(&ball, &b));
    same_dynamics(&m, &load_ok(&toml(IMUS), &two(&gimbal, &b)));
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("BallJoint") && w.contains("angular velocity")),
        "{:?}",
        m.warnings
    );
    let e = load_strict(&toml(IMUS), &two(&ball, &b))
        .unwrap_err()
        .to_string();
    assert_mentions(&e, &["BallJoint", "--strict"]);
}

#[test]
fn imus_on_frames_and_bodies_and_markers_from_the_marker_set() {
    let ja = joint("PinJoint", "ja", "/ground", "a", &coords(&["p"], ""));
    let jb = pin_b("");
    let markers = "<MarkerSet name=\"markerset\"><objects><Marker name=\"M1\">\
        <socket_parent_frame>/bodyset/b</socket_parent_frame><location>0.01 0.02 0.03</location>\
        </Marker></objects></MarkerSet>\n";
    let text = osim(&(body("a") + &body("b")), &(ja.clone() + &jb), markers);
    // the frame b_imu: translation (0.02, -0.1, 0.03), XYZ angles (0.3, -0.5, 1.1), as model.toml's link + xyz + rotation
    let by_link = "[[imu]]\nname = \"b\"\nlink = \"b\"\nxyz = [0.02, -0.1, 0.03]\n\
        rotation = [[0.39806804630419473, -0.7821080382182704, -0.479425538604203],\
        [0.7871374417857042, 0.5596031262976837, -0.2593433800522308],\
        [0.4711225724274083, -0.274137479364328, 0.8383866435942036]]\n\
        [[marker]]\nname = \"M1\"\nlink = \"b\"\nxyz = [0.01, 0.02, 0.03]\n";
    let by_frame =
        "[[imu]]\nname = \"b\"\nframe = \"/bodyset/b/b_imu\"\n[[marker]]\nname = \"M1\"\n";
    let m1 = load_ok(&toml(by_link), &text);
    let m2 = load_ok(&toml(by_frame), &text);
    same_dynamics(&m1, &m2);
    assert_eq!(m2.imu_info[0].body_link, "b");
    let e = load_err(&toml("[[imu]]\nname = \"x\"\nframe = \"nope\"\n"), &text);
    assert_mentions(&e, &["imu \"x\"", "frame \"nope\" is not a frame"]);
    let e = load_err(&toml("[[imu]]\nname = \"x\"\nframe = \"c\"\n"), &text);
    assert_mentions(&e, &["ambiguous", "/jointset/ja/c", "/jointset/jb/c"]);
    let e = load_err(&toml("[[marker]]\nname = \"M2\"\n"), &text);
    assert_mentions(&e, &["marker \"M2\"", "MarkerSet has no marker"]);
    let e = load_err(&toml("[[imu]]\nname = \"x\"\nlink = \"b\"\n"), &text);
    assert_mentions(&e, &["imu \"x\"", "needs xyz"]);
}

#[test]
fn gravity_comes_from_the_osim_and_model_toml_is_checked_against_it() {
    let ja = joint("PinJoint", "ja", "/ground", "a", &coords(&["p"], ""));
    let text = osim(&body("a"), &ja, "");
    assert_eq!(load_ok(&toml(""), &text).gravity, [0.0, -9.81, 0.0]);
    let m = load_ok(&toml("gravity = [0.0, 0.0, -9.81]"), &text);
    assert_eq!(m.gravity, [0.0, 0.0, -9.81]);
    assert!(m
        .warnings
        .iter()
        .any(|w| w.contains("differs from the .osim's <gravity>")));
    assert!(load_ok(&toml("gravity = [0.0, -9.81, 0.0]"), &text)
        .warnings
        .is_empty());
}

#[test]
fn model_toml_names_exactly_one_model_file() {
    let text = osim(
        &body("a"),
        &joint("PinJoint", "ja", "/ground", "a", &coords(&["p"], "")),
        "",
    );
    assert_mentions(
        &load_err("urdf = \"m.urdf\"\nosim = \"m.osim\"\n", &text),
        &["urdf or osim, not both"],
    );
    assert_mentions(
        &load_err("gravity = [0.0, 0.0, -9.81]\n", &text),
        &["`osim = \"model.osim\"`"],
    );
}

/// Asserts the `.osim` `text` is refused with a message mentioning `parts` and a line.
fn refused(text: &str, parts: &[&str]) {
    let e = load(&toml(""), text).map(|m| m.dof()).expect_err("refused");
    let e = e.to_string();
    assert_mentions(&e, parts);
    assert_mentions(&e, &["m.osim", "(line "]);
}

#[test]
fn refused_features_name_the_element_and_what_to_do() {
    let jb = pin_b("");
    let spline = "<SimmSpline name=\"function\"><x>0 1</x><y>0 1</y></SimmSpline>".to_string();
    // a CustomJoint of coordinate p on ground: rotation1, rotation2 and translation1 as given
    type Axis = (&'static str, &'static str, String);
    let custom_a = |r1: Axis, r2: Axis, t1: Axis| {
        let ja = custom(
            "ja",
            "/ground",
            "a",
            &["p"],
            [r1, r2, none(X), t1, none(Y), none(Z)],
        );
        two(&ja, &jb)
    };
    let one = || linear(1.0, 0.0);
    refused(
        &custom_a(("p", Z, one()), none(Y), ("p2", X, spline.clone())),
        &[
            "<SimmSpline name=\"function\"> of /jointset/ja/translation1",
            "SimmSpline transform function is not supported",
            "Constant",
        ],
    );
    // a slope other than +-1, and one coordinate on two axes: a coupling, not a refusal
    let m = load(
        &toml(""),
        &custom_a(
            ("p", Z, linear(0.5, 0.0)),
            ("p", Y, linear(-2.0, 0.1)),
            none(X),
        ),
    )
    .expect("slopes load");
    let c = m.coupling.as_ref().expect("a coupling");
    assert_eq!(m.joint_names(), ["p", "q"]);
    assert_eq!(
        (c.coordinate.as_slice(), c.gain.as_slice()),
        (&[0, 0, 1][..], &[0.5, 2.0, 1.0][..])
    );
    refused(
        &custom_a(("p q", Z, one()), none(Y), none(X)),
        &["rotation1", "function of 2 coordinates"],
    );
    let ja = joint("PinJoint", "ja", "/ground", "a", &coords(&["p"], ""));
    let coupler = |f: &str| {
        osim(&(body("a") + &body("b")), &(ja.clone() + &jb), &format!(
            "<ConstraintSet name=\"constraintset\"><objects><CoordinateCouplerConstraint name=\"cc\">\
             <isEnforced>true</isEnforced><coupled_coordinates_function>{f}</coupled_coordinates_function>\
             <independent_coordinate_names>p</independent_coordinate_names>\
             <dependent_coordinate_name>q</dependent_coordinate_name></CoordinateCouplerConstraint>\
             </objects></ConstraintSet>\n"
        ))
    };
    // a linear coupler: q follows p, the state is p alone
    let m = load(&toml(""), &coupler(&linear(2.0, 0.5))).expect("a linear coupler loads");
    assert_eq!(m.joint_names(), ["p"]);
    assert_eq!(
        m.coupling.as_ref().map(|c| c.gain.clone()),
        Some(vec![1.0, 2.0])
    );
    assert_eq!(m.joint_motions(&[0.25]), [0.25, 0.5]);
    assert!(emit_rust(&m, "Coupled")
        .unwrap_err()
        .to_string()
        .contains("run it on the host"));
    refused(
        &coupler(&linear(2.0, 0.0)).replace(
            "<independent_coordinate_names>p<",
            "<independent_coordinate_names>p q2<",
        ),
        &[
            "<CoordinateCouplerConstraint name=\"cc\">",
            "follows 2 coordinates",
            "lock \"q\"",
        ],
    );
    refused(
        &coupler(&linear(2.0, 0.0)).replace(
            "<independent_coordinate_names>p<",
            "<independent_coordinate_names>nothing<",
        ),
        &["\"nothing\" is not a coordinate of the model"],
    );
    refused(
        &coupler(&linear(2.0, 0.0)).replace(
            "<Coordinate name=\"q\">",
            "<Coordinate name=\"q\"><locked>true</locked>",
        ),
        &[
            "\"q\" is locked or prescribed",
            "<isEnforced>false</isEnforced>",
        ],
    );
    let cycle = coupler(&linear(2.0, 0.0)).replace(
        "</objects></ConstraintSet>",
        "<CoordinateCouplerConstraint name=\"back\"><isEnforced>true</isEnforced>\
         <coupled_coordinates_function><LinearFunction><coefficients>1 0</coefficients>\
         </LinearFunction></coupled_coordinates_function>\
         <independent_coordinate_names>q</independent_coordinate_names>\
         <dependent_coordinate_name>p</dependent_coordinate_name></CoordinateCouplerConstraint>\
         </objects></ConstraintSet>",
    );
    refused(&cycle, &["follow itself", "cycle"]);
    refused(
        &coupler(&spline),
        &["non-linear", "SimmSpline", "lock \"q\""],
    );
    assert!(load(
        &toml(""),
        &coupler(&spline).replace("<isEnforced>true", "<isEnforced>false")
    )
    .is_ok());
    let massless = |b: &str| {
        body(b)
            .replace("<mass>1</mass>", "<mass>0</mass>")
            .replace("0.02 0.01 0.025 0.001 -0.002 0.0015", "0 0 0 0 0 0")
    };
    refused(
        &osim(&(massless("a") + &massless("b")), &(ja.clone() + &jb), ""),
        &["<BodySet", "massless", "give the bodies their mass"],
    );
    refused(
        &two(&xyz_joint("PlanarJoint"), &jb),
        &["PlanarJoint is not supported"],
    );
    let reversed = ja.replace("<coordinates>", "<reverse>true</reverse><coordinates>");
    refused(&two(&reversed, &jb), &["reversed joint", "swap"]);
    let twice = joint("PinJoint", "jc", "/ground", "b", &coords(&["r"], ""));
    refused(
        &osim(&(body("a") + &body("b")), &(ja.clone() + &jb + &twice), ""),
        &["<PinJoint name=\"jc\">", "closed loop"],
    );
}

#[test]
fn old_and_foreign_documents_are_refused() {
    refused(
        &osim(&body("a"), "", "").replace("Version=\"40000\"", "Version=\"30000\""),
        &["Version 30000", "save it again"],
    );
    refused(
        "<robot name=\"x\"/>",
        &["<robot name=\"x\">", "not an OpenSim model"],
    );
    refused(
        "<OpenSimDocument Version=\"40000\"><Model",
        &["not a well-formed XML file"],
    );
    refused(
        &osim(&body("a"), "", ""),
        &["<Body name=\"a\">", "child of no joint"],
    );
}

#[test]
fn world_is_a_body_fixed_to_ground() {
    let weld = joint("WeldJoint", "ja", "/ground", "a", "");
    let text = osim(&(body("a") + &body("b")), &(weld + &pin_b("")), "");
    let imus = "[[imu]]\nname = \"b\"\nframe = \"b_imu\"\n";
    let on_ground = load_ok(&toml(imus), &text);
    let on_a = load_ok(&toml(&format!("world = \"a\"\n{imus}")), &text);
    assert_eq!(on_a.root_link, "a");
    assert_eq!(on_a.root_merged_links, ["ground"]);
    // the same motion in another world frame: the same mass matrix, gravity turned with it
    let (q, qd, tau) = state(1, 3);
    let (g, a) = (eval(&on_ground, &q, &qd, &tau), eval(&on_a, &q, &qd, &tau));
    assert_close("M", &a.m, &g.m, 1e-12);
    assert_close("bias", &a.bias, &g.bias, 1e-12);
    assert_close("imu", &a.y, &g.y, 1e-12);
    // body a in ground: the weld's parent frame (XYZ angles 0.2, 0.1, -0.3) times the inverse
    // of its child frame on a (z angle 0.1)
    let rot = |a: [f64; 3], t: f64| Mat3::axis_angle(&Vec3(a), t.sin(), t.cos());
    let r_ground_a = rot([1.0, 0.0, 0.0], 0.2)
        .mul_mat(&rot([0.0, 1.0, 0.0], 0.1))
        .mul_mat(&rot([0.0, 0.0, 1.0], -0.3))
        .mul_mat(&rot([0.0, 0.0, 1.0], -0.1));
    let g = r_ground_a.transpose().mul_vec(&Vec3([0.0, -9.81, 0.0]));
    assert_close("gravity in a", &on_a.gravity, &g.0, 1e-14);
    let e = load_err(&toml("world = \"b\""), &text);
    assert_mentions(&e, &["world = \"b\"", "the body moves"]);
    let e = load_err(&toml("world = \"nope\""), &text);
    assert_mentions(&e, &["world = \"nope\"", "not a body"]);
    let urdf = "<robot name=\"r\"><link name=\"l\"/></robot>";
    let e = load_err("urdf = \"m.urdf\"\nworld = \"l\"\n", urdf);
    assert_mentions(&e, &["world names an .osim body"]);
}
