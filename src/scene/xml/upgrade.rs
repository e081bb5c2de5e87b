//! Files older than version 2.0.0, read as Mitsuba 3.9.1 reads them: its parser upgrades every
//! object of such a file (`transform_upgrade` / `upgrade_from_v1` in `src/core/parser.cpp`)
//! after the file is parsed and before any plugin reads its properties; this module is the same
//! pass, applied once to each object read from such a file ([`upgrade_object`]), so that the
//! plugin readers see exactly what a 2.x file with the upgraded names gives them.
//!
//! The rules, in Mitsuba's order (docs/design.md §2 has them with their sources):
//! 1. Every property name and every nested object's (or `<ref>`'s) `name` goes through
//!    [`camel_to_snake`]; a rename whose new name the object already has is not made (the old
//!    name stays, and is then refused as a property nobody reads).
//! 2. A `diffuse` object's `diffuse_reflectance` becomes `reflectance`, unless it has one.
//! 3. `uoffset`, `voffset`, `uscale`, `vscale` (numbers; defaults 0, 0, 1, 1) are replaced by the
//!    transform `to_uv` = scale(uscale, vscale, 1) · translate(uoffset, voffset, 0) — the
//!    offset first, then the scale — on any object; one that has `to_uv` already is an error.
//!
//! Element names are not upgraded (`<lookAt>`, `<srgb>`, `<blackbody>` stay errors, as in
//! Mitsuba), nor are values. A renamed property keeps the name as written ([`Prop::written`]), so
//! errors say both: `intIOR (int_ior)`.

use std::collections::HashSet;

use glam::DVec3;

use super::Result;
use super::syntax::{Child, Node, Prop, Value};
use super::tf;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::echo;

/// Mitsuba's `camel_to_underscore_case`: at each uppercase ASCII letter that follows a lowercase
/// one, an underscore and the letter in lowercase, and every uppercase letter directly after it
/// lowercased too; everything else is kept. So `intIOR` → `int_ior`, `toWorld` → `to_world`,
/// `MaxDepth` → `Max_depth` (a leading capital is kept), `sample2Count` is unchanged (a digit is
/// not lowercase) and a snake_case name is its own upgrade.
pub(super) fn camel_to_snake(name: &str) -> String {
    let b = name.as_bytes();
    let mut out = String::with_capacity(name.len() + 4);
    let mut i = 0;
    while i < b.len() {
        if i > 0 && b[i - 1].is_ascii_lowercase() && b[i].is_ascii_uppercase() {
            out.push('_');
            out.push(b[i].to_ascii_lowercase() as char);
            while i + 1 < b.len() && b[i + 1].is_ascii_uppercase() {
                i += 1;
                out.push(b[i].to_ascii_lowercase() as char);
            }
            i += 1;
        } else {
            // Copies one whole character (names may hold any UTF-8 text).
            let len = name[i..].chars().next().map_or(1, char::len_utf8);
            out.push_str(&name[i..i + len]);
            i += len;
        }
    }
    out
}

/// The four old texture-coordinate properties, in the order Mitsuba reads them, with the
/// value each takes when absent.
const UV_PROPERTIES: [(&str, f64); 4] = [
    ("uoffset", 0.0),
    ("voffset", 0.0),
    ("uscale", 1.0),
    ("vscale", 1.0),
];

/// Whether `node` has a property or nested object called `name`.
fn has_key(node: &Node, name: &str) -> bool {
    node.props.iter().any(|p| p.name == name)
        || node.children.iter().any(|c| child_name(c) == Some(name))
}

fn child_name(c: &Child) -> Option<&str> {
    match c {
        Child::Object(n) => n.name.as_deref(),
        Child::Ref(r) => r.name.as_deref(),
    }
}

fn set_child_name(c: &mut Child, name: String) {
    match c {
        Child::Object(n) => n.name = Some(name),
        Child::Ref(r) => r.name = Some(name),
    }
}

/// The names an object has (its properties' and its nested objects'), as Mitsuba's
/// `Properties` keys them: each rename looks the new name up here, so upgrading an object is
/// linear in its number of names.
struct Keys(HashSet<String>);

impl Keys {
    fn of(node: &Node) -> Self {
        let props = node.props.iter().map(|p| p.name.clone());
        let children = node
            .children
            .iter()
            .filter_map(|c| child_name(c).map(str::to_owned));
        Self(props.chain(children).collect())
    }

    /// Mitsuba's `rename_property`: `old` becomes `new` unless the object has `new` already.
    fn rename(&mut self, old: &str, new: &str) -> bool {
        if self.0.contains(new) {
            return false;
        }
        self.0.remove(old);
        self.0.insert(new.to_owned());
        true
    }
}

fn rename_prop(node: &mut Node, keys: &mut Keys, i: usize, new: String) {
    let p = &mut node.props[i];
    if !keys.rename(&p.name, &new) {
        return;
    }
    let old = std::mem::replace(&mut p.name, new);
    // The name as written is the first one.
    p.written.get_or_insert(old);
}

fn rename_child(node: &mut Node, keys: &mut Keys, i: usize, new: String) {
    let Some(old) = child_name(&node.children[i]) else {
        return;
    };
    if keys.rename(old, &new) {
        set_child_name(&mut node.children[i], new);
    }
}

/// Applies the upgrade of a version < 2.0.0 file to one object of it (its own properties and
/// the names of its nested objects; each nested object of such a file is upgraded by its own
/// call). `file` is the scene file, for errors.
pub(super) fn upgrade_object(node: &mut Node, file: &str) -> Result<()> {
    let mut keys = Keys::of(node);
    // 1. camelCase → snake_case, properties first, then nested objects.
    for i in 0..node.props.len() {
        let new = camel_to_snake(&node.props[i].name);
        if new != node.props[i].name {
            rename_prop(node, &mut keys, i, new);
        }
    }
    for i in 0..node.children.len() {
        let Some(old) = child_name(&node.children[i]) else {
            continue;
        };
        let new = camel_to_snake(old);
        if new != old {
            rename_child(node, &mut keys, i, new);
        }
    }
    // 2. diffuse_reflectance → reflectance, for `diffuse` only.
    if node.plugin == "diffuse" {
        if let Some(i) = node
            .props
            .iter()
            .position(|p| p.name == "diffuse_reflectance")
        {
            rename_prop(node, &mut keys, i, "reflectance".into());
        } else if let Some(i) = (0..node.children.len())
            .find(|&i| child_name(&node.children[i]) == Some("diffuse_reflectance"))
        {
            rename_child(node, &mut keys, i, "reflectance".into());
        }
    }
    // 3. uoffset, voffset, uscale, vscale → to_uv.
    upgrade_uv(node, file)
}

/// Rule 3: the old uv offset and scale, replaced by one `to_uv` transform.
fn upgrade_uv(node: &mut Node, file: &str) -> Result<()> {
    if !UV_PROPERTIES.iter().any(|(name, _)| has_key(node, name)) {
        return Ok(());
    }
    let mut values = [0.0; 4];
    let mut given: Vec<&str> = Vec::new();
    let mut first: Option<usize> = None;
    for (k, (name, default)) in UV_PROPERTIES.iter().enumerate() {
        values[k] = *default;
        let Some(i) = node.props.iter().position(|p| p.name == *name) else {
            if let Some(c) = node.children.iter().find(|c| child_name(c) == Some(name)) {
                return Err(c.err(
                    file,
                    Kind::InvalidValue,
                    format!(
                        "\"{name}\" must be a number (a <float> or an <integer>), not an object: \
                         in a file older than version 2.0.0 it is upgraded into the transform \
                         \"to_uv\", as Mitsuba 3.9.1 upgrades it"
                    ),
                ));
            }
            continue;
        };
        let p = &node.props[i];
        values[k] = match p.value {
            Value::Float(v) => v,
            Value::Int(v) => v as f64,
            _ => {
                return Err(p.err(
                    file,
                    Kind::InvalidValue,
                    format!(
                        "\"{}\" must be a number (a <float> or an <integer>), not a <{}>: in a \
                         file older than version 2.0.0 it is upgraded into the transform \
                         \"to_uv\", as Mitsuba 3.9.1 upgrades it",
                        p.shown(),
                        p.tag
                    ),
                ));
            }
        };
        given.push(name);
        first = first.or(Some(i));
    }
    let Some(first) = first else {
        return Ok(());
    };
    if let Some(p) = node.props.iter().find(|p| p.name == "to_uv") {
        return Err(p.err(
            file,
            Kind::InvalidValue,
            format!(
                "\"to_uv\" is given twice: here, and as {} upgraded into it (a file older than \
                 version 2.0.0: Mitsuba 3.9.1 turns uoffset, voffset, uscale and vscale into \
                 to_uv); give one or the other",
                given.join(", ")
            ),
        ));
    }
    if let Some(c) = node
        .children
        .iter()
        .find(|c| child_name(c) == Some("to_uv"))
    {
        return Err(c.err(
            file,
            Kind::InvalidValue,
            format!(
                "\"to_uv\" is given twice: here, and as {} upgraded into it (a file older than \
                 version 2.0.0)",
                given.join(", ")
            ),
        ));
    }
    let [uoffset, voffset, uscale, vscale] = values;
    let m = tf::scale(DVec3::new(uscale, vscale, 1.0))
        * tf::translate(DVec3::new(uoffset, voffset, 0.0));
    let at = &node.props[first];
    let prop = Prop {
        name: "to_uv".into(),
        written: Some(given.join(", ")),
        tag: "transform".into(),
        value: Value::Transform(m),
        loc: at.loc,
        desc: at.desc.clone(),
    };
    node.props
        .retain(|p| !UV_PROPERTIES.iter().any(|(name, _)| p.name == *name));
    node.props.push(prop);
    Ok(())
}

/// The echo of a name for messages: `intIOR (int_ior)` when the upgrade renamed it.
pub(super) fn shown(name: &str, written: Option<&str>) -> String {
    match written {
        Some(w) => format!("{} ({})", echo(w), echo(name)),
        None => echo(name).to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::camel_to_snake;

    /// Mitsuba's conversion, on the names of published 0.x scenes and its edge cases.
    #[test]
    fn camel_case_as_mitsuba_converts_it() {
        for (old, new) in [
            ("intIOR", "int_ior"),
            ("extIOR", "ext_ior"),
            ("toWorld", "to_world"),
            ("sampleCount", "sample_count"),
            ("fovAxis", "fov_axis"),
            ("maxDepth", "max_depth"),
            ("rrDepth", "rr_depth"),
            ("diffuseReflectance", "diffuse_reflectance"),
            ("specularReflectance", "specular_reflectance"),
            ("alphaU", "alpha_u"),
            ("intIORValue", "int_iorvalue"),
            ("fooBarBaz", "foo_bar_baz"),
            ("MaxDepth", "Max_depth"),
            ("HDRFile", "HDRFile"),
            ("sample2Count", "sample2Count"),
            ("uv2Offset", "uv2Offset"),
            ("uoffset", "uoffset"),
            ("int_ior", "int_ior"),
            ("to_world", "to_world"),
            ("a", "a"),
            ("", ""),
            ("éA", "éA"),
            ("aÉb", "aÉb"),
        ] {
            assert_eq!(camel_to_snake(old), new, "{old}");
        }
    }
}
