//! Mitsuba 3 XML scene loading (interface only; the loader is being written).

use std::path::Path;

use super::Scene;

/// A scene file error.
#[derive(Debug)]
pub struct SceneError(pub String);

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SceneError {}

/// N for N×N samples: the smallest N with N² ≥ `sample_count`.
#[must_use]
pub fn samples_per_axis(sample_count: u32) -> u32 {
    let mut n = (f64::from(sample_count).sqrt() as u32).max(1);
    while n * n < sample_count {
        n += 1;
    }
    n
}

/// Loads a scene.
///
/// # Errors
/// Always, for now.
pub fn load_file(path: &Path, _defines: &[(String, String)]) -> Result<Scene, SceneError> {
    Err(SceneError(format!(
        "{}: the XML loader is not built yet",
        path.display()
    )))
}
