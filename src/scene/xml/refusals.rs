//! Why refray refuses the Mitsuba 3.9.1 plugins it does not read, and what to do instead: one
//! reason per kind of refusal ([`Reason::text`]), and one table of the plugins with a reason
//! ([`REFUSED`]). Every "unsupported … type" error of the loader is made here
//! ([`unsupported_type`]), so a plugin's message says in one line why refray cannot compute
//! it and what to use instead; a plugin not in the table (a typo, another renderer's name) gets
//! the list of what is supported alone.
//!
//! refray computes Whitted transport exactly (`docs/design.md` §1): delta lights, each
//! evaluated once, and smooth (delta) BSDF lobes traced ray by ray. What needs an integral over
//! a set of directions, positions or wavelengths is outside what a finite set of rays computes
//! exactly, so it is refused rather than approximated.

/// A kind of refusal: why refray cannot render the plugin, and what to do instead.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Reason {
    /// Lights with an extent (`area`, `directionalarea`).
    AreaLight,
    /// Environment lighting (`sunsky`, `timed_sunsky`).
    EnvironmentLight,
    /// BSDFs with glossy lobes (`roughconductor`, `principled`, `measured`, …).
    GlossyBsdf,
    /// Stochastic opacity (`mask`).
    Opacity,
    /// Participating media (`<medium>`, `<phase>`, `<volume>`, the `null` BSDF and the
    /// `volume` texture).
    Medium,
    /// Polarization (`polarizer`, `retarder`, `circular`).
    Polarization,
    /// Depth of field (`thinlens`).
    Aperture,
    /// Sensors that do not image the scene through one pinhole (`radiancemeter`, …).
    NotAPinholeImage,
    /// Spectral output (`specfilm`).
    Spectral,
    /// Plugins refray could compute but does not read yet.
    NotYet,
}

impl Reason {
    /// Why, and what to do instead: the one line every refusal of this kind carries.
    #[must_use]
    pub(super) fn text(self) -> &'static str {
        match self {
            Reason::AreaLight => {
                "an area light's radiance arrives from every point of its surface, an integral \
                 that Whitted transport with delta lights cannot compute exactly; replace it by \
                 a point or spot light, or render the scene with Mitsuba"
            }
            Reason::EnvironmentLight => {
                "environment lighting is an integral over the sky's directions, which Whitted \
                 transport with delta lights cannot compute exactly; use a directional light \
                 for the sun (and a constant or envmap background), or render the scene with \
                 Mitsuba"
            }
            Reason::GlossyBsdf => {
                "a rough or measured BSDF's glossy lobe is an integral over directions that no \
                 finite set of rays computes exactly; replace it by a smooth BSDF (diffuse, \
                 conductor, dielectric, plastic), or render the scene with Mitsuba"
            }
            Reason::Opacity => {
                "Mitsuba renders an opacity mask as a random pass-through, an average over \
                 samples rather than one exact value; remove the mask (or model the cut-out \
                 as geometry), or render the scene with Mitsuba"
            }
            Reason::Medium => {
                "participating media scatter light along every ray, an integral that Whitted \
                 transport does not compute; remove the medium, or render the scene with \
                 Mitsuba"
            }
            Reason::Polarization => {
                "polarization is not carried by Mitsuba's RGB variants, which refray matches; \
                 remove the element, or render the scene with a polarized Mitsuba variant"
            }
            Reason::Aperture => {
                "depth of field is an integral over the lens aperture, which no finite set of \
                 pinhole rays computes exactly; use a perspective sensor, or render the scene \
                 with Mitsuba"
            }
            Reason::NotAPinholeImage => {
                "refray renders images through one perspective or orthographic camera; render \
                 the scene with Mitsuba"
            }
            Reason::Spectral => {
                "refray renders RGB as Mitsuba's RGB variants do; use an hdrfilm, or render the \
                 scene with a spectral Mitsuba variant"
            }
            Reason::NotYet => {
                "refray does not read it yet; remove or replace it, or render the scene with \
                 Mitsuba"
            }
        }
    }
}

/// The Mitsuba 3.9.1 plugins refray refuses for a reason, by family (the element's tag) and
/// plugin name.
pub(super) const REFUSED: &[(&str, &str, Reason)] = &[
    ("emitter", "area", Reason::AreaLight),
    ("emitter", "directionalarea", Reason::AreaLight),
    ("emitter", "sunsky", Reason::EnvironmentLight),
    ("emitter", "timed_sunsky", Reason::EnvironmentLight),
    ("bsdf", "roughconductor", Reason::GlossyBsdf),
    ("bsdf", "roughdielectric", Reason::GlossyBsdf),
    ("bsdf", "roughplastic", Reason::GlossyBsdf),
    ("bsdf", "principled", Reason::GlossyBsdf),
    ("bsdf", "principledthin", Reason::GlossyBsdf),
    ("bsdf", "hair", Reason::GlossyBsdf),
    ("bsdf", "measured", Reason::GlossyBsdf),
    ("bsdf", "measured_polarized", Reason::GlossyBsdf),
    ("bsdf", "pplastic", Reason::GlossyBsdf),
    ("bsdf", "mask", Reason::Opacity),
    ("bsdf", "null", Reason::Medium),
    ("bsdf", "bumpmap", Reason::NotYet),
    ("bsdf", "normalmap", Reason::NotYet),
    ("bsdf", "polarizer", Reason::Polarization),
    ("bsdf", "retarder", Reason::Polarization),
    ("bsdf", "circular", Reason::Polarization),
    ("sensor", "thinlens", Reason::Aperture),
    ("sensor", "radiancemeter", Reason::NotAPinholeImage),
    ("sensor", "irradiancemeter", Reason::NotAPinholeImage),
    ("sensor", "distant", Reason::NotAPinholeImage),
    ("sensor", "batch", Reason::NotAPinholeImage),
    ("film", "specfilm", Reason::Spectral),
    ("texture", "volume", Reason::Medium),
    ("shape", "bsplinecurve", Reason::NotYet),
    ("shape", "linearcurve", Reason::NotYet),
    ("shape", "sdfgrid", Reason::NotYet),
    ("shape", "ellipsoids", Reason::NotYet),
    ("shape", "ellipsoidsmesh", Reason::NotYet),
    ("shape", "merge", Reason::NotYet),
];

/// The reason refray refuses the `tag` plugin `plugin`, if it has one.
#[must_use]
pub(super) fn reason(tag: &str, plugin: &str) -> Option<Reason> {
    REFUSED
        .iter()
        .find(|(t, p, _)| *t == tag && *p == plugin)
        .map(|&(_, _, r)| r)
}

/// The message refusing an element `<tag type="plugin">` refray does not read, of the family
/// `family` (as the message names it: "BSDF", "emitter", …), whose supported types are
/// `supported`: "unsupported {family} type", then the reason if the plugin has one, then the
/// supported set.
#[must_use]
pub(super) fn unsupported_type(tag: &str, plugin: &str, family: &str, supported: &str) -> String {
    match reason(tag, plugin) {
        Some(r) => format!(
            "unsupported {family} type: {}; refray supports {supported}",
            r.text()
        ),
        None => format!("unsupported {family} type; refray supports {supported}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each plugin is listed once, and every reason is used.
    #[test]
    fn the_table_lists_each_plugin_once_and_uses_every_reason() {
        for (i, (t, p, _)) in REFUSED.iter().enumerate() {
            assert!(
                !REFUSED[..i].iter().any(|(t2, p2, _)| t2 == t && p2 == p),
                "{t} {p} listed twice"
            );
        }
        for r in [
            Reason::AreaLight,
            Reason::EnvironmentLight,
            Reason::GlossyBsdf,
            Reason::Opacity,
            Reason::Polarization,
            Reason::Aperture,
            Reason::NotAPinholeImage,
            Reason::Spectral,
            Reason::NotYet,
            Reason::Medium,
        ] {
            assert!(REFUSED.iter().any(|&(_, _, x)| x == r), "{r:?} unused");
            assert!(!r.text().contains('\n'), "{r:?}: one line");
        }
    }

    #[test]
    fn a_known_plugin_says_why_and_an_unknown_one_lists_the_supported() {
        let m = unsupported_type("bsdf", "roughconductor", "BSDF", "diffuse");
        assert!(m.starts_with("unsupported BSDF type: a rough"), "{m}");
        assert!(m.contains("smooth BSDF") && m.ends_with("refray supports diffuse"));
        assert_eq!(
            unsupported_type("bsdf", "nope", "BSDF", "diffuse"),
            "unsupported BSDF type; refray supports diffuse"
        );
    }
}
