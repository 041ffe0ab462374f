//! Output folders: one writer at a time, one kind of results, and a run's results swapped
//! in whole.
//!
//! - **One writer.** A writer holds an advisory lock ([`LOCK`], `flock`) on the folder for
//!   its lifetime; a second writer is refused at once with the first one's process id and
//!   command. The lock dies with its process, so a killed writer never blocks the next one.
//! - **One kind.** The folder's manifest, [`MANIFEST`], records its kind ([`FolderKind`]:
//!   run, sweep, comparison, merge) and lists the files the tool wrote there; a writer of
//!   another kind is refused (sweeps and merges share folders: a sweep completes a merge).
//! - **Whole results.** A run writes into a staging folder inside the output folder
//!   ([`STAGING`]); when its results are complete (however the run ended), the staging
//!   manifest is written (the commit), the previous run's files are removed and the new
//!   ones renamed into place. A run killed before the commit leaves the previous results
//!   intact (the next writer removes its staging); one killed during the swap is finished
//!   by the next writer. Files the tool did not write are never touched.

use super::ReportError;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The manifest file name inside an output folder.
pub const MANIFEST: &str = ".homography-servo-files";

/// The lock file of an output folder (holds the writer's process id and command).
pub const LOCK: &str = ".homography-servo-lock";

/// The staging folder a run writes into before its results are swapped in.
pub const STAGING: &str = ".homography-servo-staging";

/// The manifest line that records the folder's kind.
const KIND_PREFIX: &str = "# kind = ";

/// What an output folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FolderKind {
    /// One run's results (`run --out`; also each run inside a sweep or comparison).
    Run,
    /// A sweep's results (`sweep --out`).
    Sweep,
    /// Laws side by side (`compare --out`).
    Comparison,
    /// Sweep shards combined (`merge OUT`).
    Merge,
    /// A scenario's first camera frame and outside view (`render --out`).
    Render,
    /// The servo run over a folder of camera frames (`replay --out`).
    Replay,
}

impl FolderKind {
    /// The name in the manifest.
    pub fn name(self) -> &'static str {
        match self {
            FolderKind::Run => "run",
            FolderKind::Sweep => "sweep",
            FolderKind::Comparison => "comparison",
            FolderKind::Merge => "merge",
            FolderKind::Render => "render",
            FolderKind::Replay => "replay",
        }
    }

    fn parse(s: &str) -> Option<FolderKind> {
        [
            FolderKind::Run,
            FolderKind::Sweep,
            FolderKind::Comparison,
            FolderKind::Merge,
            FolderKind::Render,
            FolderKind::Replay,
        ]
        .into_iter()
        .find(|k| k.name() == s.trim())
    }

    /// What a folder of this kind holds, in words.
    pub fn holds(self) -> &'static str {
        match self {
            FolderKind::Run => "a run's results",
            FolderKind::Sweep => "a sweep's results",
            FolderKind::Comparison => "a comparison of control laws",
            FolderKind::Merge => "merged sweep shards",
            FolderKind::Render => "a scenario's first camera frame and outside view",
            FolderKind::Replay => "a replay of camera frames through the servo",
        }
    }

    /// The command that writes this kind.
    fn command(self) -> &'static str {
        match self {
            FolderKind::Run => "run",
            FolderKind::Sweep => "sweep",
            FolderKind::Comparison => "compare",
            FolderKind::Merge => "merge",
            FolderKind::Render => "render",
            FolderKind::Replay => "replay",
        }
    }

    /// Whether a writer of this kind may write into a folder of kind `found`: the same
    /// kind, or a sweep and a merge (a sweep completes a merged folder, a merge gathers
    /// shards into a sweep's folder; `sweep.json` must then match).
    pub fn accepts(self, found: FolderKind) -> bool {
        use FolderKind::{Merge, Sweep};
        self == found || matches!((self, found), (Sweep, Merge) | (Merge, Sweep))
    }
}

impl std::fmt::Display for FolderKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an output folder cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The path (or one of its parents) is a file.
    #[error("{}", not_a_folder(dir, file))]
    NotAFolder {
        /// The output folder asked for.
        dir: PathBuf,
        /// The file in its way: the folder itself or one of its parents.
        file: PathBuf,
    },
    /// The folder cannot be created.
    #[error("cannot create the output folder {}: {source}", dir.display())]
    Create {
        /// The folder.
        dir: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Nothing can be written into the folder.
    #[error("the output folder {} is not writable: {source}", dir.display())]
    NotWritable {
        /// The folder.
        dir: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Another process is writing into the folder.
    #[error(
        "the folder {} is in use: {holder} is writing into it; wait for it to end or choose another folder",
        dir.display()
    )]
    Locked {
        /// The folder.
        dir: PathBuf,
        /// The writer, in words (its process id and command).
        holder: String,
    },
    /// The folder holds results of another kind.
    #[error(
        "the folder {} holds {} (written by `{}`); `{}` does not write into it: choose another folder",
        dir.display(),
        found.holds(),
        found.command(),
        wanted.command()
    )]
    WrongKind {
        /// The folder.
        dir: PathBuf,
        /// Its kind.
        found: FolderKind,
        /// The kind the writer writes.
        wanted: FolderKind,
    },
}

fn not_a_folder(dir: &Path, file: &Path) -> String {
    if dir == file {
        format!(
            "the output folder {} is a file, not a folder",
            dir.display()
        )
    } else {
        format!(
            "the output folder {} cannot be made: {} is a file, not a folder",
            dir.display(),
            file.display()
        )
    }
}

/// The hidden name a file is written under until it is whole: `dir/.stem.partial.ext`
/// (the extension is kept so that format-sniffing writers still work).
pub fn partial_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!(".{stem}.partial.{}", ext.to_string_lossy()),
        None => format!(".{stem}.partial"),
    };
    path.with_file_name(name)
}

/// Write `bytes` to `path` through its partial name and a rename: readers see the old file
/// or the whole new one, never half of it. On failure the partial file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let partial = partial_path(path);
    let result = std::fs::File::create(&partial)
        .and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_data()
        })
        .and_then(|_| std::fs::rename(&partial, path));
    result.map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        ReportError::io(path, e)
    })
}

/// Encode `img` as PNG and write it with [`write_atomic`].
pub fn save_png_atomic(img: &image::DynamicImage, path: &Path) -> Result<(), ReportError> {
    save_encoded_atomic(path, |out| img.write_to(out, image::ImageFormat::Png))
}

/// [`save_png_atomic`] of an RGBA image, without converting (copying) it first.
pub fn save_rgba_png_atomic(img: &image::RgbaImage, path: &Path) -> Result<(), ReportError> {
    save_encoded_atomic(path, |out| img.write_to(out, image::ImageFormat::Png))
}

/// The bytes `encode` writes, written to `path` with [`write_atomic`].
fn save_encoded_atomic(
    path: &Path,
    encode: impl FnOnce(&mut std::io::Cursor<&mut Vec<u8>>) -> image::ImageResult<()>,
) -> Result<(), ReportError> {
    let mut bytes = Vec::new();
    encode(&mut std::io::Cursor::new(&mut bytes)).map_err(|e| ReportError::Image {
        path: path.to_path_buf(),
        source: e,
    })?;
    write_atomic(path, &bytes)
}

/// The exclusive hold of one writer on an output folder, released when dropped (or when
/// its process dies, however it dies: a lock file left by a killed writer blocks no one).
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    file: Option<std::fs::File>,
}

impl FolderLock {
    /// Lock `dir` (an existing folder) or say at once who holds it.
    fn acquire(dir: &Path) -> Result<FolderLock, ReportError> {
        use std::os::unix::fs::MetadataExt;
        let path = dir.join(LOCK);
        // A releasing writer removes the lock file; a file locked after its removal is
        // not the lock any more, so lock again what the name now holds.
        for _ in 0..100 {
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|source| FolderError::NotWritable {
                    dir: dir.to_path_buf(),
                    source,
                })?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    return Err(FolderError::Locked {
                        dir: dir.to_path_buf(),
                        holder: holder_of(&text),
                    }
                    .into());
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(ReportError::io(&path, e)),
            }
            let held = file.metadata().map_err(|e| ReportError::read(&path, e))?;
            let same = std::fs::metadata(&path)
                .is_ok_and(|named| named.dev() == held.dev() && named.ino() == held.ino());
            if !same {
                continue;
            }
            let command: Vec<String> = std::env::args().collect();
            let text = format!(
                "pid {}\ncommand {}\n",
                std::process::id(),
                command.join(" ")
            );
            file.set_len(0)
                .and_then(|_| file.write_all(text.as_bytes()))
                .and_then(|_| file.flush())
                .map_err(|e| ReportError::io(&path, e))?;
            return Ok(FolderLock {
                path,
                file: Some(file),
            });
        }
        Err(ReportError::io(
            &path,
            std::io::Error::other("the lock file keeps being replaced"),
        ))
    }
}

impl Drop for FolderLock {
    /// Remove the lock file, then release the lock.
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        drop(self.file.take());
    }
}

/// The writer a lock file names, in words.
fn holder_of(text: &str) -> String {
    let field = |key: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(key))
            .map(|v| v.trim().to_string())
            .filter(|v| !v.is_empty())
    };
    match (field("pid "), field("command ")) {
        (Some(pid), Some(cmd)) => format!("process {pid} (`{cmd}`)"),
        (Some(pid), None) => format!("process {pid}"),
        _ => "another process (starting: it has not yet written its id)".to_string(),
    }
}

/// A folder's manifest: its kind (absent in manifests written before kinds) and files.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct Manifest {
    kind: Option<FolderKind>,
    files: Vec<PathBuf>,
}

impl Manifest {
    /// The manifest at `path`, if there is one; listed files outside the folder are dropped.
    fn read(path: &Path) -> Result<Option<Manifest>, ReportError> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(ReportError::read(path, e)),
        };
        let mut m = Manifest::default();
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            if let Some(kind) = line.strip_prefix(KIND_PREFIX) {
                m.kind = FolderKind::parse(kind);
            } else if !line.starts_with('#') {
                let p = PathBuf::from(line);
                if p.is_relative() && !p.components().any(is_parent) {
                    m.files.push(p);
                }
            }
        }
        Ok(Some(m))
    }

    fn write(path: &Path, kind: FolderKind, files: &BTreeSet<PathBuf>) -> Result<(), ReportError> {
        let mut text = format!("# homography-servo output folder\n{KIND_PREFIX}{kind}\n");
        for f in files {
            text.push_str(&f.to_string_lossy());
            text.push('\n');
        }
        write_atomic(path, text.as_bytes())
    }
}

/// The kind of results `dir` holds: as its manifest records, else (folders written before
/// kinds were recorded) guessed from its files; `None` for a folder the tool never wrote.
pub fn folder_kind(dir: &Path) -> Result<Option<FolderKind>, ReportError> {
    let manifest = Manifest::read(&dir.join(MANIFEST))?;
    if let Some(kind) = manifest.as_ref().and_then(|m| m.kind) {
        return Ok(Some(kind));
    }
    Ok(if dir.join("sweep.json").is_file() {
        Some(FolderKind::Sweep)
    } else if dir.join("comparison.csv").is_file() {
        Some(FolderKind::Comparison)
    } else if manifest.is_some() {
        Some(FolderKind::Run)
    } else {
        None
    })
}

/// Refuse an output path that is a file, or lies under one, naming the file.
pub fn check_is_folder(dir: &Path) -> Result<(), FolderError> {
    for p in dir.ancestors().filter(|p| !p.as_os_str().is_empty()) {
        if let Ok(meta) = std::fs::metadata(p) {
            if meta.is_dir() {
                return Ok(());
            }
            return Err(FolderError::NotAFolder {
                dir: dir.to_path_buf(),
                file: p.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Take `dir` for a writer of `kind`: create it, lock it (refused at once if another
/// process holds it), finish or discard what a killed run left in its staging folder, and
/// check it holds no results of another kind. The lock lasts as long as the value.
pub fn claim(dir: &Path, kind: FolderKind) -> Result<FolderLock, ReportError> {
    check_is_folder(dir)?;
    std::fs::create_dir_all(dir).map_err(|source| FolderError::Create {
        dir: dir.to_path_buf(),
        source,
    })?;
    let lock = FolderLock::acquire(dir)?;
    recover_staging(dir)?;
    if let Some(found) = folder_kind(dir)? {
        if !kind.accepts(found) {
            return Err(FolderError::WrongKind {
                dir: dir.to_path_buf(),
                found,
                wanted: kind,
            }
            .into());
        }
    }
    Ok(lock)
}

/// Record `kind` and `files` (relative) in the manifest of `dir` (for the folders of
/// sweeps, comparisons and merges, whose files are written in place).
pub fn mark_folder(dir: &Path, kind: FolderKind, files: &[PathBuf]) -> Result<(), ReportError> {
    let files: BTreeSet<PathBuf> = files
        .iter()
        .filter_map(|f| match f.strip_prefix(dir) {
            Ok(rel) => Some(rel.to_path_buf()),
            Err(_) if f.is_relative() => Some(f.clone()),
            Err(_) => None,
        })
        .collect();
    Manifest::write(&dir.join(MANIFEST), kind, &files)
}

/// What a killed run left in `dir`'s staging folder: finish the swap when its results were
/// complete (the staging manifest is there), else remove it.
fn recover_staging(dir: &Path) -> Result<(), ReportError> {
    let staging = dir.join(STAGING);
    if !staging.is_dir() {
        return Ok(());
    }
    if staging.join(MANIFEST).is_file() {
        tracing::info!(
            "{}: finishing the swap of a run that was stopped while its complete results were moved in",
            dir.display()
        );
        if let Err(e) = swap_in(dir) {
            // Never stuck: a swap that cannot be finished is given up, its results lost.
            tracing::warn!(
                "{}: the stopped run's results could not be moved in ({e}); they are dropped",
                dir.display()
            );
            let _ = std::fs::remove_dir_all(&staging);
        }
        Ok(())
    } else {
        tracing::info!(
            "{}: removing the unfinished results of a run that was stopped; the previous results are kept",
            dir.display()
        );
        std::fs::remove_dir_all(&staging).map_err(|e| ReportError::io(&staging, e))
    }
}

/// Replace the previous run's files in `dir` by the staged ones: remove the files the
/// folder's manifest lists that the staged run did not write, rename the staged files into
/// place, then the staged manifest, and remove the staging folder. Safe to repeat after an
/// interruption. A file that cannot be moved is left out of the manifest (the others are
/// moved) and the first such failure returned.
fn swap_in(dir: &Path) -> Result<(), ReportError> {
    let staging = dir.join(STAGING);
    let staged_manifest = staging.join(MANIFEST);
    let new = Manifest::read(&staged_manifest)?.unwrap_or_default();
    let new_files: BTreeSet<&PathBuf> = new.files.iter().collect();
    let old = Manifest::read(&dir.join(MANIFEST))?.unwrap_or_default();
    for rel in old.files.iter().filter(|f| !new_files.contains(f)) {
        let full = dir.join(rel);
        if full.is_file() {
            std::fs::remove_file(&full).map_err(|e| ReportError::io(&full, e))?;
        }
        if let Some(parent) = full.parent().filter(|p| *p != dir) {
            // Only succeeds when empty: folders with foreign files stay.
            let _ = std::fs::remove_dir(parent);
        }
    }
    let mut first: Option<ReportError> = None;
    let mut moved = BTreeSet::new();
    for rel in &new.files {
        let from = staging.join(rel);
        if !from.is_file() {
            moved.insert(rel.clone()); // moved already, by an interrupted swap
            continue;
        }
        let to = dir.join(rel);
        let result = match to.parent() {
            Some(parent) => std::fs::create_dir_all(parent).map_err(|e| ReportError::io(parent, e)),
            None => Ok(()),
        }
        .and_then(|_| std::fs::rename(&from, &to).map_err(|e| ReportError::io(&to, e)));
        match result {
            Ok(()) => {
                moved.insert(rel.clone());
            }
            Err(e) => {
                first.get_or_insert(e);
            }
        }
    }
    if first.is_some() {
        Manifest::write(
            &staged_manifest,
            new.kind.unwrap_or(FolderKind::Run),
            &moved,
        )?;
    }
    let manifest = dir.join(MANIFEST);
    std::fs::rename(&staged_manifest, &manifest).map_err(|e| ReportError::io(&manifest, e))?;
    std::fs::remove_dir_all(&staging).map_err(|e| ReportError::io(&staging, e))?;
    first.map_or(Ok(()), Err)
}

/// Why the staged file `rel` could not be moved to `dest/rel`: something of the tool's
/// or a foreign one that is not a file stands there (a folder of that name, or a file
/// where a parent folder should be).
fn in_the_way(dest: &Path, rel: &Path) -> Option<ReportError> {
    let to = dest.join(rel);
    if to.is_dir() {
        return Some(ReportError::io(
            &to,
            std::io::Error::other("a folder of that name is in the way"),
        ));
    }
    let mut p = to.parent();
    while let Some(parent) = p.filter(|p| *p != dest) {
        if parent.exists() && !parent.is_dir() {
            return Some(ReportError::io(
                &to,
                std::io::Error::other(format!("{} is a file, not a folder", parent.display())),
            ));
        }
        p = parent.parent();
    }
    None
}

/// What [`OutDir::prepare`] found from an earlier run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PreviousRun {
    /// Files of the previous run (relative to the folder); they are replaced when this
    /// run's results are complete ([`OutDir::finish`]), and kept if it never gets there.
    pub removed: Vec<PathBuf>,
    /// Files in the folder that the tool did not write; left in place.
    pub foreign: Vec<PathBuf>,
}

/// A run's output folder, held for the run's lifetime: files are written into its staging
/// folder and moved into place by [`OutDir::finish`].
#[derive(Debug)]
pub struct OutDir {
    dest: PathBuf,
    /// Where files are written: the staging folder until [`OutDir::finish`], then `dest`.
    base: PathBuf,
    written: BTreeSet<PathBuf>,
    finished: bool,
    lock: Option<FolderLock>,
    kind: FolderKind,
}

impl OutDir {
    /// Take the folder `root` for a run ([`claim`]: created, locked, of kind run), check it
    /// is writable (by creating the staging folder and a probe file in it) and list what
    /// is there. Nothing of the previous run is touched until [`OutDir::finish`].
    pub fn prepare(root: &Path) -> Result<(Self, PreviousRun), ReportError> {
        Self::prepare_as(root, FolderKind::Run)
    }

    /// [`OutDir::prepare`] for a writer of `kind` (a run's or a replay's results).
    pub fn prepare_as(root: &Path, kind: FolderKind) -> Result<(Self, PreviousRun), ReportError> {
        let lock = claim(root, kind)?;
        let staging = root.join(STAGING);
        let not_writable = |source| FolderError::NotWritable {
            dir: root.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(&staging).map_err(not_writable)?;
        let probe = staging.join(".homography-servo-probe");
        std::fs::write(&probe, b"probe").map_err(not_writable)?;
        std::fs::remove_file(&probe).map_err(not_writable)?;
        let listed = Manifest::read(&root.join(MANIFEST))?
            .unwrap_or_default()
            .files;
        let mut previous = PreviousRun::default();
        let mut present = Vec::new();
        collect_files(root, root, &mut present)?;
        for rel in present {
            if listed.contains(&rel) {
                previous.removed.push(rel);
            } else {
                previous.foreign.push(rel);
            }
        }
        previous.removed.sort();
        previous.foreign.sort();
        let dir = Self {
            dest: root.to_path_buf(),
            base: staging,
            written: BTreeSet::new(),
            finished: false,
            lock: Some(lock),
            kind,
        };
        Ok((dir, previous))
    }

    /// The folder files are written into now (the staging folder until
    /// [`OutDir::finish`]; the output folder after it).
    pub fn root(&self) -> &Path {
        &self.base
    }

    /// The output folder the results end in.
    pub fn destination(&self) -> &Path {
        &self.dest
    }

    /// The full path of `relative`, creating its parent folder; recorded as written.
    /// Refused at once when something that is not a file stands in its place in the output
    /// folder (it could not be moved there).
    pub fn file(&mut self, relative: impl AsRef<Path>) -> Result<PathBuf, ReportError> {
        let relative = relative.as_ref();
        if let Some(e) = in_the_way(&self.dest, relative) {
            return Err(e);
        }
        let full = self.base.join(relative);
        if let Some(parent) = full.parent() {
            std::fs::create_dir_all(parent).map_err(|e| ReportError::io(parent, e))?;
        }
        self.written.insert(relative.to_path_buf());
        Ok(full)
    }

    /// Record a file written by someone else's writer under this folder.
    pub fn record(&mut self, full: &Path) {
        if let Ok(rel) = full.strip_prefix(&self.base) {
            self.written.insert(rel.to_path_buf());
        }
    }

    /// The files written, in order of their names (in the output folder once finished).
    pub fn written(&self) -> Vec<PathBuf> {
        self.written.iter().map(|p| self.base.join(p)).collect()
    }

    /// The results are complete: write the manifest of exactly the files this run wrote
    /// that exist, then swap them in for the previous run's.
    /// A file that could not be moved into place (see [`OutDir::file`]) is left out and
    /// the first such failure returned, after the others are in place.
    pub fn finish(&mut self) -> Result<(), ReportError> {
        let staging = self.dest.join(STAGING);
        let mut first = None;
        let dest = self.dest.clone();
        self.written.retain(|rel| {
            if !staging.join(rel).is_file() {
                return false;
            }
            match in_the_way(&dest, rel) {
                Some(e) => {
                    first.get_or_insert(e);
                    false
                }
                None => true,
            }
        });
        Manifest::write(&staging.join(MANIFEST), self.kind, &self.written)?;
        self.finished = true;
        let swapped = swap_in(&self.dest);
        self.base = self.dest.clone();
        swapped?;
        first.map_or(Ok(()), Err)
    }
}

impl Drop for OutDir {
    /// A run that ends before its results are complete leaves the previous results and
    /// no staging behind.
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_dir_all(self.dest.join(STAGING));
        }
        // Released only now, after the staging folder is gone.
        drop(self.lock.take());
    }
}

fn is_parent(c: std::path::Component<'_>) -> bool {
    matches!(c, std::path::Component::ParentDir)
}

/// The tool's own bookkeeping in a folder: never listed as results or foreign files.
fn is_bookkeeping(name: &std::ffi::OsStr) -> bool {
    name == MANIFEST || name == LOCK || name == STAGING
}

fn collect_files(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), ReportError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ReportError::read(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| ReportError::read(dir, e))?;
        if dir == root && is_bookkeeping(&entry.file_name()) {
            continue;
        }
        let path = entry.path();
        if path.is_dir() {
            collect_files(root, &path, out)?;
        } else if let Ok(rel) = path.strip_prefix(root) {
            out.push(rel.to_path_buf());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::temp_dir;

    fn names(root: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(root)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_second_run_replaces_only_what_the_first_wrote_when_it_finishes() {
        let root = temp_dir("outdir");
        std::fs::write(root.join("notes.txt"), "mine").unwrap();
        let (mut first, prev) = OutDir::prepare(&root).unwrap();
        assert_eq!(prev.foreign, vec![PathBuf::from("notes.txt")]);
        let a = first.file("a.csv").unwrap();
        write_atomic(&a, b"1").unwrap();
        let f = first.file("frames/f_0.png").unwrap();
        write_atomic(&f, b"png").unwrap();
        first.finish().unwrap();
        assert_eq!(first.written()[0], root.join("a.csv"));
        drop(first);

        let (mut second, prev) = OutDir::prepare(&root).unwrap();
        assert_eq!(
            prev.removed,
            vec![PathBuf::from("a.csv"), PathBuf::from("frames/f_0.png")]
        );
        assert_eq!(prev.foreign, vec![PathBuf::from("notes.txt")]);
        assert!(root.join("a.csv").is_file(), "kept until the run finishes");
        let b = second.file("b.csv").unwrap();
        write_atomic(&b, b"2").unwrap();
        second.finish().unwrap();
        assert!(!root.join("frames").exists(), "emptied folder removed");
        assert_eq!(names(&root), vec![MANIFEST, LOCK, "b.csv", "notes.txt"]);
        drop(second);
        assert_eq!(names(&root), vec![MANIFEST, "b.csv", "notes.txt"]);
        assert_eq!(folder_kind(&root).unwrap(), Some(FolderKind::Run));
    }

    #[test]
    fn a_run_that_never_finishes_leaves_the_previous_results() {
        let root = temp_dir("outdir-unfinished");
        let (mut first, _) = OutDir::prepare(&root).unwrap();
        write_atomic(&first.file("a.csv").unwrap(), b"1").unwrap();
        first.finish().unwrap();
        drop(first);
        let (mut second, _) = OutDir::prepare(&root).unwrap();
        write_atomic(&second.file("a.csv").unwrap(), b"2").unwrap();
        drop(second);
        assert_eq!(std::fs::read(root.join("a.csv")).unwrap(), b"1");
        assert!(!root.join(STAGING).exists());
    }

    #[test]
    fn a_swap_cut_short_is_finished_by_the_next_writer() {
        let root = temp_dir("outdir-swap");
        let (mut first, _) = OutDir::prepare(&root).unwrap();
        write_atomic(&first.file("a.csv").unwrap(), b"1").unwrap();
        write_atomic(&first.file("old.csv").unwrap(), b"1").unwrap();
        first.finish().unwrap();
        drop(first);
        // A committed staging folder, half moved: b.csv is in place, a.csv still staged.
        let staging = root.join(STAGING);
        std::fs::create_dir_all(&staging).unwrap();
        std::fs::write(staging.join("a.csv"), b"2").unwrap();
        std::fs::write(root.join("b.csv"), b"2").unwrap();
        let files: BTreeSet<PathBuf> = ["a.csv", "b.csv"].map(PathBuf::from).into();
        Manifest::write(&staging.join(MANIFEST), FolderKind::Run, &files).unwrap();
        let (_second, prev) = OutDir::prepare(&root).unwrap();
        assert_eq!(std::fs::read(root.join("a.csv")).unwrap(), b"2");
        assert!(!root.join("old.csv").exists());
        assert_eq!(
            prev.removed,
            vec![PathBuf::from("a.csv"), PathBuf::from("b.csv")]
        );
    }

    #[test]
    fn a_second_writer_and_another_kind_are_refused() {
        let root = temp_dir("outdir-lock");
        let (_held, _) = OutDir::prepare(&root).unwrap();
        let err = OutDir::prepare(&root).unwrap_err().to_string();
        assert!(err.contains("in use"), "{err}");
        assert!(
            err.contains(&format!("process {}", std::process::id())),
            "{err}"
        );
        let err = claim(&root, FolderKind::Sweep).unwrap_err().to_string();
        assert!(err.contains("in use"), "{err}");

        let sweep = temp_dir("outdir-kind");
        let lock = claim(&sweep, FolderKind::Sweep).unwrap();
        mark_folder(&sweep, FolderKind::Sweep, &[sweep.join("runs.csv")]).unwrap();
        drop(lock);
        let err = OutDir::prepare(&sweep).unwrap_err().to_string();
        assert!(err.contains("holds a sweep's results"), "{err}");
        assert!(claim(&sweep, FolderKind::Merge).is_ok());
    }

    #[test]
    fn a_file_is_named_as_a_file() {
        let root = temp_dir("outdir-file");
        let file = root.join("taken");
        std::fs::write(&file, "x").unwrap();
        for path in [file.clone(), file.join("below")] {
            let err = OutDir::prepare(&path).unwrap_err().to_string();
            assert!(err.contains("is a file, not a folder"), "{err}");
            assert!(!err.contains("os error"), "{err}");
        }
    }

    #[test]
    fn a_manifest_never_reaches_outside_the_folder() {
        let root = temp_dir("outdir-escape");
        let outside = root.join("keep.txt");
        std::fs::write(&outside, "keep").unwrap();
        let inner = root.join("run");
        std::fs::create_dir_all(&inner).unwrap();
        std::fs::write(inner.join(MANIFEST), "../keep.txt\n/etc/hostname\n").unwrap();
        let (mut dir, _) = OutDir::prepare(&inner).unwrap();
        dir.finish().unwrap();
        assert!(outside.is_file());
    }

    #[test]
    fn partial_names_keep_the_extension_and_failures_name_the_file() {
        assert_eq!(
            partial_path(Path::new("out/errors.png")),
            PathBuf::from("out/.errors.partial.png")
        );
        let root = temp_dir("outdir-fail");
        let err = write_atomic(&root.join("no/such/file.json"), b"{}").unwrap_err();
        assert!(err.to_string().contains("no/such/file.json"), "{err}");
        assert!(!root.join("no/such/.file.partial.json").exists());
    }
}
