//! Bad scene input: each kind gives its own error, with the file, line, element and message.

mod common;

use std::path::Path;

use refray::scene::xml::{load_file, load_str};
use refray::scene::{SceneError, SceneErrorKind as Kind};

/// A valid scene around `body`, whose first line is line 6 of the file.
fn scene(body: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">
    <integrator type=\"whitted\"/>
    <sensor type=\"perspective\">
        <film type=\"hdrfilm\"><rfilter type=\"box\"/></film>
    </sensor>
{body}
</scene>
"
    )
}

fn fail(text: &str) -> SceneError {
    match load_str(text, Path::new("."), "t.xml", &[]) {
        Ok(_) => panic!("the scene loaded, but should not have:\n{text}"),
        Err(e) => e,
    }
}

/// Asserts the kind, the line and that the message contains `needle`.
#[track_caller]
fn check(e: &SceneError, kind: Kind, line: u32, needle: &str) {
    assert_eq!(e.kind, kind, "{e}");
    assert_eq!(e.line, line, "{e}");
    assert!(e.message.contains(needle), "message lacks {needle:?}: {e}");
    assert_eq!(e.file, "t.xml");
}

fn sensor_scene(sensor_body: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">
<integrator type=\"whitted\"/>
<sensor type=\"perspective\">
{sensor_body}
</sensor>
</scene>"
    )
}

#[test]
fn malformed_xml() {
    let e = fail("<scene version=\"3.0.0\">\n  <shape type=\"sphere\">\n</scene>\n");
    check(&e, Kind::Xml, 3, "malformed XML");
    assert!(e.to_string().starts_with("t.xml:3:"), "{e}");
}

#[test]
fn unknown_bsdf_type() {
    let e = fail(&scene("<bsdf type=\"roughplastic\" id=\"p\"/>"));
    let supported = "refray supports diffuse, twosided, dielectric, conductor, plastic, \
                     thindielectric, blendbsdf, normalmap, bumpmap";
    check(&e, Kind::Unsupported, 6, supported);
    assert_eq!(
        e.to_string(),
        format!(
            "t.xml:6:1: <bsdf type=\"roughplastic\" id=\"p\">: unsupported BSDF type: a rough or \
             measured BSDF's glossy lobe is an integral over directions that no finite set of \
             rays computes exactly; replace it by a smooth BSDF (diffuse, conductor, \
             dielectric, plastic), or render the scene with Mitsuba; {supported}"
        )
    );
}

#[test]
fn area_emitter() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n  <emitter type=\"area\"/>\n</shape>",
    ));
    // Why (an integral Whitted transport with delta lights cannot compute) and what to do.
    check(
        &e,
        Kind::Unsupported,
        7,
        "unsupported emitter type: an area light",
    );
    check(
        &e,
        Kind::Unsupported,
        7,
        "replace it by a point or spot light",
    );
    assert_eq!(e.column, 3);
    assert_eq!(e.element, "<emitter type=\"area\">");
    // An area emitter attached by reference, or at scene level, is refused the same way.
    let e = fail(&scene(
        "<emitter type=\"area\" id=\"a\"/>\n<shape type=\"sphere\"><ref id=\"a\"/></shape>",
    ));
    check(&e, Kind::Unsupported, 6, "an area light's radiance");
    let e = fail(&scene("<emitter type=\"area\"/>"));
    check(&e, Kind::Unsupported, 6, "an area light's radiance");
}

/// A delta light inside a shape is read (`tests/scene_load.rs`); what Mitsuba 3.9.1 does not
/// make a light of is refused, saying what it does.
#[test]
fn emitters_inside_shapes() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n<emitter type=\"point\"/>\n<emitter type=\"spot\"/>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 8, "only a single emitter");
    let e = fail(&scene(
        "<shape type=\"sphere\">\n<emitter type=\"constant\"/>\n</shape>",
    ));
    check(&e, Kind::Unsupported, 7, "not as the scene's environment");
    let e = fail(&scene(
        "<shape type=\"shapegroup\" id=\"g\">\n<shape type=\"sphere\">\n<emitter type=\"point\"/>\n\
         </shape>\n</shape>\n<shape type=\"instance\"><ref id=\"g\"/></shape>",
    ));
    check(&e, Kind::Unsupported, 8, "would light nothing");
    let e = fail(&scene(
        "<emitter type=\"point\" id=\"p\"/>\n<shape type=\"sphere\"><ref id=\"p\"/></shape>",
    ));
    check(&e, Kind::Unsupported, 7, "only when it is written there");
}

/// Each kind of refusal says why in one line and what to do instead.
#[test]
fn refusals_say_why_and_what_to_do() {
    let cases = [
        (
            "<bsdf type=\"roughconductor\"/>",
            "replace it by a smooth BSDF",
        ),
        ("<bsdf type=\"principled\"/>", "glossy lobe"),
        ("<bsdf type=\"mask\"/>", "random pass-through"),
        ("<bsdf type=\"null\"/>", "participating media"),
        ("<medium type=\"homogeneous\"/>", "remove the medium"),
        ("<emitter type=\"sunsky\"/>", "use a directional light"),
        ("<shape type=\"bsplinecurve\"/>", "does not read it yet"),
    ];
    for (body, needle) in cases {
        let e = fail(&scene(body));
        check(&e, Kind::Unsupported, 6, needle);
        assert!(!e.message.contains('\n'), "{e}");
    }
    let e = fail(&scene("").replace("type=\"perspective\"", "type=\"thinlens\""));
    check(&e, Kind::Unsupported, 3, "depth of field");
}

#[test]
fn unknown_rfilter_type() {
    let e = fail(&sensor_scene(
        "<film type=\"hdrfilm\">\n<rfilter type=\"blackmanharris\"/>\n</film>",
    ));
    check(
        &e,
        Kind::Unsupported,
        5,
        "refray supports box, gaussian, tent, mitchell, catmullrom, lanczos",
    );
    assert_eq!(e.element, "<rfilter type=\"blackmanharris\">");
}

#[test]
fn bad_filter_sizes() {
    let film = |f: &str| sensor_scene(&format!("<film type=\"hdrfilm\">\n{f}\n</film>"));
    for (filter, kind, needle) in [
        (
            "<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"0\"/></rfilter>",
            Kind::InvalidValue,
            "stddev must be from 1e-45 (the smallest positive f32) to 8, got 0",
        ),
        (
            "<rfilter type=\"tent\"><float name=\"radius\" value=\"-1\"/></rfilter>",
            Kind::InvalidValue,
            "radius must be from 1e-45 (the smallest positive f32) to 32, got -1",
        ),
        // Positive, but 0 in f32 (Mitsuba's radius would be 0).
        (
            "<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"1e-50\"/></rfilter>",
            Kind::InvalidValue,
            "stddev must be from 1e-45 (the smallest positive f32) to 8, got 1e-50",
        ),
        (
            "<rfilter type=\"tent\"><float name=\"radius\" value=\"5e-46\"/></rfilter>",
            Kind::InvalidValue,
            "radius must be from 1e-45 (the smallest positive f32) to 32, got 5e-46",
        ),
        (
            "<rfilter type=\"tent\"><float name=\"radius\" value=\"1e300\"/></rfilter>",
            Kind::InvalidValue,
            "\"radius\" = 1e300 does not fit in f32",
        ),
        // B and C that fit f32 but whose f32 weights overflow.
        (
            "<rfilter type=\"mitchell\"><float name=\"B\" value=\"1e35\"/></rfilter>",
            Kind::InvalidValue,
            "B must be from -1e30 to 1e30 (beyond, its weights overflow), got 1e35",
        ),
        (
            "<rfilter type=\"mitchell\"><float name=\"C\" value=\"-1e37\"/></rfilter>",
            Kind::InvalidValue,
            "C must be from -1e30 to 1e30 (beyond, its weights overflow), got -1e37",
        ),
        (
            "<rfilter type=\"lanczos\"><integer name=\"lobes\" value=\"0\"/></rfilter>",
            Kind::InvalidValue,
            "lobes must be a whole number from 1 to 32",
        ),
        (
            "<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"9\"/></rfilter>",
            Kind::Unsupported,
            "filter radii up to 32 pixels (stddev from 1e-45 to 8)",
        ),
        (
            "<rfilter type=\"tent\"><float name=\"width\" value=\"1\"/></rfilter>",
            Kind::UnknownProperty,
            "width",
        ),
    ] {
        let e = fail(&film(filter));
        check(&e, kind, 5, needle);
    }
}

/// `principal_point_offset_x/y` must fit in f32, as every float; Mitsuba's orthographic camera
/// has none.
#[test]
fn principal_point_offsets() {
    let e = fail(&sensor_scene(
        "<float name=\"principal_point_offset_y\" value=\"1e39\"/>",
    ));
    check(&e, Kind::InvalidValue, 4, "does not fit in f32");
    let e = fail(
        &sensor_scene("<float name=\"principal_point_offset_x\" value=\"0.1\"/>")
            .replace("perspective", "orthographic"),
    );
    check(&e, Kind::UnknownProperty, 4, "principal_point_offset_x");
}

/// `sample_border` is read, not refused: the default gaussian (radius 2) samples 2 pixels beyond
/// each edge, the box none (Mitsuba's border size is 0 for it); a value that is no boolean is
/// an error.
#[test]
fn sample_border_is_read() {
    let load = |film: &str| load_str(&sensor_scene(film), Path::new("."), "t.xml", &[]);
    let wide =
        load("<film type=\"hdrfilm\"><boolean name=\"sample_border\" value=\"true\"/></film>");
    assert_eq!(wide.unwrap().sample_border, 2);
    let boxed = load(
        "<film type=\"hdrfilm\"><boolean name=\"sample_border\" value=\"true\"/>\
         <rfilter type=\"box\"/></film>",
    );
    assert_eq!(boxed.unwrap().sample_border, 0);
    let off =
        load("<film type=\"hdrfilm\"><boolean name=\"sample_border\" value=\"false\"/></film>");
    assert_eq!(off.unwrap().sample_border, 0);
    let e = fail(&sensor_scene(
        "<film type=\"hdrfilm\">\n<string name=\"sample_border\" value=\"yes\"/>\n</film>",
    ));
    assert_eq!(e.line, 5, "{e}");
}

#[test]
fn spectrum_value() {
    let e = fail(&scene(
        "<emitter type=\"point\">\n  <spectrum name=\"intensity\" filename=\"missing.spd\"/>\n</emitter>",
    ));
    check(&e, Kind::InvalidValue, 7, "cannot read the spectrum file");
    let e = fail(&scene(
        "<emitter type=\"point\">\n  <spectrum name=\"intensity\" filename=\"d65.txt\"/>\n</emitter>",
    ));
    check(&e, Kind::InvalidValue, 7, "only from .spd files");
    let e = fail(&scene(
        "<emitter type=\"point\">\n  <spectrum name=\"intensity\" type=\"blackbody\">\n\
         <float name=\"temperature\" value=\"3000\"/></spectrum>\n</emitter>",
    ));
    check(
        &e,
        Kind::Unsupported,
        7,
        "Not implemented for non-spectral modes",
    );
    let e = fail(&scene(
        "<emitter type=\"point\">\n  <spectrum name=\"intensity\" value=\"500:1\"/>\n</emitter>",
    ));
    check(&e, Kind::InvalidValue, 7, "at least two");
    let e = fail(&scene(
        "<emitter type=\"point\">\n  <spectrum name=\"intensity\" value=\"600:1, 500:1\"/>\n</emitter>",
    ));
    check(&e, Kind::InvalidValue, 7, "strictly increasing");
    let e = fail(&scene(
        "<emitter type=\"point\">\n  <blackbody name=\"intensity\" temperature=\"3000\"/>\n</emitter>",
    ));
    check(&e, Kind::Unsupported, 7, "no RGB value");
    let e = fail(&scene(
        "<shape type=\"sphere\"><bsdf type=\"diffuse\">\n<spectrum name=\"reflectance\" value=\"-1\"/></bsdf></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "must not be negative");
}

#[test]
fn unknown_property() {
    let e = fail(&scene(
        "<bsdf type=\"diffuse\">\n  <float name=\"alpha\" value=\"0.1\"/>\n</bsdf>",
    ));
    check(
        &e,
        Kind::UnknownProperty,
        7,
        "unknown property \"alpha\" of <bsdf type=\"diffuse\">; refray supports: reflectance",
    );
    // Also an unknown attribute and an unknown child element.
    let e = fail(&scene("<shape type=\"sphere\" colour=\"red\"/>"));
    check(
        &e,
        Kind::UnknownProperty,
        6,
        "unexpected attribute \"colour\"",
    );
    let e = fail(&scene(
        "<shape type=\"sphere\">\n<sampler type=\"independent\"/>\n</shape>",
    ));
    check(&e, Kind::UnknownProperty, 7, "unexpected <sampler");
}

#[test]
fn undefined_variable() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n  <float name=\"radius\" value=\"$r\"/>\n</shape>",
    ));
    check(&e, Kind::UndefinedVariable, 7, "undefined parameter $r");
    assert!(e.element.contains("$r"), "{e}");
    // A <default> after the use does not help (document order).
    let e = fail(&scene(
        "<shape type=\"sphere\"><float name=\"radius\" value=\"$r\"/></shape>\n<default name=\"r\" value=\"1\"/>",
    ));
    check(&e, Kind::UndefinedVariable, 6, "undefined parameter $r");
}

#[test]
fn unused_define_is_refused_as_by_mitsuba() {
    let defines = [("nope".to_string(), "1".to_string())];
    let e = load_str(&scene(""), Path::new("."), "t.xml", &defines).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::UndefinedVariable, 0));
    assert!(e.message.contains("-D nope=1 is not used"), "{e}");
}

#[test]
fn unknown_ref_id() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n  <ref id=\"nope\"/>\n</shape>",
    ));
    check(&e, Kind::UnknownReference, 7, "unknown id \"nope\"");
    let e = fail(&scene(
        "<shape type=\"sphere\" id=\"s\"/>\n<shape type=\"sphere\"><ref id=\"s\"/></shape>",
    ));
    check(&e, Kind::UnknownReference, 7, "needs a <bsdf>");
}

#[test]
fn missing_obj_file() {
    let e = fail(&scene(
        "<shape type=\"obj\">\n  <string name=\"filename\" value=\"meshes/missing.obj\"/>\n</shape>",
    ));
    check(&e, Kind::Io, 7, "mesh file not found");
    assert!(e.message.contains("missing.obj"), "{e}");
    let e = fail(&scene("<shape type=\"obj\"/>"));
    check(&e, Kind::Missing, 6, "filename");
}

#[test]
fn malformed_obj_file() {
    let dir = common::scratch_dir("malformed-obj");
    std::fs::write(dir.join("bad.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
    std::fs::write(dir.join("empty.obj"), "# nothing\n").unwrap();
    let text = scene("<shape type=\"obj\"><string name=\"filename\" value=\"bad.obj\"/></shape>");
    let e = load_str(&text, &dir, "t.xml", &[]).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::Mesh, 6), "{e}");
    let text = scene("<shape type=\"obj\"><string name=\"filename\" value=\"empty.obj\"/></shape>");
    let e = load_str(&text, &dir, "t.xml", &[]).unwrap_err();
    assert!(e.message.contains("no faces"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn negative_radius() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n  <float name=\"radius\" value=\"-1\"/>\n</shape>",
    ));
    check(
        &e,
        Kind::InvalidValue,
        7,
        "radius must be greater than zero",
    );
    let e = fail(&scene(
        "<shape type=\"sphere\"><float name=\"radius\" value=\"0\"/></shape>",
    ));
    check(
        &e,
        Kind::InvalidValue,
        6,
        "radius must be greater than zero",
    );
}

#[test]
fn nan_value() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n  <float name=\"radius\" value=\"NaN\"/>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "\"NaN\" is not a finite number");
    let e = fail(&scene(
        "<emitter type=\"point\"><rgb name=\"intensity\" value=\"1, inf, 1\"/></emitter>",
    ));
    check(&e, Kind::InvalidValue, 6, "not a finite number");
}

#[test]
fn malformed_numbers() {
    let e = fail(&scene(
        "<shape type=\"sphere\"><float name=\"radius\" value=\"1.5.2\"/></shape>",
    ));
    check(&e, Kind::InvalidValue, 6, "could not parse \"1.5.2\"");
    let e = fail(&scene(
        "<bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"1, 2\"/></bsdf>",
    ));
    check(&e, Kind::InvalidValue, 6, "one or three values");
    let e = fail(&sensor_scene(
        "<film type=\"hdrfilm\"><integer name=\"width\" value=\"64.5\"/><rfilter type=\"box\"/></film>",
    ));
    check(&e, Kind::InvalidValue, 4, "as an integer");
    let e = fail(&scene(
        "<shape type=\"sphere\"><boolean name=\"flip_normals\" value=\"yes\"/></shape>",
    ));
    check(&e, Kind::InvalidValue, 6, "boolean");
    let e = fail(&scene(
        "<shape type=\"sphere\"><string name=\"radius\" value=\"1\"/></shape>",
    ));
    check(
        &e,
        Kind::InvalidValue,
        6,
        "\"radius\" must be a <float>, not a <string>",
    );
}

#[test]
fn singular_transform() {
    let e = fail(&scene(
        "<shape type=\"rectangle\">\n  <transform name=\"to_world\">\n    <scale x=\"0\"/>\n  </transform>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "singular transform");
    let e = fail(&scene(
        "<shape type=\"rectangle\"><transform name=\"to_world\"><matrix value=\"1 2 3 4 5 6 7 8 9\"/></transform></shape>",
    ));
    check(&e, Kind::InvalidValue, 6, "singular transform");
}

#[test]
fn bad_transform_operations() {
    let e = fail(&scene(
        "<shape type=\"sphere\"><transform name=\"to_world\">\n<rotate angle=\"30\"/></transform></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "rotation axis cannot be zero");
    let e = fail(&scene(
        "<shape type=\"sphere\"><transform name=\"to_world\">\n<matrix value=\"1 0 0\"/></transform></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "9 or 16 values");
    let e = fail(&scene(
        "<shape type=\"sphere\"><transform name=\"to_world\">\n<lookat origin=\"0 0 0\" target=\"0 0 0\"/></transform></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "invalid lookat");
    let e = fail(&scene(
        "<shape type=\"sphere\"><transform name=\"to_world\">\n<skew/></transform></shape>",
    ));
    check(
        &e,
        Kind::Unsupported,
        7,
        "unexpected <skew> inside <transform>",
    );
    let e = fail(&scene(
        "<shape type=\"sphere\">\n<translate x=\"1\"/></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "inside a <transform>");
}

#[test]
fn zero_width() {
    let e = fail(&sensor_scene(
        "<film type=\"hdrfilm\">\n<integer name=\"width\" value=\"0\"/>\n<rfilter type=\"box\"/></film>",
    ));
    check(&e, Kind::InvalidValue, 5, "width must be at least 1");
    let e = fail(&sensor_scene(
        "<film type=\"hdrfilm\">\n<integer name=\"height\" value=\"-4\"/>\n<rfilter type=\"box\"/></film>",
    ));
    check(&e, Kind::InvalidValue, 5, "out of range");
}

#[test]
fn non_uniform_sphere_scale() {
    let e = fail(&scene(
        "<shape type=\"sphere\">\n  <transform name=\"to_world\"><scale x=\"1\" y=\"2\" z=\"1\"/></transform>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "non-uniform scale or shear");
}

#[test]
fn dielectric_in_twosided() {
    let e = fail(&scene(
        "<bsdf type=\"twosided\">\n  <bsdf type=\"dielectric\"/>\n</bsdf>",
    ));
    check(
        &e,
        Kind::Unsupported,
        7,
        "a dielectric cannot be nested in twosided",
    );
    let e = fail(&scene(
        "<bsdf type=\"dielectric\" id=\"g\"/>\n<bsdf type=\"twosided\"><bsdf type=\"diffuse\"/>\n<ref id=\"g\"/></bsdf>",
    ));
    check(
        &e,
        Kind::Unsupported,
        8,
        "a dielectric cannot be nested in twosided",
    );
    let e = fail(&scene("<bsdf type=\"twosided\"/>"));
    check(&e, Kind::Missing, 6, "nested");
}

#[test]
fn missing_sensor_and_integrator() {
    let e = fail("<scene version=\"3.0.0\"><integrator type=\"whitted\"/></scene>");
    check(&e, Kind::Missing, 1, "no <sensor>");
    let e = fail(
        "<scene version=\"3.0.0\">\n<sensor type=\"perspective\"><film type=\"hdrfilm\"><rfilter type=\"box\"/></film></sensor></scene>",
    );
    check(&e, Kind::Missing, 1, "no <integrator>");
    // Mitsuba 3.9.1 refuses it too; the message says so, and names the flag.
    check(&e, Kind::Missing, 1, "Mitsuba 3.9.1 refuses to render too");
    check(&e, Kind::Missing, 1, "--whitted");
    let e = fail("<scene><integrator type=\"whitted\"/></scene>");
    check(&e, Kind::Missing, 1, "\"version\"");
}

#[test]
fn only_whitted_with_a_finite_depth() {
    let e = fail(&scene("").replace(
        "<integrator type=\"whitted\"/>",
        "<integrator type=\"path\"/>",
    ));
    check(
        &e,
        Kind::Unsupported,
        2,
        "only <integrator type=\"whitted\">",
    );
    let e = fail(&scene("").replace(
        "<integrator type=\"whitted\"/>",
        "<integrator type=\"whitted\"><integer name=\"max_depth\" value=\"-1\"/></integrator>",
    ));
    check(&e, Kind::InvalidValue, 2, "max_depth must be ≥ 0");
}

#[test]
fn camera_values_out_of_range() {
    let film = "<film type=\"hdrfilm\"><rfilter type=\"box\"/></film>";
    let e = fail(&sensor_scene(&format!(
        "<float name=\"fov\" value=\"180\"/>{film}"
    )));
    check(&e, Kind::InvalidValue, 4, "fov must lie in (0, 180)");
    let e = fail(&sensor_scene(&format!(
        "<float name=\"fov\" value=\"40\"/><string name=\"fov_axis\" value=\"z\"/>{film}"
    )));
    check(&e, Kind::InvalidValue, 4, "unknown fov_axis");
    let e = fail(&sensor_scene(&format!(
        "<float name=\"near_clip\" value=\"0\"/>{film}"
    )));
    check(
        &e,
        Kind::InvalidValue,
        4,
        "near_clip must be greater than zero",
    );
    let e = fail(&sensor_scene(&format!(
        "<transform name=\"to_world\"><scale value=\"2\"/></transform>{film}"
    )));
    check(&e, Kind::InvalidValue, 4, "scale factors");
    let e = fail(&sensor_scene(&format!(
        "<string name=\"fov_axis\" value=\"y\"/>{film}"
    )));
    check(
        &e,
        Kind::UnknownProperty,
        4,
        "unknown property \"fov_axis\"",
    );
}

#[test]
fn emitter_conflicts() {
    let e = fail(&scene(
        "<emitter type=\"constant\"/>\n<emitter type=\"constant\"/>",
    ));
    check(&e, Kind::InvalidValue, 7, "only one environment emitter");
    let e = fail(&scene(
        "<emitter type=\"point\"><point name=\"position\" value=\"0\"/>\n<transform name=\"to_world\"/></emitter>",
    ));
    check(
        &e,
        Kind::InvalidValue,
        7,
        "only one of position and to_world",
    );
    let e = fail(&scene("<emitter type=\"sunsky\"/>"));
    check(
        &e,
        Kind::Unsupported,
        6,
        "refray supports point, directional, spot, projector, constant, envmap",
    );
    let e = fail(&scene(
        "<emitter type=\"directional\"><vector name=\"direction\" value=\"0, 0, 1\"/>\n<transform name=\"to_world\"/></emitter>",
    ));
    check(
        &e,
        Kind::InvalidValue,
        7,
        "only one of direction and to_world",
    );
    let e = fail(&scene(
        "<emitter type=\"constant\"/>\n<emitter type=\"envmap\"/>",
    ));
    check(&e, Kind::InvalidValue, 7, "only one environment emitter");
    let e = fail(&scene(
        "<emitter type=\"point\"><rgb name=\"intensity\" value=\"-1\"/></emitter>",
    ));
    check(&e, Kind::InvalidValue, 6, "must not be negative");
}

#[test]
fn unknown_conductor_materials_are_refused() {
    let e = fail(&scene(
        "<bsdf type=\"conductor\">\n<string name=\"material\" value=\"gold\"/></bsdf>",
    ));
    check(
        &e,
        Kind::InvalidValue,
        7,
        "unknown conductor material \"gold\"",
    );
    assert!(
        e.message.contains("Au") && e.message.contains("Cu_palik"),
        "{e}"
    );
    let e = fail(&scene(
        "<bsdf type=\"conductor\">\n<string name=\"material\" value=\"Au\"/><rgb name=\"k\" value=\"1\"/></bsdf>",
    ));
    check(&e, Kind::InvalidValue, 7, "either eta/k or material");
    let e = fail(&scene(
        "<bsdf type=\"dielectric\"><string name=\"int_ior\" value=\"glass\"/></bsdf>",
    ));
    check(&e, Kind::InvalidValue, 6, "unknown IOR name \"glass\"");
    assert!(
        e.message.contains("bk7") && e.message.contains("diamond"),
        "{e}"
    );
}

#[test]
fn duplicates() {
    let e = fail(&scene(
        "<shape type=\"sphere\"><float name=\"radius\" value=\"1\"/>\n<float name=\"radius\" value=\"2\"/></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "specified multiple times");
    let e = fail(&scene(
        "<bsdf type=\"diffuse\" id=\"a\"/>\n<bsdf type=\"diffuse\" id=\"a\"/>",
    ));
    check(&e, Kind::InvalidValue, 7, "duplicate id \"a\"");
    let e = fail(&scene(
        "<shape type=\"sphere\"><bsdf type=\"diffuse\"/>\n<bsdf type=\"diffuse\"/></shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "only a single BSDF");
}

#[test]
fn unsupported_plugins_name_the_supported_set() {
    let e = fail(&scene("<shape type=\"sdfgrid\"/>"));
    check(
        &e,
        Kind::Unsupported,
        6,
        "refray supports sphere, disk, cylinder, rectangle, obj",
    );
    let e = fail(&scene(
        "<bsdf type=\"diffuse\"><texture type=\"volume_grid\" name=\"reflectance\"/></bsdf>",
    ));
    check(
        &e,
        Kind::Unsupported,
        6,
        "bitmap, checkerboard, mesh_attribute",
    );
    let e = fail(&scene("").replace("type=\"perspective\"", "type=\"thinlens\""));
    check(&e, Kind::Unsupported, 3, "refray supports perspective");
    let e = fail(&scene("<alias id=\"a\" as=\"b\"/>"));
    check(&e, Kind::Unsupported, 6, "<alias> is not supported");
}

#[test]
fn missing_scene_file() {
    let e = load_file(Path::new("no/such/scene.xml"), &[]).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::Io, 0));
    assert!(
        e.to_string()
            .starts_with("no/such/scene.xml: cannot read the scene file"),
        "{e}"
    );
}

/// No input panics: every truncation of the seed room, and the seed room with one byte changed
/// in many places, loads or fails with an error.
#[test]
fn never_panics_on_damaged_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let text = std::fs::read_to_string(dir.join("seed-room.xml")).unwrap();
    let complete = text.rfind("</scene>").unwrap() + "</scene>".len();
    let mut cuts = 0;
    for end in (0..complete)
        .step_by(7)
        .filter(|&i| text.is_char_boundary(i))
    {
        assert!(
            load_str(&text[..end], &dir, "seed.xml", &[]).is_err(),
            "cut at {end}"
        );
        cuts += 1;
    }
    assert!(cuts > 100);
    let replacements = ["0", "-", "$", "<", "\"", "e9", "nan", " ", "x"];
    let mut state = 12345u64;
    for _ in 0..600 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let at = (state >> 33) as usize % text.len();
        if !text.is_char_boundary(at) || !text.is_char_boundary(at + 1) {
            continue;
        }
        let rep = replacements[(state >> 20) as usize % replacements.len()];
        let damaged = format!("{}{rep}{}", &text[..at], &text[at + 1..]);
        let _ = load_str(&damaged, &dir, "seed.xml", &[]);
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let depth = 100_000;
    let text = scene(&format!(
        "{}{}",
        "<bsdf type=\"twosided\">".repeat(depth),
        "</bsdf>".repeat(depth)
    ));
    let e = fail(&text);
    check(&e, Kind::InvalidValue, 6, "nested more than");
}

/// Damaged OBJ files give errors, never panics.
#[test]
fn never_panics_on_damaged_obj_files() {
    let dir = common::scratch_dir("damaged-obj");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/tetrahedron.obj");
    let obj = std::fs::read_to_string(root).unwrap()
        + "vn 0 0 1\nvt 0.5 0.5\nf 1/1/1 2/1/1 3/1/1 4/1/1\n";
    let text = scene("<shape type=\"obj\"><string name=\"filename\" value=\"m.obj\"/></shape>");
    let replacements = [
        "0", "-", "/", "//", " ", "\n", "f", "v", "vn", "1e40", "nan", "-7", "o x\n",
    ];
    let mut state = 99u64;
    for _ in 0..400 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let at = (state >> 33) as usize % obj.len();
        let rep = replacements[(state >> 20) as usize % replacements.len()];
        let damaged = format!("{}{rep}{}", &obj[..at], &obj[at + 1..]);
        std::fs::write(dir.join("m.obj"), damaged).unwrap();
        let _ = load_str(&text, &dir, "t.xml", &[]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_disks_and_cylinders() {
    // p0 = p1: refused at the p1 property's line.
    let e = fail(&scene(
        "<shape type=\"cylinder\">\n<point name=\"p0\" x=\"1\" y=\"2\" z=\"3\"/>\n<point name=\"p1\" x=\"1\" y=\"2\" z=\"3\"/>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 8, "distinct");
    let e = fail(&scene(
        "<shape type=\"cylinder\">\n<float name=\"radius\" value=\"0\"/>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "non-zero");
    // A to_world that flattens the disk, and one too close to singular.
    let e = fail(&scene(
        "<shape type=\"disk\">\n<transform name=\"to_world\"><scale z=\"0\"/></transform>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "singular");
    let e = fail(&scene(
        "<shape type=\"cylinder\">\n<transform name=\"to_world\"><matrix value=\"1 1 0 0  0 1e-7 0 0  0 0 1 0  0 0 0 1\"/></transform>\n</shape>",
    ));
    check(&e, Kind::InvalidValue, 7, "condition number");
    // Mitsuba's disk has no radius: an unknown property is refused.
    let e = fail(&scene(
        "<shape type=\"disk\">\n<float name=\"radius\" value=\"2\"/>\n</shape>",
    ));
    check(&e, Kind::UnknownProperty, 7, "radius");
}

/// A file the scene names that exists but is no file (a directory, a device such as
/// `/dev/zero`, a link to `/dev/urandom`, a named pipe) is refused as what it is, at the line
/// that names it, for every kind of file a scene reads, also in an included file; never
/// reported as missing and never read (a pipe without a writer would block the loader).
#[test]
fn a_named_file_that_is_no_file_says_what_it_is() {
    let dir = common::scratch_dir("not-a-file");
    // Each kind of reference, with `{}` for the file name, and the extension its files take.
    let kinds: [(&str, &str); 8] = [
        ("xml", r#"<include filename="{}"/>"#),
        (
            "ply",
            r#"<shape type="ply"><string name="filename" value="{}"/></shape>"#,
        ),
        (
            "obj",
            r#"<shape type="obj"><string name="filename" value="{}"/></shape>"#,
        ),
        (
            "serialized",
            r#"<shape type="serialized"><string name="filename" value="{}"/></shape>"#,
        ),
        (
            "png",
            r#"<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{}"/></texture></bsdf></shape>"#,
        ),
        (
            "exr",
            r#"<emitter type="spot"><texture type="bitmap" name="texture"><string name="filename" value="{}"/></texture></emitter>"#,
        ),
        (
            "hdr",
            r#"<emitter type="envmap"><string name="filename" value="{}"/></emitter>"#,
        ),
        (
            "spd",
            r#"<emitter type="point"><spectrum name="intensity" filename="{}"/></emitter>"#,
        ),
    ];
    let mut failures = Vec::new();
    for (ext, element) in kinds {
        let dir_name = format!("a-folder.{ext}");
        std::fs::create_dir(dir.join(&dir_name)).unwrap();
        let zero = format!("zero.{ext}");
        std::os::unix::fs::symlink("/dev/zero", dir.join(&zero)).unwrap();
        let random = format!("random.{ext}");
        std::os::unix::fs::symlink("/dev/urandom", dir.join(&random)).unwrap();
        let fifo = format!("fifo.{ext}");
        let made = std::process::Command::new("mkfifo")
            .arg(dir.join(&fifo))
            .status()
            .unwrap();
        assert!(made.success());
        let mut targets = vec![
            (dir_name, "is a directory"),
            (zero, "is a character device"),
            (random, "is a character device"),
            (fifo, "is a named pipe"),
        ];
        if ext != "spd" {
            // A spectrum file must end in .spd, which is checked first.
            targets.push(("/dev/zero".into(), "is a character device"));
        }
        for (target, what) in targets {
            let reference = element.replace("{}", &target);
            // Named by the scene at line 6, and by an included file at its line 2.
            let inner = format!("inner-{ext}-{}.xml", target.replace('/', "-"));
            std::fs::write(
                dir.join(&inner),
                format!("<scene version=\"3.0.0\">\n{reference}\n</scene>\n"),
            )
            .unwrap();
            let inner_path = dir.join(&inner).display().to_string();
            let places = [
                (scene(&reference), "t.xml".to_string(), 6),
                (
                    scene(&format!("<include filename=\"{inner}\"/>")),
                    inner_path,
                    2,
                ),
            ];
            for (text, file, line) in places {
                let (send, receive) = std::sync::mpsc::channel();
                let base = dir.clone();
                std::thread::spawn(move || {
                    let _ = send.send(load_str(&text, &base, "t.xml", &[]));
                });
                let case = format!("{target} named at {file}:{line} ({reference})");
                match receive.recv_timeout(std::time::Duration::from_secs(20)) {
                    Err(_) => failures.push(format!("{case}: the loader hangs")),
                    Ok(Ok(_)) => failures.push(format!("{case}: loaded")),
                    Ok(Err(e)) => {
                        let named = e.message.contains(&format!("{target} ("))
                            || e.message.contains(&format!("{target} is"));
                        if e.file != file
                            || e.line != line
                            || !e.message.contains(what)
                            || !named
                            || e.message.contains("not found")
                        {
                            failures.push(format!("{case}: {e}"));
                        }
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A 10 MB attribute value was echoed twice into a 20 MB message. Every message that repeats
/// input (an attribute's value or name, a type, an id, a file name, a parameter, a tag) cuts
/// it to a readable length and says how long it was.
#[test]
fn long_values_are_cut_in_messages() {
    let long = "x".repeat(2 << 20);
    let cases: Vec<String> = [
        r#"<shape type="sphere"><float name="radius" value="LONG"/></shape>"#,
        r#"<shape type="sphere"><boolean name="flip_normals" value="LONG"/></shape>"#,
        r#"<shape type="sphere"><rgb name="radius" value="LONG"/></shape>"#,
        r#"<shape type="sphere"><point name="center" value="1, LONG"/></shape>"#,
        r#"<shape type="LONG"/>"#,
        r#"<emitter type="LONG"/>"#,
        r#"<shape type="sphere"><float name="LONG" value="1"/></shape>"#,
        r#"<shape type="sphere" LONG="1"/>"#,
        r#"<LONG type="sphere"/>"#,
        r#"<shape type="sphere"><float name="radius" value="$LONG"/></shape>"#,
        r#"<shape type="sphere"><ref id="LONG"/></shape>"#,
        r#"<bsdf type="diffuse" id="LONG"/><bsdf type="diffuse" id="LONG"/>"#,
        r#"<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" value="LONG"/></bsdf></shape>"#,
        r#"<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" value="400:1, LONG"/></bsdf></shape>"#,
        r#"<shape type="sphere"><bsdf type="conductor"><string name="material" value="LONG"/></bsdf></shape>"#,
        r#"<shape type="sphere"><bsdf type="dielectric"><string name="int_ior" value="LONG"/></bsdf></shape>"#,
        r#"<shape type="sphere"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"><string name="filename" value="a.png"/><string name="wrap_mode" value="LONG"/></texture></bsdf></shape>"#,
        r#"<shape type="sphere"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"><string name="filename" value="LONG.png"/></texture></bsdf></shape>"#,
        r#"<shape type="sphere"><bsdf type="diffuse"><texture name="reflectance" type="mesh_attribute"><string name="name" value="LONG"/></texture></bsdf></shape>"#,
        r#"<shape type="obj"><string name="filename" value="LONG.obj"/></shape>"#,
        r#"<emitter type="envmap"><string name="filename" value="LONG.exr"/></emitter>"#,
        r#"<include filename="LONG.xml"/>"#,
        r#"<path value="LONG"/>"#,
    ]
    .iter()
    .map(|c| scene(&c.replace("LONG", &long)))
    .chain([
        format!(r#"<scene version="{long}"/>"#),
        sensor_scene(&format!(r#"<string name="fov_axis" value="{long}"/>"#)),
        sensor_scene(&format!(r#"<string name="focal_length" value="{long}"/>"#)),
        sensor_scene(&format!(
            r#"<film type="hdrfilm"><string name="pixel_format" value="{long}"/></film>"#
        )),
    ])
    .collect();
    let mut long_messages = Vec::new();
    for (k, text) in cases.iter().enumerate() {
        let shown = fail(text).to_string();
        if shown.len() >= 2000 || !shown.contains("bytes in all") {
            long_messages.push(format!(
                "case {k}: a {}-byte message: {}…",
                shown.len(),
                shown.chars().take(200).collect::<String>()
            ));
        }
    }
    assert!(long_messages.is_empty(), "{}", long_messages.join("\n"));
}

/// `shape_index` 2³² read "must be ≥ 0 (got 4294967296)": the message gives the range Mitsuba
/// reads (a 32-bit int), for every value outside it.
#[test]
fn shape_index_out_of_range_names_the_range() {
    for value in ["-1", "2147483648", "4294967296", "9223372036854775807"] {
        let e = fail(&scene(&format!(
            "<shape type=\"serialized\"><string name=\"filename\" value=\"m.serialized\"/><integer name=\"shape_index\" value=\"{value}\"/></shape>"
        )));
        check(
            &e,
            Kind::InvalidValue,
            6,
            &format!(
                "shape_index must be from 0 to 2147483647 (Mitsuba reads it as a 32-bit int), got {value}"
            ),
        );
    }
}
