//! Quantities the renderer and the Python validation must agree on, and the schema versions
//! of the JSON files they exchange.
//!
//! They are defined once, in `conventions.json` at the repository root: this module compiles
//! that file in, and the validation scripts read the same file (`validation/reference.py`).
//! A JSON file rather than Rust constants because Python has to read it too, and a shared data
//! file is the one place both languages can read without either generating code for the other.

use std::sync::LazyLock;

use glam::Vec3;
use serde::Deserialize;

/// The conventions file, as compiled in.
pub const SOURCE: &str = include_str!("../conventions.json");

/// Everything `conventions.json` defines (its `…_why` texts are for readers, not parsed).
#[derive(Clone, Debug, Deserialize)]
pub struct Conventions {
    /// The offset in the relative MSE, mean (t − r)² / (r² + offset).
    pub rel_mse_offset: f64,
    pub schema_version: SchemaVersions,
    pub conductors: Conductors,
}

/// The `schema_version` each exchanged JSON file must carry.
#[derive(Clone, Copy, Debug, Deserialize)]
pub struct SchemaVersions {
    /// The JSON sidecar of a render (`OUT.json`).
    pub render_sidecar: u32,
    /// `manifest.json` of `refray references`.
    pub reference_manifest: u32,
    /// `validation/report/summary.json`, written by `validation/validate.py`.
    pub validation_summary: u32,
}

/// The metals of the validation scenes.
#[derive(Clone, Copy, Debug, Deserialize)]
pub struct Conductors {
    pub gold: Conductor,
    pub aluminium: Conductor,
    pub chromium: Conductor,
}

/// RGB complex index of refraction η + ik, relative to vacuum.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct Conductor {
    eta: [f32; 3],
    k: [f32; 3],
}

impl Conductor {
    #[must_use]
    pub fn eta(&self) -> Vec3 {
        Vec3::from(self.eta)
    }

    #[must_use]
    pub fn k(&self) -> Vec3 {
        Vec3::from(self.k)
    }
}

impl Conductors {
    /// (name, η + ik) of each metal, in a fixed order.
    #[must_use]
    pub fn all(&self) -> [(&'static str, Conductor); 3] {
        [
            ("gold", self.gold),
            ("aluminium", self.aluminium),
            ("chromium", self.chromium),
        ]
    }
}

/// The conventions (parsed once).
///
/// # Panics
/// Never for a checked-in `conventions.json`: a unit test parses it.
#[must_use]
pub fn get() -> &'static Conventions {
    static PARSED: LazyLock<Conventions> = LazyLock::new(|| {
        serde_json::from_str(SOURCE).expect("conventions.json is valid (see its unit test)")
    });
    &PARSED
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_conventions_file_parses() {
        let c: super::Conventions = serde_json::from_str(super::SOURCE).unwrap();
        assert!(c.rel_mse_offset > 0.0);
        assert!(c.conductors.gold.k().min_element() > 0.0);
    }
}
