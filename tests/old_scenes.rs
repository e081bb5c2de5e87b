//! Scene files older than version 2.0.0, read as Mitsuba 3.9.1 reads them: each object's
//! property names upgraded (camelCase to snake_case, a diffuse BSDF's `diffuse_reflectance` to
//! `reflectance`, `uoffset`/`voffset`/`uscale`/`vscale` to `to_uv`), versions read as Mitsuba
//! reads them, and errors in an upgraded file naming the name as written.
//!
//! Most checks load an old file and the 2.x file a person would write for it by hand, and
//! require the same scene (its whole `Debug` form, notes aside).

mod common;

use std::path::Path;

use refray::scene::xml::{load_file, load_str};
use refray::scene::{Scene, SceneError, SceneErrorKind as Kind};

/// A scene of the given version around `body` (line 1 is the `<scene>`; `body` starts on line 2).
fn versioned(version: &str, body: &str) -> String {
    format!("<scene version=\"{version}\">\n{body}\n</scene>\n")
}

fn try_load(text: &str) -> Result<Scene, SceneError> {
    load_str(
        text,
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .as_path(),
        "t.xml",
        &[],
    )
}

fn load(text: &str) -> Scene {
    try_load(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn fail(text: &str) -> SceneError {
    match try_load(text) {
        Ok(_) => panic!("the scene loaded, but should not have:\n{text}"),
        Err(e) => e,
    }
}

/// The scene without its notes (which say what the loader did, and differ by version).
fn shape_of(mut s: Scene) -> String {
    s.notes.clear();
    // What was read (bytes, lookups) differs with the spelling.
    s.loaded = Default::default();
    format!("{s:?}")
}

/// `old` (a body in a version `version` file) loads as `new` (the same body written for 3.0.0).
#[track_caller]
fn same_as_3x(version: &str, old: &str, new: &str) {
    let a = shape_of(load(&versioned(version, old)));
    let b = shape_of(load(&versioned("3.0.0", new)));
    assert!(
        a == b,
        "the {version} file\n{old}\ndoes not load as the 3.0.0 file\n{new}"
    );
}

/// Asserts the kind, line and that the message holds every one of `needles`.
#[track_caller]
fn check(e: &SceneError, kind: Kind, line: u32, needles: &[&str]) {
    assert_eq!(e.kind, kind, "{e}");
    assert_eq!(e.line, line, "{e}");
    assert_eq!(e.file, "t.xml", "{e}");
    for n in needles {
        assert!(e.to_string().contains(n), "lacks {n:?}: {e}");
    }
}

const SENSOR_OLD: &str = r#"<sensor type="perspective">
    <float name="fov" value="40"/>
    <string name="fovAxis" value="y"/>
    <float name="nearClip" value="0.05"/>
    <transform name="toWorld"><lookat origin="0, 1, 4" target="0, 0.5, 0" up="0, 1, 0"/></transform>
    <sampler type="stratified"><integer name="sampleCount" value="9"/></sampler>
    <film type="hdrfilm">
        <integer name="width" value="40"/><integer name="height" value="30"/>
        <string name="componentFormat" value="float32"/>
        <rfilter type="box"/>
    </film>
</sensor>"#;

const SENSOR_NEW: &str = r#"<sensor type="perspective">
    <float name="fov" value="40"/>
    <string name="fov_axis" value="y"/>
    <float name="near_clip" value="0.05"/>
    <transform name="to_world"><lookat origin="0, 1, 4" target="0, 0.5, 0" up="0, 1, 0"/></transform>
    <sampler type="stratified"><integer name="sample_count" value="9"/></sampler>
    <film type="hdrfilm">
        <integer name="width" value="40"/><integer name="height" value="30"/>
        <string name="component_format" value="float32"/>
        <rfilter type="box"/>
    </film>
</sensor>"#;

/// An old scene's camelCase names (sensor, sampler, film, integrator, BSDFs, lights, shapes,
/// textures) read as their snake_case names.
#[test]
fn camel_case_names_are_read_as_snake_case() {
    let old = format!(
        r#"<integrator type="whitted"><integer name="maxDepth" value="3"/></integrator>
{SENSOR_OLD}
<emitter type="spot">
    <transform name="toWorld"><lookat origin="0, 3, 0" target="0, 0, 0" up="0, 0, 1"/></transform>
    <float name="cutoffAngle" value="30"/><float name="beamWidth" value="20"/>
    <rgb name="intensity" value="5"/>
</emitter>
<shape type="sphere">
    <transform name="toWorld"><translate x="0.5"/></transform>
    <bsdf type="dielectric"><float name="intIOR" value="1.7"/><string name="extIOR" value="water"/></bsdf>
</shape>
<shape type="sphere">
    <point name="center" x="-1" y="0" z="0"/>
    <bsdf type="conductor"><string name="material" value="Cu"/><rgb name="specularReflectance" value="0.8"/></bsdf>
</shape>
<shape type="rectangle">
    <bsdf type="plastic"><float name="intIOR" value="1.6"/><rgb name="diffuseReflectance" value="0.2, 0.3, 0.4"/></bsdf>
</shape>
<shape type="rectangle">
    <transform name="toWorld"><translate z="-1"/></transform>
    <bsdf type="diffuse"><texture type="bitmap" name="reflectance">
        <string name="filename" value="textures/tiles.png"/>
        <string name="wrapMode" value="mirror"/><string name="filterType" value="nearest"/>
    </texture></bsdf>
</shape>"#
    );
    let new = format!(
        r#"<integrator type="whitted"><integer name="max_depth" value="3"/></integrator>
{SENSOR_NEW}
<emitter type="spot">
    <transform name="to_world"><lookat origin="0, 3, 0" target="0, 0, 0" up="0, 0, 1"/></transform>
    <float name="cutoff_angle" value="30"/><float name="beam_width" value="20"/>
    <rgb name="intensity" value="5"/>
</emitter>
<shape type="sphere">
    <transform name="to_world"><translate x="0.5"/></transform>
    <bsdf type="dielectric"><float name="int_ior" value="1.7"/><string name="ext_ior" value="water"/></bsdf>
</shape>
<shape type="sphere">
    <point name="center" x="-1" y="0" z="0"/>
    <bsdf type="conductor"><string name="material" value="Cu"/><rgb name="specular_reflectance" value="0.8"/></bsdf>
</shape>
<shape type="rectangle">
    <bsdf type="plastic"><float name="int_ior" value="1.6"/><rgb name="diffuse_reflectance" value="0.2, 0.3, 0.4"/></bsdf>
</shape>
<shape type="rectangle">
    <transform name="to_world"><translate z="-1"/></transform>
    <bsdf type="diffuse"><texture type="bitmap" name="reflectance">
        <string name="filename" value="textures/tiles.png"/>
        <string name="wrap_mode" value="mirror"/><string name="filter_type" value="nearest"/>
    </texture></bsdf>
</shape>"#
    );
    for version in ["0.6.0", "0.5.0", "0.4.4", "1.0.0", "1.9.99"] {
        same_as_3x(version, &old, &new);
    }
    // The camelCase file is not what a 2.x or 3.x file may say: there nothing is renamed.
    for version in ["2.0.0", "3.0.0", "3.6.0"] {
        let e = fail(&versioned(version, &old));
        assert_eq!(e.kind, Kind::UnknownProperty, "{e}");
        assert!(
            e.message.contains("unknown property \"componentFormat\""),
            "{e}"
        );
    }
}

/// [`ROOM`] without its integrator (on two lines).
macro_rules! room_without_integrator {
    () => {
        r#"<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film></sensor>
<emitter type="point"><point name="position" x="0" y="2" z="2"/><rgb name="intensity" value="3"/></emitter>"#
    };
}

/// The integrator and sensor of the room every test uses, as 3.0.0 names them (valid in an old
/// file too: snake_case names are their own upgrade).
const ROOM: &str = concat!(
    "<integrator type=\"whitted\"/>\n",
    room_without_integrator!()
);

/// A diffuse BSDF's `diffuse_reflectance` (as written, or upgraded from `diffuseReflectance`)
/// becomes `reflectance`: a colour, a nested texture and a `<ref>`; no other BSDF's.
#[test]
fn diffuse_reflectance_becomes_reflectance_for_diffuse_only() {
    let body = |bsdf: &str| {
        format!(
            r#"{ROOM}
<texture type="checkerboard" id="checks"><rgb name="color0" value="0.9"/></texture>
<shape type="rectangle">{bsdf}</shape>"#
        )
    };
    let cases = [
        (
            r#"<bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.1, 0.2, 0.3"/></bsdf>"#,
            r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.2, 0.3"/></bsdf>"#,
        ),
        (
            r#"<bsdf type="diffuse"><rgb name="diffuse_reflectance" value="0.1, 0.2, 0.3"/></bsdf>"#,
            r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.2, 0.3"/></bsdf>"#,
        ),
        (
            r#"<bsdf type="diffuse"><texture type="checkerboard" name="diffuseReflectance"/></bsdf>"#,
            r#"<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf>"#,
        ),
        (
            r#"<bsdf type="diffuse"><ref name="diffuseReflectance" id="checks"/></bsdf>"#,
            r#"<bsdf type="diffuse"><ref name="reflectance" id="checks"/></bsdf>"#,
        ),
        (
            r#"<bsdf type="twosided"><bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.4"/></bsdf></bsdf>"#,
            r#"<bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf></bsdf>"#,
        ),
    ];
    for (old, new) in cases {
        for version in ["0.6.0", "1.0.0"] {
            same_as_3x(version, &body(old), &body(new));
        }
    }
    // A diffuse BSDF that has both keeps the old one, and refuses it as Mitsuba does.
    let e = fail(&versioned(
        "0.6.0",
        &body(
            r#"<bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.1"/>
<rgb name="reflectance" value="0.2"/></bsdf>"#,
        ),
    ));
    check(
        &e,
        Kind::UnknownProperty,
        6,
        &["unknown property \"diffuseReflectance (diffuse_reflectance)\""],
    );
}

/// `uoffset`, `voffset`, `uscale`, `vscale` (floats or integers, each optional) make the
/// transform `to_uv` that offsets first and scales after, on a checkerboard and a bitmap.
#[test]
fn uv_offset_and_scale_become_to_uv_offset_first() {
    let body = |texture: &str| {
        format!(
            r#"{ROOM}
<shape type="rectangle"><bsdf type="diffuse">{texture}</bsdf></shape>"#
        )
    };
    let cases = [
        (
            r#"<float name="uoffset" value="0.1"/><float name="uscale" value="4"/><integer name="vscale" value="3"/>"#,
            r#"<transform name="to_uv"><translate x="0.1"/><scale x="4" y="3"/></transform>"#,
        ),
        (
            r#"<float name="voffset" value="-0.3"/>"#,
            r#"<transform name="to_uv"><translate y="-0.3"/></transform>"#,
        ),
        (
            r#"<float name="vscale" value="2"/><float name="uoffset" value="0.25"/><float name="voffset" value="0.5"/><float name="uscale" value="0.5"/>"#,
            r#"<transform name="to_uv"><translate x="0.25" y="0.5"/><scale x="0.5" y="2"/></transform>"#,
        ),
        (
            r#"<integer name="uscale" value="1"/>"#,
            r#"<transform name="to_uv"><scale value="1"/></transform>"#,
        ),
    ];
    for (old, new) in cases {
        for (kind, extra) in [
            ("checkerboard", ""),
            (
                "bitmap",
                r#"<string name="filename" value="textures/tiles.png"/>"#,
            ),
        ] {
            let texture = |uv: &str| {
                format!(r#"<texture type="{kind}" name="reflectance">{extra}{uv}</texture>"#)
            };
            for version in ["0.6.0", "1.0.0"] {
                same_as_3x(version, &body(&texture(old)), &body(&texture(new)));
            }
        }
    }
    // The order matters: scaled first, the checks would be elsewhere.
    let a = shape_of(load(&versioned(
        "0.6.0",
        &body(
            r#"<texture type="checkerboard" name="reflectance"><float name="uoffset" value="0.1"/><float name="uscale" value="4"/></texture>"#,
        ),
    )));
    let b = shape_of(load(&versioned(
        "3.0.0",
        &body(
            r#"<texture type="checkerboard" name="reflectance"><transform name="to_uv"><scale x="4"/><translate x="0.1"/></transform></texture>"#,
        ),
    )));
    assert_ne!(a, b);
}

/// What the uv upgrade refuses, as Mitsuba does: a value that is no number, a `to_uv` beside
/// the old names, and the result on an object that reads no `to_uv`.
#[test]
fn uv_upgrade_refusals_name_the_old_names() {
    let body = |inner: &str| {
        format!(
            "{ROOM}\n<shape type=\"rectangle\"><bsdf type=\"diffuse\">\n{inner}\n</bsdf></shape>"
        )
    };
    let e = fail(&versioned(
        "0.6.0",
        &body(
            r#"<texture type="checkerboard" name="reflectance"><string name="uoffset" value="0.1"/></texture>"#,
        ),
    ));
    check(
        &e,
        Kind::InvalidValue,
        6,
        &["\"uoffset\" must be a number", "not a <string>", "to_uv"],
    );
    let e = fail(&versioned(
        "0.6.0",
        &body(
            r#"<texture type="checkerboard" name="reflectance"><float name="uscale" value="2"/>
<transform name="to_uv"><scale value="2"/></transform></texture>"#,
        ),
    ));
    check(
        &e,
        Kind::InvalidValue,
        7,
        &["\"to_uv\" is given twice", "uscale"],
    );
    // A diffuse BSDF reads no to_uv: the upgraded names are refused as what they were.
    let e = fail(&versioned(
        "0.6.0",
        &body(r#"<float name="uoffset" value="0.5"/><float name="vscale" value="2"/>"#),
    ));
    check(
        &e,
        Kind::UnknownProperty,
        6,
        &[
            "unknown property \"uoffset, vscale (to_uv)\"",
            "name=\"uoffset\"",
        ],
    );
}

/// Errors in an upgraded file name the file, the line and the name as written, with the name
/// it was upgraded to.
#[test]
fn errors_name_the_name_as_written() {
    let e = fail(&versioned(
        "0.6.0",
        &format!(
            "{ROOM}\n<shape type=\"sphere\"><bsdf type=\"dielectric\">\n<rgb name=\"intIOR\" value=\"1.5\"/></bsdf></shape>"
        ),
    ));
    check(
        &e,
        Kind::InvalidValue,
        6,
        &[
            "t.xml:6:",
            "\"intIOR (int_ior)\" must be",
            "not a <rgb>",
            "name=\"intIOR\"",
        ],
    );
    let e = fail(&versioned(
        "0.6.0",
        &format!(
            "{ROOM}\n<shape type=\"sphere\"><bsdf type=\"diffuse\">\n<float name=\"roughnessValue\" value=\"1\"/></bsdf></shape>"
        ),
    ));
    check(
        &e,
        Kind::UnknownProperty,
        6,
        &["unknown property \"roughnessValue (roughness_value)\""],
    );
    // A leading capital is kept (Mitsuba converts only after a lowercase letter).
    let e = fail(&versioned(
        "0.6.0",
        "<integrator type=\"whitted\"><integer name=\"MaxDepth\" value=\"2\"/></integrator>",
    ));
    check(&e, Kind::UnknownProperty, 2, &["\"MaxDepth (Max_depth)\""]);
    // A digit is not lowercase: `sample2Count` is not converted.
    let e = fail(&versioned(
        "0.6.0",
        "<integrator type=\"whitted\"/><sensor type=\"perspective\"><sampler type=\"independent\">\n<integer name=\"sample2Count\" value=\"2\"/></sampler></sensor>",
    ));
    check(
        &e,
        Kind::UnknownProperty,
        3,
        &["unknown property \"sample2Count\""],
    );
    // Both spellings: the camelCase one is not renamed over the other, and is refused.
    let e = fail(&versioned(
        "0.6.0",
        &format!(
            "{ROOM}\n<shape type=\"sphere\"><bsdf type=\"dielectric\"><float name=\"int_ior\" value=\"1.5\"/>\n<float name=\"intIOR\" value=\"1.5\"/></bsdf></shape>"
        ),
    ));
    check(
        &e,
        Kind::UnknownProperty,
        6,
        &["unknown property \"intIOR\""],
    );
    // A property given twice is refused by the name as written, before any upgrade.
    let e = fail(&versioned(
        "0.6.0",
        &format!(
            "{ROOM}\n<shape type=\"sphere\"><bsdf type=\"dielectric\"><float name=\"intIOR\" value=\"1.5\"/>\n<float name=\"intIOR\" value=\"1.5\"/></bsdf></shape>"
        ),
    ));
    check(
        &e,
        Kind::InvalidValue,
        6,
        &["\"intIOR\" was specified multiple times"],
    );
}

/// An old scene lit by an area light is refused for the area light, not for its version.
#[test]
fn old_area_light_is_refused_for_the_area_light() {
    let e = fail(&versioned(
        "0.5.0",
        r#"<integrator type="whitted"><integer name="maxDepth" value="4"/></integrator>
<sensor type="perspective"><transform name="toWorld"><translate z="3"/></transform>
<film type="hdrfilm"><rfilter type="box"/></film></sensor>
<shape type="sphere"><bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.5"/></bsdf></shape>
<shape type="rectangle"><transform name="toWorld"><translate y="2"/></transform>
<emitter type="area"><rgb name="radiance" value="10"/></emitter></shape>"#,
    ));
    check(
        &e,
        Kind::Unsupported,
        7,
        &["an area light's radiance", "<emitter type=\"area\">"],
    );
    assert!(!e.message.contains("version"), "{e}");
}

/// Versions as Mitsuba 3.9.1 reads them: three numbers split at periods and spaces (empty
/// parts dropped), each read up to its first non-digit; below 2.0.0 upgraded, any other read
/// as it is (4.x and later too); anything else refused, saying what is wrong.
#[test]
fn versions_are_read_as_mitsuba_reads_them() {
    let old = concat!(
        "<integrator type=\"whitted\"><integer name=\"maxDepth\" value=\"2\"/></integrator>\n",
        room_without_integrator!()
    );
    let new = concat!(
        "<integrator type=\"whitted\"><integer name=\"max_depth\" value=\"2\"/></integrator>\n",
        room_without_integrator!()
    );
    let upgraded = [
        "0.6.0",
        "0.5.0",
        "1.0.0",
        "1.9.99",
        "+1.0.0",
        " 0.5.0",
        "1.0.0x",
        "0 6 0",
        "4294967297.0.0",
    ];
    for v in upgraded {
        let s = load(&versioned(v, old));
        assert_eq!(s.max_depth, load(&versioned("3.0.0", new)).max_depth);
        assert!(
            s.notes.iter().any(|n| n.contains("older than 2.0.0")),
            "{v}: {:?}",
            s.notes
        );
    }
    let as_is = [
        "2.0.0", "3.0.0", "3.9.1", "4.0.0", "99.1.2", "3 0 0", "3..0.0", "3.0.0a", "-1.0.0",
    ];
    for v in as_is {
        let e = fail(&versioned(v, old));
        check(
            &e,
            Kind::UnknownProperty,
            2,
            &["unknown property \"maxDepth\""],
        );
    }
    let s = load(&versioned("4.0.0", ROOM));
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("newer than Mitsuba 3.9.1")),
        "{:?}",
        s.notes
    );
    let s = load(&versioned("3.0.0a", ROOM));
    assert!(
        s.notes.iter().any(|n| n.contains("read as 3.0.0")),
        "{:?}",
        s.notes
    );
    let s = load(&versioned("3.0.0", ROOM));
    assert!(s.notes.is_empty(), "{:?}", s.notes);
    for (v, why) in [
        ("2.0", "it has 2 parts"),
        ("3", "it has 1 part;"),
        ("3.0.0.0", "it has 4 parts"),
        ("", "it has 0 parts"),
        ("a.b.c", "\"a\" is not a number"),
        ("3.x.0", "\"x\" is not a number"),
        ("3.0.99999999999999999999", "does not fit in 64 bits"),
    ] {
        let e = fail(&versioned(v, ROOM));
        check(
            &e,
            Kind::InvalidValue,
            1,
            &["invalid version number", why, "three numbers"],
        );
        assert!(!e.message.contains("camelCase"), "{e}");
    }
}

/// Each file is upgraded by its own version: an old file included from a 3.0.0 one, and a
/// 3.0.0 file included from an old one.
#[test]
fn includes_are_upgraded_by_their_own_version() {
    let dir = common::scratch_dir("old-includes");
    std::fs::write(
        dir.join("old.xml"),
        "<scene version=\"0.6.0\"><shape type=\"sphere\"><bsdf type=\"dielectric\"><float name=\"intIOR\" value=\"1.7\"/></bsdf></shape></scene>",
    )
    .unwrap();
    std::fs::write(
        dir.join("new.xml"),
        "<scene version=\"3.0.0\"><shape type=\"sphere\"><bsdf type=\"dielectric\"><float name=\"int_ior\" value=\"1.7\"/></bsdf></shape></scene>",
    )
    .unwrap();
    std::fs::write(
        dir.join("new-camel.xml"),
        "<scene version=\"3.0.0\">\n<shape type=\"sphere\"><bsdf type=\"dielectric\"><float name=\"intIOR\" value=\"1.7\"/></bsdf></shape></scene>",
    )
    .unwrap();
    let outer = |version: &str, inc: &str| {
        format!("<scene version=\"{version}\">{ROOM}<include filename=\"{inc}\"/></scene>")
    };
    let write_load = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        load_file(&path, &[])
    };
    let a = shape_of(write_load("a.xml", outer("3.0.0", "old.xml")).unwrap());
    let b = shape_of(write_load("b.xml", outer("0.6.0", "new.xml")).unwrap());
    let c = shape_of(write_load("c.xml", outer("3.0.0", "new.xml")).unwrap());
    assert_eq!(a, c);
    assert_eq!(b, c);
    // A 3.0.0 file is not upgraded because the file including it is old.
    let e = write_load("d.xml", outer("0.6.0", "new-camel.xml")).unwrap_err();
    assert!(e.file.ends_with("new-camel.xml"), "{e}");
    assert_eq!(e.line, 2, "{e}");
    assert!(e.message.contains("unknown property \"intIOR\""), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Element names are not upgraded (Mitsuba 3.9.1 refuses `<lookAt>`, `<srgb>`, `<blackbody>` in
/// files of every version): each refusal says what to write.
#[test]
fn old_element_names_are_refused_with_their_replacement() {
    let e = fail(&versioned(
        "0.6.0",
        "<integrator type=\"whitted\"/><sensor type=\"perspective\"><transform name=\"toWorld\">\n<lookAt origin=\"0,0,1\" target=\"0,0,0\" up=\"0,1,0\"/></transform></sensor>",
    ));
    check(&e, Kind::Unsupported, 3, &["<lookAt>", "write <lookat>"]);
    let e = fail(&versioned(
        "0.6.0",
        &format!(
            "{ROOM}\n<shape type=\"sphere\"><bsdf type=\"diffuse\">\n<srgb name=\"reflectance\" value=\"#808080\"/></bsdf></shape>"
        ),
    ));
    check(&e, Kind::Unsupported, 6, &["<srgb>", "write <rgb>"]);
    let e = fail(&versioned(
        "0.6.0",
        "<integrator type=\"whitted\"/>\n<emitter type=\"point\"><blackbody name=\"intensity\" temperature=\"3000\"/></emitter>",
    ));
    check(&e, Kind::Unsupported, 3, &["<blackbody>"]);
}

/// The validation scene written as a 0.6.0 file loads, and as its 3.0.0 spelling would.
#[test]
fn old_room_scene_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/old-room.xml");
    let s = load_file(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.max_depth,
        load(&versioned(
            "3.0.0",
            concat!(
                "<integrator type=\"whitted\"><integer name=\"max_depth\" value=\"6\"/></integrator>\n",
                room_without_integrator!()
            )
        ))
        .max_depth
    );
    assert_eq!(s.samples_per_axis, 4);
    assert_eq!(s.lights.len(), 2);
    assert!(
        s.notes.iter().any(|n| n.contains("version 0.6.0 file")),
        "{:?}",
        s.notes
    );
}
