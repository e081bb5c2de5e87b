//! Output sets: the files one command writes together (a render's EXR, PNG and JSON; a merge's
//! EXR and PNG) land as one set or not at all, and no two writers mix their files.
//!
//! How a set is written ([`write_set`]), all in the destination's folder:
//! 1. Refuse a destination that is a directory, before anything is written.
//! 2. Lock the folder (`flock` on the directory itself, so no lock file is left beside the
//!    outputs): concurrent writers into one folder write and commit one after the other (a
//!    render holds it only while writing its files, not while rendering).
//! 3. Under the lock, remove what a killed writer left (`.STEM.refray-tmp-*`, `.STEM.refray-old-*`).
//! 4. Write each file's bytes to a temporary created exclusively (`O_CREAT | O_EXCL`, which
//!    never follows a link) and fsync it.
//! 5. Commit: hard-link each existing destination to a backup, rename the temporaries over the
//!    destinations in order (EXR, PNG, JSON: the sidecar, which records the SHA-256 of the
//!    others, comes last), fsync the folder, then drop the backups. If a rename or the fsync
//!    fails, the backups are renamed back, so the previous set is whole again.
//!
//! Temporaries and backups are registered while they exist; on SIGTERM, SIGINT or SIGHUP
//! ([`clean_up_on_signals`]) a handler thread waits until no commit is in progress, removes them
//! and exits with 128 + the signal number, so a kill leaves the previous set or the new one.
//! Only an uncatchable kill (SIGKILL, power loss) in the microseconds of step 5 can leave a mixed
//! set; a reader tells by checking the hashes in the sidecar against the files.
//!
//! Stop points ([`stop_point`]): a test names one stage of a command in [`STOP_AT_ENV`]; the
//! process stops there and says so on stderr, so that the test can signal it at that moment,
//! whatever the machine's speed, and check what the folder holds afterwards.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, OnceLock, PoisonError};

use anyhow::{Context, bail};

/// Temporaries and backups that exist right now: what a signal handler must remove.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Makes temporary names unique within this process (with the pid, across processes).
static NEXT_NAME: AtomicU64 = AtomicU64::new(0);

/// The environment variable naming the stage a process stops at ([`stop_point`]); for tests.
pub const STOP_AT_ENV: &str = "REFRAY_STOP_AT";

/// The stage [`STOP_AT_ENV`] names, read once.
static STOP_AT: OnceLock<Option<String>> = OnceLock::new();

/// Whether a thread has stopped at the stage already (a stage stops the process once).
static STOPPED: AtomicBool = AtomicBool::new(false);

/// Set, and waited for, when the signal handler has received a signal: it releases a stop
/// inside the commit, which the handler waits for.
static SIGNALLED: (Mutex<bool>, Condvar) = (Mutex::new(false), Condvar::new());

/// Where a command is: if [`STOP_AT_ENV`] names `stage`, the first thread to reach it writes
/// `refray: stopped at STAGE` to stderr and waits there, for a test to signal the process at
/// that moment. A stop outside the commit waits for ever (the signal handler exits the
/// process); a stop inside it (`in_commit`, holding [`PENDING`]) goes on once a signal has
/// arrived, since the handler waits for the commit. Without the variable, nothing happens.
///
/// The stages: `loaded` (the scene read), `tile` (the first tile rendered), `rendered` (the
/// image complete, before encoding), then in [`write_set`] `locked` (the folder locked and
/// left-overs removed), `written-K` (the K-th temporary written and synced, from 0),
/// `renamed-K` (the K-th file renamed into place, inside the commit) and `committed`.
pub fn stop_point(stage: &str, in_commit: bool) {
    let Some(at) = STOP_AT.get_or_init(|| std::env::var(STOP_AT_ENV).ok()) else {
        return;
    };
    if at != stage || STOPPED.swap(true, Ordering::SeqCst) {
        return;
    }
    {
        let mut err = std::io::stderr().lock();
        let _ = writeln!(err, "refray: stopped at {stage}");
        let _ = err.flush();
    }
    if !in_commit {
        loop {
            std::thread::park();
        }
    }
    let (flag, arrived) = &SIGNALLED;
    let mut signalled = flag.lock().unwrap_or_else(PoisonError::into_inner);
    while !*signalled {
        signalled = arrived
            .wait(signalled)
            .unwrap_or_else(PoisonError::into_inner);
    }
}

/// [`stop_point`] of `stage` followed by `-K`.
fn stop_point_k(stage: &str, k: usize, in_commit: bool) {
    if STOP_AT.get().is_some_and(Option::is_none) {
        return;
    }
    stop_point(&format!("{stage}-{k}"), in_commit);
}

fn pending() -> MutexGuard<'static, Vec<PathBuf>> {
    PENDING.lock().unwrap_or_else(PoisonError::into_inner)
}

fn register(path: &Path) {
    pending().push(path.to_path_buf());
}

fn unregister(list: &mut Vec<PathBuf>, path: &Path) {
    list.retain(|p| p != path);
}

/// The steps of [`write_set`], at which a unit test can make it fail.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(not(test), allow(dead_code))]
enum Step {
    Create,
    Write,
    Sync,
    Backup,
    Rename,
    SyncDir,
}

#[cfg(test)]
thread_local! {
    /// The step (and file index) at which the next [`write_set`] on this thread fails.
    static FAULT: std::cell::Cell<Option<(Step, usize)>> = const { std::cell::Cell::new(None) };
}

/// An injected failure at `step` of file `k` (unit tests only; a no-op otherwise).
#[cfg(test)]
fn fault(step: Step, k: usize) -> std::io::Result<()> {
    if FAULT.with(std::cell::Cell::get) == Some((step, k)) {
        return Err(std::io::Error::other(format!(
            "injected failure at {step:?} {k}"
        )));
    }
    Ok(())
}

#[cfg(not(test))]
#[inline]
#[allow(clippy::unnecessary_wraps)]
fn fault(_step: Step, _k: usize) -> std::io::Result<()> {
    Ok(())
}

/// The folder of `path` ("." for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The hidden names of a set beside `first`: its folder and the prefix of its helper files.
fn set_names(first: &Path) -> anyhow::Result<(PathBuf, String)> {
    let stem = first
        .file_stem()
        .with_context(|| format!("{}: not a file name", first.display()))?;
    Ok((
        folder_of(first).to_path_buf(),
        format!(".{}.refray-", stem.to_string_lossy()),
    ))
}

/// Creates a new file that did not exist (never following a link), registered for cleanup.
fn create_unique(
    dir: &Path,
    prefix: &str,
    kind: &str,
    name: &str,
) -> std::io::Result<(PathBuf, File)> {
    loop {
        let n = NEXT_NAME.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!("{prefix}{kind}-{}-{n}-{name}", std::process::id()));
        // Registered before it exists, so that a signal between the two cannot miss it.
        register(&path);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(f) => return Ok((path, f)),
            Err(e) => {
                unregister(&mut pending(), &path);
                if e.kind() != std::io::ErrorKind::AlreadyExists {
                    return Err(e);
                }
            }
        }
    }
}

/// Removes the helper files a killed writer of this set left behind (called under its lock).
fn remove_stale(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let stale = ["tmp-", "old-"]
            .iter()
            .any(|kind| name.starts_with(&format!("{prefix}{kind}")));
        if stale && entry.file_type().is_ok_and(|t| !t.is_dir()) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Locks the folder `dir`, waiting for any other writer into it.
fn lock(dir: &Path) -> anyhow::Result<File> {
    let file =
        File::open(dir).with_context(|| format!("cannot open the folder {}", dir.display()))?;
    file.lock()
        .with_context(|| format!("cannot lock the folder {}", dir.display()))?;
    Ok(file)
}

/// Writes `files` (destination, bytes) as one set, as the module doc describes. All
/// destinations must be in one folder.
///
/// # Errors
/// If a destination is a directory, or any write, fsync or rename fails; then the previous
/// files are in place again and no temporary is left.
pub fn write_set(files: &[(&Path, &[u8])]) -> anyhow::Result<()> {
    let Some(&(first, _)) = files.first() else {
        return Ok(());
    };
    let (dir, prefix) = set_names(first)?;
    for (path, _) in files {
        if folder_of(path) != dir {
            bail!(
                "{} and {} must be written to the same folder",
                first.display(),
                path.display()
            );
        }
        if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir()) {
            bail!("cannot write {}: it is a directory", path.display());
        }
    }
    let _lock = lock(&dir)?;
    remove_stale(&dir, &prefix);
    stop_point("locked", false);

    let mut temps: Vec<PathBuf> = Vec::with_capacity(files.len());
    let written = (|| -> anyhow::Result<()> {
        for (k, (path, bytes)) in files.iter().enumerate() {
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            let context = || format!("cannot write {}", path.display());
            fault(Step::Create, k).with_context(context)?;
            let (tmp, mut file) =
                create_unique(&dir, &prefix, "tmp", &name).with_context(context)?;
            temps.push(tmp);
            fault(Step::Write, k).with_context(context)?;
            file.write_all(bytes).with_context(context)?;
            fault(Step::Sync, k).with_context(context)?;
            file.sync_all().with_context(context)?;
            stop_point_k("written", k, false);
        }
        Ok(())
    })();
    if let Err(e) = written {
        let mut list = pending();
        for tmp in &temps {
            let _ = std::fs::remove_file(tmp);
            unregister(&mut list, tmp);
        }
        return Err(e);
    }
    commit(files, &temps, &dir, &prefix)?;
    stop_point("committed", false);
    Ok(())
}

/// Step 5 of the module doc; holds [`PENDING`] throughout so that a signal waits for it.
fn commit(
    files: &[(&Path, &[u8])],
    temps: &[PathBuf],
    dir: &Path,
    prefix: &str,
) -> anyhow::Result<()> {
    let mut list = pending();
    let mut backups: Vec<Option<PathBuf>> = Vec::with_capacity(files.len());
    let mut renamed = 0;
    let result = (|| -> anyhow::Result<()> {
        for (k, (path, _)) in files.iter().enumerate() {
            let exists = std::fs::symlink_metadata(path).is_ok();
            if !exists {
                backups.push(None);
                continue;
            }
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            let backup = loop {
                let n = NEXT_NAME.fetch_add(1, Ordering::Relaxed);
                let b = dir.join(format!("{prefix}old-{}-{n}-{name}", std::process::id()));
                if std::fs::symlink_metadata(&b).is_err() {
                    break b;
                }
            };
            list.push(backup.clone());
            let linked = fault(Step::Backup, k).and_then(|()| std::fs::hard_link(path, &backup));
            if let Err(e) = linked {
                unregister(&mut list, &backup);
                return Err(e)
                    .with_context(|| format!("cannot keep the previous {}", path.display()));
            }
            backups.push(Some(backup));
        }
        for (k, ((path, _), tmp)) in files.iter().zip(temps).enumerate() {
            fault(Step::Rename, k)
                .and_then(|()| std::fs::rename(tmp, path))
                .with_context(|| format!("cannot move the new file into {}", path.display()))?;
            renamed += 1;
            stop_point_k("renamed", k, true);
        }
        fault(Step::SyncDir, 0)
            .and_then(|()| File::open(dir)?.sync_all())
            .with_context(|| format!("cannot sync the folder {}", dir.display()))
    })();
    if result.is_err() {
        // Put the previous set back: restore what was replaced, remove what was new.
        for (k, (path, _)) in files.iter().enumerate().take(renamed) {
            match backups.get(k) {
                Some(Some(backup)) => {
                    let _ = std::fs::rename(backup, path);
                }
                _ => {
                    let _ = std::fs::remove_file(path);
                }
            }
        }
        let _ = File::open(dir).and_then(|d| d.sync_all());
    }
    for path in temps.iter().chain(backups.iter().flatten()) {
        let _ = std::fs::remove_file(path);
        unregister(&mut list, path);
    }
    result
}

/// Writes one file atomically (a set of one).
///
/// # Errors
/// As [`write_set`].
pub fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_set(&[(path, bytes)])
}

/// Installs a handler thread for SIGTERM, SIGINT and SIGHUP that removes this process's
/// temporaries (after any commit in progress) and exits with 128 + the signal number; and
/// makes SIGXFSZ (a write past `ulimit -f`) an ordinary write error.
///
/// # Errors
/// If the handler cannot be installed.
pub fn clean_up_on_signals() -> anyhow::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    // A write past the file-size limit then fails with EFBIG, cleaned up as any failed write,
    // instead of killing the process.
    signal_hook::flag::register(SIGXFSZ, std::sync::Arc::default())
        .context("cannot install the signal handler")?;
    let mut signals = signal_hook::iterator::Signals::new([SIGTERM, SIGINT, SIGHUP])
        .context("cannot install the signal handler")?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                // A stop inside the commit goes on, so that the commit ends and frees the list.
                *SIGNALLED.0.lock().unwrap_or_else(PoisonError::into_inner) = true;
                SIGNALLED.1.notify_all();
                let list = pending();
                for path in list.iter() {
                    let _ = std::fs::remove_file(path);
                }
                std::process::exit(128 + signal);
            }
        })
        .context("cannot start the signal handler thread")?;
    Ok(())
}

/// The file at `path` identified by device and inode, if it exists (links followed).
fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// `path` made absolute with its folder's links resolved (the file itself need not exist).
fn canonical_name(path: &Path) -> PathBuf {
    let dir =
        std::fs::canonicalize(folder_of(path)).unwrap_or_else(|_| folder_of(path).to_path_buf());
    match path.file_name() {
        Some(name) => dir.join(name),
        None => dir,
    }
}

/// Refuses outputs that would replace an input or each other: compared as the same file
/// (device and inode, through any path, link or hard link) and as the same resolved name.
///
/// # Errors
/// Naming the output and the input it would overwrite.
pub fn refuse_overwrites(outputs: &[&Path], inputs: &[&Path]) -> anyhow::Result<()> {
    for (i, out) in outputs.iter().enumerate() {
        let out_name = canonical_name(out);
        let out_id = identity(out);
        for input in inputs {
            if canonical_name(input) == out_name || (out_id.is_some() && out_id == identity(input))
            {
                bail!(
                    "refusing to write {}: it is the input {}",
                    out.display(),
                    input.display()
                );
            }
        }
        for other in &outputs[..i] {
            if canonical_name(other) == out_name || (out_id.is_some() && out_id == identity(other))
            {
                bail!(
                    "{} and {} are the same file; give different outputs",
                    other.display(),
                    out.display()
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("refray-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    const STEPS: [Step; 6] = [
        Step::Create,
        Step::Write,
        Step::Sync,
        Step::Backup,
        Step::Rename,
        Step::SyncDir,
    ];

    /// A failure injected at every step of every file leaves the previous set, byte for byte,
    /// and nothing beside it; without a failure the new set lands whole.
    #[test]
    fn a_failure_at_any_step_leaves_the_previous_set() {
        let dir = scratch("faults");
        let names = ["x.exr", "x.png", "x.json"].map(|n| dir.join(n));
        let set = |tag: &str| -> Vec<Vec<u8>> {
            names
                .iter()
                .map(|n| format!("{tag} {}", n.display()).into_bytes())
                .collect()
        };
        let write = |contents: &[Vec<u8>]| {
            let files: Vec<(&Path, &[u8])> = names
                .iter()
                .zip(contents)
                .map(|(n, c)| (n.as_path(), c.as_slice()))
                .collect();
            write_set(&files)
        };
        let read = || -> Vec<Vec<u8>> { names.iter().map(|n| std::fs::read(n).unwrap()).collect() };
        write(&set("old")).unwrap();
        let mut injected = 0;
        for step in STEPS {
            for k in 0..3 {
                FAULT.with(|f| f.set(Some((step, k))));
                let r = write(&set("new"));
                FAULT.with(|f| f.set(None));
                if step == Step::SyncDir && k > 0 {
                    assert!(r.is_ok());
                    write(&set("old")).unwrap();
                    continue;
                }
                let e = r.expect_err("an injected failure must fail the write");
                assert!(format!("{e:#}").contains("injected"), "{e:#}");
                injected += 1;
                assert_eq!(read(), set("old"), "after a failure at {step:?} {k}");
                assert_eq!(
                    listing(&dir),
                    ["x.exr", "x.json", "x.png"],
                    "after a failure at {step:?} {k}"
                );
                assert!(!pending().iter().any(|p| p.starts_with(&dir)));
            }
        }
        assert_eq!(injected, 16);
        write(&set("new")).unwrap();
        assert_eq!(read(), set("new"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A first write with no previous set that fails leaves nothing at all.
    #[test]
    fn a_failed_first_write_leaves_nothing() {
        let dir = scratch("first");
        let (a, b) = (dir.join("y.exr"), dir.join("y.png"));
        for step in STEPS {
            FAULT.with(|f| f.set(Some((step, 1))));
            let r = write_set(&[(&a, b"a"), (&b, b"b")]);
            FAULT.with(|f| f.set(None));
            // Without a previous file there is no backup to fail; the folder's fsync comes last.
            if step == Step::Backup || step == Step::SyncDir {
                assert!(r.is_ok(), "{step:?}");
                std::fs::remove_file(&a).unwrap();
                std::fs::remove_file(&b).unwrap();
                continue;
            }
            assert!(r.is_err(), "{step:?}");
            assert_eq!(listing(&dir), Vec::<String>::new(), "{step:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A link planted at a helper name is never followed: its target stays as it was.
    #[test]
    fn planted_links_are_not_followed() {
        let dir = scratch("links");
        let victim = dir.join("victim");
        std::fs::write(&victim, "keep").unwrap();
        // A stale temporary name that is a link: removed (the link, not its target).
        let planted = dir.join(format!(".z.refray-tmp-{}-0-z.exr", std::process::id()));
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
        write_file(&dir.join("z.exr"), b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert_eq!(listing(&dir), ["victim", "z.exr"]);
        // A link at the destination is replaced, not written through.
        std::fs::remove_file(dir.join("z.exr")).unwrap();
        std::os::unix::fs::symlink(&victim, dir.join("z.exr")).unwrap();
        write_file(&dir.join("z.exr"), b"newer").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        assert_eq!(std::fs::read(dir.join("z.exr")).unwrap(), b"newer");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn outputs_over_inputs_are_refused_through_any_path() {
        let dir = scratch("inputs");
        let scene = dir.join("scene.json");
        std::fs::write(&scene, "{}").unwrap();
        let sub = dir.join("sub");
        std::fs::create_dir(&sub).unwrap();
        std::fs::hard_link(&scene, sub.join("hard.json")).unwrap();
        std::os::unix::fs::symlink(&dir, dir.join("alias")).unwrap();
        let via_alias = dir.join("alias/scene.json");
        for out in [
            scene.clone(),
            via_alias,
            sub.join("hard.json"),
            sub.join("../scene.json"),
        ] {
            let e = refuse_overwrites(&[&out], &[&scene]).unwrap_err();
            assert!(e.to_string().contains("is the input"), "{e}");
        }
        refuse_overwrites(&[&dir.join("scene.exr")], &[&scene]).unwrap();
        let e =
            refuse_overwrites(&[&dir.join("a.png"), &dir.join("alias/a.png")], &[]).unwrap_err();
        assert!(e.to_string().contains("same file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
