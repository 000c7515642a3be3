//! Reading the files a user names, refusing what is not a regular file: a folder, a device
//! (`/dev/zero` never ends), a FIFO (blocks until a writer comes), a socket or a symlink
//! loop each get a message that says which it is, instead of a hang or a misleading "does
//! not exist". Symlinks are followed: a link to a regular file is fine.

use std::fs::{File, Metadata};
use std::io::{self, Read};
use std::path::Path;

/// What kind of thing is at `path` when it is not a regular file.
fn kind_of(meta: &Metadata) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_file() {
        None
    } else if t.is_dir() {
        Some("a folder")
    } else if t.is_fifo() {
        Some("a FIFO (named pipe)")
    } else if t.is_char_device() || t.is_block_device() {
        Some("a device")
    } else if t.is_socket() {
        Some("a socket")
    } else {
        Some("not a regular file")
    }
}

/// The metadata of the regular file at `path` (symlinks followed), or an error whose text
/// names the path and what is wrong with it: missing, a folder, a device, a FIFO, a symlink
/// loop, or unreadable.
pub fn regular(path: &Path) -> io::Result<Metadata> {
    let meta = std::fs::metadata(path).map_err(|e| explain(path, e))?;
    match kind_of(&meta) {
        None => Ok(meta),
        Some(kind) => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("`{}` is {kind}, not a regular file", path.display()),
        )),
    }
}

/// An I/O error on `path` as a sentence that names it.
pub fn explain(path: &Path, e: io::Error) -> io::Error {
    let p = path.display();
    let text = match e.kind() {
        io::ErrorKind::NotFound => match std::fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => format!("`{p}` is a symlink to something that does not exist"),
            _ => format!("`{p}` does not exist"),
        },
        io::ErrorKind::PermissionDenied => format!("`{p}` cannot be read: permission denied"),
        _ if e.raw_os_error() == Some(libc::ELOOP) => format!("`{p}` is a symlink loop"),
        _ => format!("cannot read `{p}`: {e}"),
    };
    io::Error::new(e.kind(), text)
}

/// Opens the regular file at `path` for reading ([`regular`]'s errors otherwise).
pub fn open(path: &Path) -> io::Result<File> {
    regular(path)?;
    File::open(path).map_err(|e| explain(path, e))
}

/// Reads the regular file at `path` whole, refusing one of more than `limit` bytes.
pub fn read(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    let meta = regular(path)?;
    if meta.len() > limit {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("`{}` has {} bytes, more than the {limit} this file may have", path.display(), meta.len()),
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    File::open(path).map_err(|e| explain(path, e))?.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// [`read`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64) -> io::Result<String> {
    String::from_utf8(read(path, limit)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, format!("`{}` is not UTF-8 text", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_is_not_a_regular_file_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("a.txt");
        std::fs::write(&file, "hello").unwrap();
        assert_eq!(read_text(&file, 100).unwrap(), "hello");
        let msg = |p: &Path| read(p, 100).unwrap_err().to_string();
        assert!(msg(tmp.path()).ends_with("is a folder, not a regular file"), "{}", msg(tmp.path()));
        assert!(msg(Path::new("/dev/zero")).ends_with("is a device, not a regular file"));
        assert!(msg(&tmp.path().join("none")).ends_with("does not exist"));
        let zero = tmp.path().join("zero");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        assert!(msg(&zero).ends_with("is a device, not a regular file"), "{}", msg(&zero));
        let (a, b) = (tmp.path().join("loop-a"), tmp.path().join("loop-b"));
        std::os::unix::fs::symlink(&b, &a).unwrap();
        std::os::unix::fs::symlink(&a, &b).unwrap();
        assert!(msg(&a).ends_with("is a symlink loop"), "{}", msg(&a));
        let dangling = tmp.path().join("dangling");
        std::os::unix::fs::symlink(tmp.path().join("gone"), &dangling).unwrap();
        assert!(msg(&dangling).contains("a symlink to something that does not exist"), "{}", msg(&dangling));
        assert!(read(&file, 3).unwrap_err().to_string().contains("more than the 3"));
        let fifo = tmp.path().join("fifo");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        assert!(msg(&fifo).ends_with("is a FIFO (named pipe), not a regular file"), "{}", msg(&fifo));
    }
}
