//! Every file `flockc` writes goes through [`Output`], so that no output destroys a file that
//! `flockc` does not own.
//!
//! - A regular file, or a path where nothing is yet, is replaced atomically: the bytes go to a
//!   temporary file in the same folder, which is flushed to disk and renamed over the target
//!   only when [`Output::commit`] is called. A failed, interrupted (Ctrl-C) or abandoned write
//!   removes the temporary file and leaves an earlier file at the path as it was; so does
//!   `kill -9`, which leaves at most a stray temporary file beside it. The target's permissions
//!   (and, where the process may, its owner) are kept.
//! - A symbolic link is followed, and its target is written as above; the link stays a link.
//! - A device, FIFO or socket (`/dev/null`, `/dev/stdout`, a named pipe) is written in place:
//!   renaming a regular file over `/dev/null` as root would replace the machine's null device.
//! - A folder is refused.
//!
//! [`check_distinct`] refuses one command's outputs that name the same file twice.

use std::collections::HashSet;
use std::fs::{File, Metadata, OpenOptions, Permissions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock, PoisonError};

/// Symbolic links followed before giving up (Linux's own limit).
const MAX_LINKS: usize = 40;

/// Writing an output failed.
#[derive(Debug, thiserror::Error)]
#[error("{action} {}: {source}", path.display())]
pub struct OutputError {
    /// What was being done: "creating", "writing", "replacing".
    action: &'static str,
    /// The path as the user named it.
    path: PathBuf,
    /// Why it failed.
    source: io::Error,
}

impl OutputError {
    fn new(action: &'static str, path: &Path, source: io::Error) -> Self {
        OutputError {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// One output file being written; see the [module docs](self). Nothing is visible at the path
/// until [`commit`](Output::commit) (for a device, the bytes go through as they are written).
pub struct Output {
    /// The path as the user named it, for messages.
    path: PathBuf,
    /// `None` only once committed.
    sink: Option<Sink>,
}

/// What the new file keeps of the one it replaces.
#[derive(Clone, Copy)]
struct Kept {
    mode: u32,
    uid: u32,
    gid: u32,
}

impl Kept {
    fn of(m: &Metadata) -> Kept {
        use std::os::unix::fs::MetadataExt as _;
        Kept {
            mode: m.mode() & 0o7777,
            uid: m.uid(),
            gid: m.gid(),
        }
    }
}

enum Sink {
    /// A temporary file beside `target`, renamed over it on commit.
    Replace {
        file: BufWriter<tempfile::NamedTempFile>,
        /// The resolved path the temporary file replaces.
        target: PathBuf,
        /// The permissions and owner of the file it replaces, to keep.
        existing: Option<Kept>,
    },
    /// A device, FIFO or socket, written in place.
    Direct(BufWriter<File>),
}

impl Output {
    /// Opens `path` for writing; see the [module docs](self) for what happens to each kind of
    /// file.
    pub fn create(path: impl AsRef<Path>) -> Result<Output, OutputError> {
        let path = path.as_ref();
        let fail = |action, e| OutputError::new(action, path, e);
        let (target, existing) = resolve(path).map_err(|e| fail("opening", e))?;
        let sink = match existing {
            Some(m) if m.is_dir() => {
                return Err(fail(
                    "writing",
                    io::Error::new(io::ErrorKind::IsADirectory, "it is a folder, not a file"),
                ));
            }
            Some(m) if !m.is_file() => {
                let file = OpenOptions::new()
                    .write(true)
                    .open(&target)
                    .map_err(|e| fail("opening", e))?;
                Sink::Direct(BufWriter::new(file))
            }
            existing => {
                let folder = match target.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p,
                    _ => Path::new("."),
                };
                let name = target
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                // Created as `File::create` would (0o666 less the umask); an existing file's
                // permissions are put back on commit.
                let file = tempfile::Builder::new()
                    .prefix(&format!(".{name}."))
                    .suffix(".flock-tmp")
                    .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
                    .tempfile_in(folder)
                    .map_err(|e| fail("creating a temporary file for", e))?;
                temporaries().insert(file.path().to_path_buf());
                Sink::Replace {
                    file: BufWriter::new(file),
                    target,
                    existing: existing.as_ref().map(Kept::of),
                }
            }
        };
        Ok(Output {
            path: path.to_path_buf(),
            sink: Some(sink),
        })
    }

    /// Finishes the output: flushes it and, for a file, syncs it to disk and renames it over
    /// the target, with the replaced file's permissions and owner.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let path = std::mem::take(&mut self.path);
        let fail = |action, e| OutputError::new(action, &path, e);
        match self.sink.take() {
            None => Ok(()),
            Some(Sink::Direct(mut file)) => file.flush().map_err(|e| fail("writing", e)),
            Some(Sink::Replace {
                file,
                target,
                existing,
            }) => {
                let file = file
                    .into_inner()
                    .map_err(|e| fail("writing", e.into_error()))?;
                let temporary = file.path().to_path_buf();
                let result = (|| {
                    file.as_file().sync_all()?;
                    if let Some(kept) = existing {
                        keep_owner_and_mode(file.as_file(), kept)?;
                    }
                    file.persist(&target).map_err(|e| e.error)?;
                    Ok(())
                })();
                temporaries().remove(&temporary);
                result.map_err(|e| fail("replacing", e))
            }
        }
    }

    /// Writes `bytes` as the whole output and commits it.
    pub fn write_all_and_commit(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), OutputError> {
        let mut out = Output::create(path)?;
        out.write_all(bytes)
            .map_err(|e| OutputError::new("writing", &out.path, e))?;
        out.commit()
    }
}

impl Output {
    fn writer(&mut self) -> io::Result<&mut dyn Write> {
        match &mut self.sink {
            Some(Sink::Replace { file, .. }) => Ok(file),
            Some(Sink::Direct(file)) => Ok(file),
            None => Err(io::Error::other("the output was already committed")),
        }
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer()?.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer()?.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.writer()?.flush()
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        // An output dropped without `commit` is abandoned: `NamedTempFile` removes its file;
        // forget it here too.
        if let Some(Sink::Replace { file, .. }) = &self.sink {
            temporaries().remove(file.get_ref().path());
        }
    }
}

/// Follows symbolic links from `path` to the file they lead to, and returns that path with
/// its metadata (`None` where nothing exists yet).
fn resolve(path: &Path) -> io::Result<(PathBuf, Option<Metadata>)> {
    let mut current = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match std::fs::symlink_metadata(&current) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&current)?;
                current = match current.parent() {
                    Some(folder) if link.is_relative() => folder.join(link),
                    _ => link,
                };
            }
            Ok(m) => return Ok((current, Some(m))),
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok((current, None)),
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::other(format!(
        "more than {MAX_LINKS} symbolic links in a row"
    )))
}

/// Gives the new file the replaced file's permissions, and its owner where the process may
/// (as root; otherwise the owner is the writer, as with any editor's atomic save).
fn keep_owner_and_mode(file: &File, kept: Kept) -> io::Result<()> {
    use std::os::unix::fs::{MetadataExt as _, PermissionsExt as _};
    let mine = file.metadata()?;
    if (mine.uid(), mine.gid()) != (kept.uid, kept.gid) {
        // Only root may give a file away; anyone else keeps the file as theirs.
        let _ = std::os::unix::fs::fchown(file, Some(kept.uid), Some(kept.gid));
    }
    file.set_permissions(Permissions::from_mode(kept.mode))
}

/// The temporary files being written, removed by [`remove_temporaries`] on Ctrl-C.
fn temporaries() -> std::sync::MutexGuard<'static, HashSet<PathBuf>> {
    static SET: OnceLock<Mutex<HashSet<PathBuf>>> = OnceLock::new();
    SET.get_or_init(Default::default)
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
}

/// Removes every temporary file an unfinished [`Output`] holds; called before `flockc` exits
/// on Ctrl-C, so an interrupted mesh leaves nothing behind.
pub fn remove_temporaries() {
    for path in temporaries().drain() {
        let _ = std::fs::remove_file(path);
    }
}

/// Refuses outputs of one command that name the same file: `(flag, path)` pairs, such as
/// `("--png", "a.png")`. Devices (`/dev/null` twice) are allowed.
pub fn check_distinct<'a>(
    outputs: impl IntoIterator<Item = (&'a str, &'a Path)>,
) -> anyhow::Result<()> {
    let mut seen: Vec<(&str, &Path, FileKey)> = Vec::new();
    for (flag, path) in outputs {
        let Some(key) = FileKey::of(path) else {
            continue;
        };
        if let Some((first, first_path, _)) = seen.iter().find(|(_, _, k)| *k == key) {
            anyhow::bail!(
                "{flag} {} and {first} {} name the same file\nhint: give each output its own path",
                path.display(),
                first_path.display()
            );
        }
        seen.push((flag, path, key));
    }
    Ok(())
}

/// What identifies an output file: the resolved path's folder and name (a file that does not
/// exist yet has no inode to compare). `None` for devices, FIFOs and sockets.
#[derive(PartialEq, Eq)]
enum FileKey {
    Inode(u64, u64),
    Path(PathBuf),
}

impl FileKey {
    fn of(path: &Path) -> Option<FileKey> {
        use std::os::unix::fs::MetadataExt as _;
        match resolve(path) {
            Ok((_, Some(m))) if m.is_file() => Some(FileKey::Inode(m.dev(), m.ino())),
            Ok((_, Some(_))) => None,
            Ok((target, None)) => {
                let folder = match target.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                    _ => PathBuf::from("."),
                };
                let folder = std::fs::canonicalize(&folder).unwrap_or(folder);
                Some(FileKey::Path(folder.join(target.file_name()?)))
            }
            Err(_) => Some(FileKey::Path(path.to_path_buf())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::{FileTypeExt as _, PermissionsExt as _};
    use std::process::Command;

    /// `remove_temporaries` removes every output's temporary file, so the tests of this module
    /// take turns.
    fn serial() -> std::sync::MutexGuard<'static, ()> {
        static LOCK: Mutex<()> = Mutex::new(());
        LOCK.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".flock-tmp"))
            .collect()
    }

    #[test]
    fn a_new_file_appears_only_on_commit() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        let mut out = Output::create(&path).unwrap();
        out.write_all(b"hello").unwrap();
        assert!(!path.exists(), "visible before commit");
        out.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"hello");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn an_abandoned_output_leaves_the_old_file_and_no_temporary() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        std::fs::write(&path, "old").unwrap();
        let mut out = Output::create(&path).unwrap();
        out.write_all(b"new, half written").unwrap();
        drop(out);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn remove_temporaries_deletes_unfinished_outputs() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let mut out = Output::create(dir.path().join("big.stl")).unwrap();
        out.write_all(&[0; 100_000]).unwrap();
        out.flush().unwrap();
        assert_eq!(leftovers(dir.path()).len(), 1);
        remove_temporaries();
        assert!(leftovers(dir.path()).is_empty());
        // Committing after the temporary file is gone fails; it does not create the target.
        assert!(out.commit().is_err());
        assert!(!dir.path().join("big.stl").exists());
    }

    #[test]
    fn permissions_are_kept_and_links_followed() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.flock");
        std::fs::write(&real, "old").unwrap();
        std::fs::set_permissions(&real, Permissions::from_mode(0o600)).unwrap();
        let link = dir.path().join("link.flock");
        std::os::unix::fs::symlink("real.flock", &link).unwrap();
        Output::write_all_and_commit(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        let mode = std::fs::metadata(&real).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        // A link to a file that does not exist yet creates the file behind it.
        let dangling = dir.path().join("dangling");
        std::os::unix::fs::symlink("made.txt", &dangling).unwrap();
        Output::write_all_and_commit(&dangling, b"made").unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.path().join("made.txt")).unwrap(),
            "made"
        );
        // A loop of links is an error, not a hang.
        let a = dir.path().join("loop-a");
        std::os::unix::fs::symlink("loop-b", &a).unwrap();
        std::os::unix::fs::symlink("loop-a", dir.path().join("loop-b")).unwrap();
        assert!(Output::create(&a).is_err());
    }

    #[test]
    fn a_fifo_is_written_in_place() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.png");
        let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        Output::write_all_and_commit(&fifo, b"through the pipe").unwrap();
        assert_eq!(reader.join().unwrap(), b"through the pipe");
        assert!(
            std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo()
        );
        assert!(leftovers(dir.path()).is_empty());
    }

    /// As root (as CI runs), a device node of our own: a copy of `/dev/null` (1, 3) in a temp
    /// folder, never `/dev/null` itself.
    #[test]
    fn a_device_is_written_in_place_not_replaced() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let node = dir.path().join("null.png");
        let made = Command::new("mknod")
            .arg(&node)
            .args(["c", "1", "3"])
            .status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("skipped: mknod needs root");
            return;
        }
        Output::write_all_and_commit(&node, b"discarded").unwrap();
        let kind = std::fs::symlink_metadata(&node).unwrap().file_type();
        assert!(kind.is_char_device(), "the device was replaced");
        assert!(leftovers(dir.path()).is_empty());
        // Two outputs on a device are fine; on one file they are not.
        let file = dir.path().join("a.png");
        check_distinct([("--png", node.as_path()), ("--gif", node.as_path())]).unwrap();
        let err = check_distinct([("--png", file.as_path()), ("--gif", file.as_path())])
            .unwrap_err()
            .to_string();
        assert!(err.contains("--gif") && err.contains("--png"), "{err}");
    }

    #[test]
    fn one_file_named_two_ways_is_one_output() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.csv");
        std::fs::write(&file, "").unwrap();
        let link = dir.path().join("b.csv");
        std::os::unix::fs::symlink("a.csv", &link).unwrap();
        assert!(
            check_distinct([("--record", file.as_path()), ("--report", link.as_path())]).is_err()
        );
        let other = dir.path().join("c.csv");
        check_distinct([("--record", file.as_path()), ("--report", other.as_path())]).unwrap();
        // Not yet existing, through `.` and `..`.
        let dotted = dir.path().join("sub").join("..").join("c.csv");
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        assert!(check_distinct([("--png", other.as_path()), ("--gif", dotted.as_path())]).is_err());
    }

    #[test]
    fn a_folder_is_refused() {
        let _turn = serial();
        let dir = tempfile::tempdir().unwrap();
        let err = Output::create(dir.path()).err().unwrap().to_string();
        assert!(err.contains("folder"), "{err}");
    }
}
