//! The output folder of a run: checked writable before the run starts, cleared of what the
//! previous run into it wrote (and nothing else), and written file by file atomically.
//!
//! The folder keeps a manifest, [`MANIFEST`], listing the files the tool wrote there. It is
//! written before the run (with the files the run may write, partial names included, so
//! even a crashed run is cleaned up by the next one) and again at the end with the files
//! actually written.

use super::ReportError;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The manifest file name inside an output folder.
pub const MANIFEST: &str = ".homography-servo-files";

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
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| ReportError::Image {
        path: path.to_path_buf(),
        source: e,
    })?;
    write_atomic(path, &bytes)
}

/// What [`OutDir::prepare`] found from an earlier run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PreviousRun {
    /// Files of the previous run that were removed (relative to the folder).
    pub removed: Vec<PathBuf>,
    /// Files in the folder that the tool did not write; left in place.
    pub foreign: Vec<PathBuf>,
}

/// A run's output folder.
#[derive(Debug)]
pub struct OutDir {
    root: PathBuf,
    written: BTreeSet<PathBuf>,
}

impl OutDir {
    /// Create the folder if needed, check it is writable (by writing and removing a probe
    /// file), and remove the files the previous run into it listed in its manifest.
    /// `planned` are the files (relative) this run may write; they go into the manifest
    /// at once, with their partial names, so a crash is cleaned up by the next run.
    pub fn prepare(root: &Path, planned: &[PathBuf]) -> Result<(Self, PreviousRun), ReportError> {
        std::fs::create_dir_all(root).map_err(|e| ReportError::io(root, e))?;
        let probe = root.join(".homography-servo-probe");
        std::fs::write(&probe, b"probe").map_err(|e| ReportError::io(&probe, e))?;
        std::fs::remove_file(&probe).map_err(|e| ReportError::io(&probe, e))?;
        let previous = Self::clear_previous(root)?;
        let dir = Self {
            root: root.to_path_buf(),
            written: BTreeSet::new(),
        };
        let mut listed: BTreeSet<PathBuf> = BTreeSet::new();
        for p in planned {
            listed.insert(p.clone());
            listed.insert(partial_path(p));
        }
        dir.write_manifest(&listed)?;
        Ok((dir, previous))
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The full path of `relative`, creating its parent folder; recorded as written.
    pub fn file(&mut self, relative: impl AsRef<Path>) -> Result<PathBuf, ReportError> {
        let relative = relative.as_ref();
        let full = self.root.join(relative);
        if let Some(parent) = full.parent() {
            std::fs::create_dir_all(parent).map_err(|e| ReportError::io(parent, e))?;
        }
        self.written.insert(relative.to_path_buf());
        Ok(full)
    }

    /// Record a file written by someone else's writer under this folder.
    pub fn record(&mut self, full: &Path) {
        if let Ok(rel) = full.strip_prefix(&self.root) {
            self.written.insert(rel.to_path_buf());
        }
    }

    /// The files written, in order of their names.
    pub fn written(&self) -> Vec<PathBuf> {
        self.written.iter().map(|p| self.root.join(p)).collect()
    }

    /// Write the final manifest: exactly the files this run wrote.
    pub fn finish(&self) -> Result<(), ReportError> {
        self.write_manifest(&self.written)
    }

    fn write_manifest(&self, files: &BTreeSet<PathBuf>) -> Result<(), ReportError> {
        let mut text = String::new();
        for f in files {
            text.push_str(&f.to_string_lossy());
            text.push('\n');
        }
        write_atomic(&self.root.join(MANIFEST), text.as_bytes())
    }

    /// Remove the files the manifest lists (only files inside the folder), then empty
    /// sub-folders they leave; list what else is there.
    fn clear_previous(root: &Path) -> Result<PreviousRun, ReportError> {
        let mut prev = PreviousRun::default();
        let manifest = root.join(MANIFEST);
        let listed: Vec<PathBuf> = match std::fs::read_to_string(&manifest) {
            Ok(text) => text
                .lines()
                .filter(|l| !l.trim().is_empty())
                .map(PathBuf::from)
                .filter(|p| p.is_relative() && !p.components().any(is_parent))
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(ReportError::read(&manifest, e)),
        };
        for rel in listed {
            let full = root.join(&rel);
            if full.is_file() {
                std::fs::remove_file(&full).map_err(|e| ReportError::io(&full, e))?;
                prev.removed.push(rel.clone());
            }
            if let Some(parent) = full.parent().filter(|p| *p != root) {
                // Only succeeds when empty: folders with foreign files stay.
                let _ = std::fs::remove_dir(parent);
            }
        }
        let _ = std::fs::remove_file(&manifest);
        collect_files(root, root, &mut prev.foreign)?;
        prev.foreign.sort();
        Ok(prev)
    }
}

fn is_parent(c: std::path::Component<'_>) -> bool {
    matches!(c, std::path::Component::ParentDir)
}

fn collect_files(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), ReportError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ReportError::read(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| ReportError::read(dir, e))?;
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

    #[test]
    fn a_second_run_removes_only_what_the_first_wrote() {
        let root = temp_dir("outdir");
        std::fs::write(root.join("notes.txt"), "mine").unwrap();
        let (mut first, prev) = OutDir::prepare(&root, &[PathBuf::from("a.csv")]).unwrap();
        assert_eq!(prev.foreign, vec![PathBuf::from("notes.txt")]);
        let a = first.file("a.csv").unwrap();
        write_atomic(&a, b"1").unwrap();
        let f = first.file("frames/f_0.png").unwrap();
        write_atomic(&f, b"png").unwrap();
        first.finish().unwrap();

        let (mut second, prev) = OutDir::prepare(&root, &[PathBuf::from("b.csv")]).unwrap();
        assert_eq!(
            prev.removed,
            vec![PathBuf::from("a.csv"), PathBuf::from("frames/f_0.png")]
        );
        assert_eq!(prev.foreign, vec![PathBuf::from("notes.txt")]);
        assert!(!root.join("frames").exists(), "emptied folder removed");
        let b = second.file("b.csv").unwrap();
        write_atomic(&b, b"2").unwrap();
        second.finish().unwrap();
        let mut names: Vec<String> = std::fs::read_dir(&root)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, vec![MANIFEST, "b.csv", "notes.txt"]);
    }

    #[test]
    fn a_manifest_never_reaches_outside_the_folder() {
        let root = temp_dir("outdir-escape");
        let outside = root.join("keep.txt");
        std::fs::write(&outside, "keep").unwrap();
        let inner = root.join("run");
        std::fs::create_dir_all(&inner).unwrap();
        std::fs::write(inner.join(MANIFEST), "../keep.txt\n/etc/hostname\n").unwrap();
        OutDir::prepare(&inner, &[]).unwrap();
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
