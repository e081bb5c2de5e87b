//! Where relative file names in a scene point: Mitsuba's `FileResolver`, the record of every
//! file a scene is read from, and the names of included files in error messages.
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
//! Every file the loader reads is found through [`FileResolver::find_file`], which refuses a
//! name that is no regular file (a directory, a device, a pipe: saying which) before anything
//! opens it, and records the file: the resolver and its clones share one list, which the loader
//! returns as the scene's inputs (no output may replace them, and they are hashed).
//!
//! A directory already listed is moved to the front rather than listed twice (which finds the
//! same files), and a name is looked up once per list ([`FileResolver::resolve`] remembers it),
//! so that resolving costs at most one look per listed directory for each distinct name.
//!
//! An included file's locations carry its name ([`file_name`]): names are interned once per
//! process, so that locations stay `Copy` and every error names the file it is about.

use std::cell::{Cell, RefCell};
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::{Mutex, OnceLock};

use crate::scene::error::echo_path;

/// Mitsuba's `FileResolver`: directories searched in order for relative names. Clones share
/// the record of the files found.
#[derive(Clone, Debug, Default)]
pub(super) struct FileResolver {
    dirs: Vec<PathBuf>,
    found: Rc<RefCell<Found>>,
    /// The names resolved with this list of directories, and where they pointed.
    resolved: RefCell<HashMap<PathBuf, PathBuf>>,
    /// The directories looked in so far, by this resolver and every clone of it.
    looks: Rc<Cell<u64>>,
}

/// The files found so far, in the order first found, each once.
#[derive(Debug, Default)]
struct Found {
    files: Vec<PathBuf>,
    /// Their canonical names.
    seen: HashSet<PathBuf>,
}

/// Why a name gives no file to read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) enum NoFile {
    /// Nothing exists under the name in any directory searched (the path tried last).
    Missing(PathBuf),
    /// Something exists, but it is not a regular file: `what` it is ("a directory", ...), and
    /// where a link leads.
    NotAFile {
        path: PathBuf,
        what: &'static str,
        link_to: Option<PathBuf>,
    },
}

impl fmt::Display for NoFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NoFile::Missing(path) => write!(f, "{} not found", echo_path(path)),
            NoFile::NotAFile {
                path,
                what,
                link_to,
            } => {
                write!(f, "{}", echo_path(path))?;
                if let Some(target) = link_to {
                    write!(f, " (a link to {})", echo_path(target))?;
                }
                write!(f, " is {what}, not a file")
            }
        }
    }
}

/// What `meta` (links followed) describes, if it is not a regular file.
fn not_a_file(meta: &std::fs::Metadata) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    Some(if t.is_file() {
        return None;
    } else if t.is_dir() {
        "a directory"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a named pipe (FIFO)"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    })
}

impl FileResolver {
    /// The resolver a scene file starts with: its directory, then the working directory.
    pub(super) fn for_scene(scene_dir: &Path) -> Self {
        let mut r = Self {
            dirs: vec![PathBuf::from(".")],
            found: Rc::default(),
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
    fn resolve(&self, name: &Path) -> PathBuf {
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

    /// The directory a `<path value>` names (found as a file is; not an input).
    pub(super) fn find_dir(&self, name: &Path) -> PathBuf {
        self.resolve(name)
    }

    /// The file `name` names, to be read: the first `dir/name` that exists (or `name` itself if
    /// it is absolute), which must be a regular file or a link to one. It is recorded as an
    /// input of the scene.
    ///
    /// # Errors
    /// [`NoFile::Missing`] if nothing exists under the name, [`NoFile::NotAFile`] if it is a
    /// directory, a device, a pipe or a socket (nothing opens it).
    pub(super) fn find_file(&self, name: &Path) -> Result<PathBuf, NoFile> {
        let path = self.resolve(name);
        let meta = std::fs::metadata(&path).map_err(|_| NoFile::Missing(path.clone()))?;
        if let Some(what) = not_a_file(&meta) {
            let is_link = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_symlink());
            return Err(NoFile::NotAFile {
                link_to: is_link.then(|| std::fs::canonicalize(&path).ok()).flatten(),
                path,
                what,
            });
        }
        let mut found = self.found.borrow_mut();
        // One entry per file, however it was named.
        if found
            .seen
            .insert(std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone()))
        {
            found.files.push(path.clone());
        }
        Ok(path)
    }

    /// Every file [`FileResolver::find_file`] found through this resolver or any clone of it,
    /// in the order first found, each once (by the name it was first found as).
    pub(super) fn found(&self) -> Vec<PathBuf> {
        self.found.borrow().files.clone()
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
    fn found_files_are_recorded_once_and_what_is_no_file_is_named() {
        let root = std::env::temp_dir().join(format!("refray-found-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(root.join("sub.ply")).unwrap();
        std::fs::write(root.join("m.ply"), "").unwrap();
        std::os::unix::fs::symlink("/dev/null", root.join("null.ply")).unwrap();
        let r = FileResolver::for_scene(&root);
        let mut clone = r.clone();
        clone.prepend(root.join("elsewhere"));
        assert_eq!(r.find_file(Path::new("m.ply")), Ok(root.join("m.ply")));
        assert_eq!(clone.find_file(Path::new("m.ply")), Ok(root.join("m.ply")));
        assert_eq!(
            r.find_file(Path::new("none.ply")),
            Err(NoFile::Missing(PathBuf::from("none.ply")))
        );
        let dir = r.find_file(Path::new("sub.ply")).unwrap_err();
        assert_eq!(
            dir.to_string(),
            format!(
                "{} is a directory, not a file",
                root.join("sub.ply").display()
            )
        );
        let link = r.find_file(Path::new("null.ply")).unwrap_err();
        assert_eq!(
            link.to_string(),
            format!(
                "{} (a link to /dev/null) is a character device, not a file",
                root.join("null.ply").display()
            )
        );
        assert_eq!(r.found(), [root.join("m.ply")]);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn file_names_are_interned() {
        let a = file_name("x/inc.xml");
        let b = file_name(&String::from("x/inc.xml"));
        assert!(std::ptr::eq(a, b));
    }
}
