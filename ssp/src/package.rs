//! Where the SSD and its resources live: a `.ssp` zip archive, or the folder of a bare
//! `SystemStructure.ssd`.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::SspError;

/// The SSD's name inside an archive (SSP: at the archive's root).
pub(crate) const SSD_NAME: &str = "SystemStructure.ssd";

pub(crate) enum Package {
    Archive {
        path: PathBuf,
        zip: zip::ZipArchive<File>,
    },
    Folder {
        dir: PathBuf,
    },
}

impl Package {
    /// Opens `path` (a `.ssp` archive, told by its zip signature; a `SystemStructure.ssd`; or a
    /// folder holding one) and returns the SSD's text and how to name it in messages.
    pub(crate) fn open(path: &Path) -> Result<(Package, String, String), SspError> {
        let io = |source| SspError::Io {
            path: path.to_path_buf(),
            source,
        };
        let ssd_path = if path.is_dir() {
            path.join(SSD_NAME)
        } else {
            path.to_path_buf()
        };
        let mut file = File::open(&ssd_path).map_err(|source| SspError::Io {
            path: ssd_path.clone(),
            source,
        })?;
        let mut signature = [0u8; 4];
        let is_zip = file.read(&mut signature).map_err(io)? == 4 && signature == *b"PK\x03\x04";
        if !is_zip {
            let text = std::fs::read_to_string(&ssd_path).map_err(|source| SspError::Io {
                path: ssd_path.clone(),
                source,
            })?;
            let dir = ssd_path.parent().unwrap_or(Path::new(".")).to_path_buf();
            return Ok((
                Package::Folder { dir },
                text,
                ssd_path.display().to_string(),
            ));
        }
        let zip = zip::ZipArchive::new(File::open(path).map_err(io)?).map_err(|source| {
            SspError::NotZip {
                path: path.to_path_buf(),
                source,
            }
        })?;
        let mut package = Package::Archive {
            path: path.to_path_buf(),
            zip,
        };
        let text = package
            .read_text(SSD_NAME)?
            .ok_or_else(|| SspError::NoSsdInArchive {
                archive: path.to_path_buf(),
            })?;
        let shown = package.shown(SSD_NAME);
        Ok((package, text, shown))
    }

    /// The path in the package of a `source` URI written in the SSD.
    pub(crate) fn resolve(&self, uri: &str) -> Result<String, String> {
        resolve(uri, matches!(self, Package::Folder { .. }))
    }

    /// How a resource is named in messages.
    pub(crate) fn shown(&self, resource: &str) -> String {
        match self {
            Package::Archive { path, .. } => format!("{}:{resource}", path.display()),
            Package::Folder { dir } => dir.join(resource).display().to_string(),
        }
    }

    /// The text of a resource, `None` if there is no such file.
    pub(crate) fn read_text(&mut self, resource: &str) -> Result<Option<String>, SspError> {
        match self {
            Package::Archive { path, zip } => {
                let mut entry = match zip.by_name(resource) {
                    Ok(entry) => entry,
                    Err(zip::result::ZipError::FileNotFound) => return Ok(None),
                    Err(source) => return Err(archive_entry(path, resource, source)),
                };
                let mut text = String::new();
                entry
                    .read_to_string(&mut text)
                    .map_err(|e| archive_entry(path, resource, e.into()))?;
                Ok(Some(text))
            }
            Package::Folder { dir } => {
                let file = dir.join(resource);
                if !file.is_file() {
                    return Ok(None);
                }
                std::fs::read_to_string(&file)
                    .map(Some)
                    .map_err(|source| SspError::Io { path: file, source })
            }
        }
    }

    /// The FMU at `resource` as a file on disk: extracted under `extract_dir` (at the same
    /// relative path) from an archive, or the file beside the SSD. `None` if there is none.
    pub(crate) fn fmu(
        &mut self,
        resource: &str,
        extract_dir: &Path,
    ) -> Result<Option<PathBuf>, SspError> {
        match self {
            Package::Archive { path, zip } => {
                let mut entry = match zip.by_name(resource) {
                    Ok(entry) if entry.is_file() => entry,
                    Ok(_) | Err(zip::result::ZipError::FileNotFound) => return Ok(None),
                    Err(source) => return Err(archive_entry(path, resource, source)),
                };
                let target = extract_dir.join(resource);
                let io = |source| SspError::Io {
                    path: target.clone(),
                    source,
                };
                if let Some(parent) = target.parent() {
                    std::fs::create_dir_all(parent).map_err(io)?;
                }
                let mut out = File::create(&target).map_err(io)?;
                std::io::copy(&mut entry, &mut out).map_err(io)?;
                Ok(Some(target))
            }
            Package::Folder { dir } => {
                let file = dir.join(resource);
                Ok(file.exists().then_some(file))
            }
        }
    }
}

fn archive_entry(archive: &Path, entry: &str, source: zip::result::ZipError) -> SspError {
    SspError::ArchiveEntry {
        archive: archive.to_path_buf(),
        entry: entry.to_string(),
        source,
    }
}

/// A relative `source` URI as a path in the package, `./` and `..` segments resolved.
/// Absolute paths and URIs with a scheme are refused (the reason is returned), and so is a
/// path that leaves an archive; beside a bare SSD, `../` reaches the folders above it.
/// `%XX` escapes are taken as written.
fn resolve(uri: &str, may_leave: bool) -> Result<String, String> {
    if uri.starts_with('/') {
        return Err(format!("absolute source {uri:?}"));
    }
    if let Some((scheme, _)) = uri.split_once(':') {
        if !scheme.contains('/') {
            return Err(format!("source {uri:?} with a URI scheme"));
        }
    }
    let mut segments: Vec<&str> = Vec::new();
    for segment in uri.split('/') {
        match segment {
            "" | "." => {}
            ".." if segments.last().is_some_and(|last| *last != "..") => {
                segments.pop();
            }
            ".." if may_leave => segments.push(".."),
            ".." => return Err(format!("source {uri:?} leaves the archive")),
            other => segments.push(other),
        }
    }
    Ok(segments.join("/"))
}

#[cfg(test)]
mod tests {
    use super::resolve;

    #[test]
    fn sources_resolve_inside_an_archive_only() {
        assert_eq!(
            resolve("resources/a.fmu", false).unwrap(),
            "resources/a.fmu"
        );
        assert_eq!(
            resolve("./resources/./x/../a.fmu", false).unwrap(),
            "resources/a.fmu"
        );
        assert!(resolve("../a.fmu", false)
            .unwrap_err()
            .contains("leaves the archive"));
        assert_eq!(
            resolve("../../fmus/a.fmu", true).unwrap(),
            "../../fmus/a.fmu"
        );
        assert!(resolve("/abs/a.fmu", true)
            .unwrap_err()
            .contains("absolute"));
        assert!(resolve("file:///a.fmu", true)
            .unwrap_err()
            .contains("scheme"));
    }
}
