//! Named indices of refraction, as Mitsuba 3's tables.
//!
//! Dielectrics (`include/mitsuba/render/ior.h`): measurements at ~589 nm between 0 and 20 °C
//! (mostly from Hecht, *Optics*). Mitsuba stores them as f32 and looks names up
//! case-insensitively; so does refray.
//!
//! Conductors (Mitsuba's `data/ior/<name>.{eta,k}.spd`, measured spectra from the Luxpop
//! database after Palik et al.): Mitsuba's RGB variants reduce each spectrum to RGB with
//! `spectrum_list_to_srgb`, not D65-weighted and unbounded; refray embeds the results of its
//! own conversion of the same spectra ([`super::conductor_iors`]). Names are case-sensitive
//! (they are file names in Mitsuba).

use glam::Vec3;

use super::conductor_iors::CONDUCTOR_IORS;

/// Mitsuba's IOR table, in its order.
pub const NAMED_IORS: [(&str, f32); 23] = [
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// The IOR of a named material (case-insensitive), or `None` if Mitsuba does not know it.
#[must_use]
pub fn lookup_ior(name: &str) -> Option<f32> {
    let lower = name.to_lowercase();
    NAMED_IORS
        .iter()
        .find(|(n, _)| *n == lower)
        .map(|&(_, v)| v)
}

/// The known names, comma-separated, for error messages.
#[must_use]
pub fn ior_names() -> String {
    NAMED_IORS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The RGB `(eta, k)` of one of Mitsuba's named conductor materials (case-sensitive), or
/// `None` if Mitsuba has no data for it.
#[must_use]
pub fn conductor_ior(name: &str) -> Option<(Vec3, Vec3)> {
    CONDUCTOR_IORS
        .binary_search_by(|(n, _, _)| (*n).cmp(name))
        .ok()
        .map(|i| {
            let (_, eta, k) = CONDUCTOR_IORS[i];
            (Vec3::from(eta), Vec3::from(k))
        })
}

/// The conductor material names, comma-separated, for error messages.
#[must_use]
pub fn conductor_names() -> String {
    CONDUCTOR_IORS
        .iter()
        .map(|(n, _, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every material's RGB eta and k equal what Mitsuba 3.9.1 itself uses
    /// (`tests/fixtures/conductors.json`, read back from Mitsuba by
    /// `validation/spectrum_fixture.py`), to within f32 rounding of the same sums.
    #[test]
    fn conductor_materials_match_mitsuba() {
        let fixture: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/fixtures/conductors.json")).unwrap();
        let rows = fixture["conductors"].as_array().unwrap();
        assert_eq!(rows.len(), CONDUCTOR_IORS.len());
        let vec = |v: &serde_json::Value| {
            let a: Vec<f32> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect();
            Vec3::new(a[0], a[1], a[2])
        };
        for row in rows {
            let name = row["material"].as_str().unwrap();
            let (eta, k) = conductor_ior(name).unwrap_or_else(|| panic!("{name} missing"));
            for (got, want, what) in [(eta, vec(&row["eta"]), "eta"), (k, vec(&row["k"]), "k")] {
                let err = (got - want).abs().max_element();
                assert!(
                    err <= 2e-6 * want.abs().max_element().max(1.0),
                    "{name} {what}: refray {got}, Mitsuba {want}"
                );
            }
        }
        // Gold at normal incidence is gold-coloured.
        let (eta, k) = conductor_ior("Au").unwrap();
        assert!(
            (eta - Vec3::new(0.143036, 0.375307, 1.442045))
                .abs()
                .max_element()
                < 1e-6
        );
        assert!(
            (k - Vec3::new(3.982997, 2.385556, 1.603359))
                .abs()
                .max_element()
                < 1e-6
        );
        assert_eq!(conductor_ior("au"), None);
    }

    #[test]
    fn defaults_of_the_dielectric() {
        assert_eq!(lookup_ior("BK7"), Some(1.5046));
        assert_eq!(lookup_ior("air"), Some(1.000277));
        assert_eq!(lookup_ior("glass"), None);
    }
}
