//! Named indices of refraction, as Mitsuba 3's table (`include/mitsuba/render/ior.h`).
//!
//! The values are measurements at ~589 nm between 0 and 20 °C (mostly from Hecht, *Optics*).
//! Mitsuba stores them as f32 and looks names up case-insensitively; so does refray.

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_of_the_dielectric() {
        assert_eq!(lookup_ior("BK7"), Some(1.5046));
        assert_eq!(lookup_ior("air"), Some(1.000277));
        assert_eq!(lookup_ior("glass"), None);
    }
}
