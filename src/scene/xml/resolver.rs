//! Where relative file names in a scene point: Mitsuba's `FileResolver` and the names of
//! included files in error messages.
//!
//! Mitsuba 3.9.1 conventions followed (`src/core/fresolver.cpp`, `src/core/parser.cpp`,
//! `src/core/python/parser.cpp`):
//! - A resolver is an ordered list of directories. A relative name resolves to the first
//!   `dir/name` that exists; if none does, to the name as given (so the error names it). An
//!   absolute name is used as it is.
//! - Loading a file starts from the working directory and puts the scene file's directory
//!   before it; each `<path value>` is put before all earlier entries. The priority is
//!   therefore: later `<path>` > earlier `<path>` > the scene's directory > the working
//!   directory.
//! - Plugin files (meshes) are resolved after the whole file is parsed, with the main file's
//!   final list, so a `<path>` written after a shape still applies to it. `<include>` is
//!   resolved while parsing, with the including file's directory first.
//!
//! A directory already listed is moved to the front rather than listed twice (which finds the
//! same files), and a name is looked up once per list ([`FileResolver::resolve`] remembers it),
//! so that resolving costs at most one look per listed directory for each distinct name.
//!
//! An included file's locations carry its name ([`file_name`]): names are interned once per
//! process, so that locations stay `Copy` and every error names the file it is about.

use std::cell::{Cell, RefCell};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::{Mutex, OnceLock};

/// Mitsuba's `FileResolver`: directories searched in order for relative names.
#[derive(Clone, Debug, Default)]
pub(super) struct FileResolver {
    dirs: Vec<PathBuf>,
    /// The names resolved with this list of directories, and where they pointed.
    resolved: RefCell<HashMap<PathBuf, PathBuf>>,
    /// The directories looked in so far, by this resolver and every clone of it.
    looks: Rc<Cell<u64>>,
}

impl FileResolver {
    /// The resolver a scene file starts with: its directory, then the working directory.
    pub(super) fn for_scene(scene_dir: &Path) -> Self {
        let mut r = Self {
            dirs: vec![PathBuf::from(".")],
            resolved: RefCell::default(),
            looks: Rc::default(),
        };
        r.prepend(scene_dir.to_path_buf());
        r
    }

    /// Puts `dir` before every directory already listed (moving it there if it is listed).
    pub(super) fn prepend(&mut self, dir: PathBuf) {
        self.dirs.retain(|d| *d != dir);
        self.dirs.insert(0, dir);
        self.resolved.get_mut().clear();
    }

    /// How many directories are listed.
    pub(super) fn len(&self) -> usize {
        self.dirs.len()
    }

    /// The directories looked in so far to resolve names, by this resolver and its clones.
    pub(super) fn looks(&self) -> u64 {
        self.looks.get()
    }

    /// Whether `dir` is listed.
    pub(super) fn lists(&self, dir: &Path) -> bool {
        self.dirs.iter().any(|d| d == dir)
    }

    /// The first `dir/name` that exists, or `name` itself if it is absolute or none exists.
    pub(super) fn resolve(&self, name: &Path) -> PathBuf {
        if name.is_absolute() {
            return name.to_path_buf();
        }
        if let Some(p) = self.resolved.borrow().get(name) {
            return p.clone();
        }
        let p = self
            .dirs
            .iter()
            .map(|d| d.join(name))
            .find(|p| {
                self.looks.set(self.looks.get() + 1);
                p.exists()
            })
            .unwrap_or_else(|| name.to_path_buf());
        self.resolved
            .borrow_mut()
            .insert(name.to_path_buf(), p.clone());
        p
    }

    /// The directories, highest priority first and each once, for error messages.
    pub(super) fn describe(&self) -> String {
        let mut dirs: Vec<String> = Vec::new();
        for d in &self.dirs {
            let d = format!("\"{}\"", d.display());
            if !dirs.contains(&d) {
                dirs.push(d);
            }
        }
        dirs.join(", ")
    }
}

/// The name of an included file as a `'static` string, stored once per distinct name.
pub(super) fn file_name(name: &str) -> &'static str {
    static NAMES: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut names = NAMES
        .get_or_init(Mutex::default)
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(n) = names.get(name) {
        return n;
    }
    let n: &'static str = Box::leak(name.to_owned().into_boxed_str());
    names.insert(n);
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn later_directories_win_and_missing_names_stay_as_given() {
        let root = std::env::temp_dir().join(format!("refray-resolver-{}", std::process::id()));
        let (a, b) = (root.join("a"), root.join("b"));
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        std::fs::write(a.join("m.ply"), "").unwrap();
        std::fs::write(b.join("m.ply"), "").unwrap();
        std::fs::write(a.join("only-a.ply"), "").unwrap();
        let mut r = FileResolver::for_scene(&a);
        assert_eq!(r.resolve(Path::new("m.ply")), a.join("m.ply"));
        r.prepend(b.clone());
        assert_eq!(r.resolve(Path::new("m.ply")), b.join("m.ply"));
        assert_eq!(r.resolve(Path::new("only-a.ply")), a.join("only-a.ply"));
        assert_eq!(r.resolve(Path::new("none.ply")), PathBuf::from("none.ply"));
        let abs = root.join("none.ply");
        assert_eq!(r.resolve(&abs), abs);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn file_names_are_interned() {
        let a = file_name("x/inc.xml");
        let b = file_name(&String::from("x/inc.xml"));
        assert!(std::ptr::eq(a, b));
    }
}
