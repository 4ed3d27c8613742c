//! Reading an input file with a size limit, so that no input can exhaust memory: a path that
//! is neither a regular file nor a pipe (a directory, a device such as `/dev/zero`, a
//! socket) is refused, and a file, or a pipe's stream, larger than the limit is refused
//! with the limit in the message. The host library reads its own inputs (trials,
//! configurations) through the same functions.

use std::io::Read;
use std::path::Path;

/// Largest `model.toml`: 16 MiB.
pub const MODEL_TOML_LIMIT: u64 = 16 << 20;
/// Largest URDF: 256 MiB (a detailed robot's URDF is well under 1 MiB; meshes are separate
/// files, never read).
pub const URDF_LIMIT: u64 = 256 << 20;
/// Largest `.osim` model: 256 MiB, as a URDF (a full-body model with muscles is a few MiB).
pub const OSIM_LIMIT: u64 = 256 << 20;

/// `limit` bytes in words: `2 GiB`, `16 MiB`, `512 KiB`, `100 bytes`.
pub fn limit_text(limit: u64) -> String {
    for (shift, unit) in [(30, "GiB"), (20, "MiB"), (10, "KiB")] {
        if limit >= 1 << shift && limit.is_multiple_of(1 << shift) {
            return format!("{} {unit}", limit >> shift);
        }
    }
    format!("{limit} bytes")
}

/// Opens `path`, the `what` (e.g. `trial file`), for reading at most `limit` bytes: refused
/// (with a message saying why) unless it is a regular file of at most `limit` bytes or a
/// pipe. The caller reads through `take(limit + 1)` and calls [`too_large`] when it got
/// more than `limit`.
pub fn open_capped(path: &Path, limit: u64, what: &str) -> Result<std::fs::File, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    let ft = meta.file_type();
    if ft.is_dir() {
        return Err(format!("the {what} is a directory, not a file"));
    }
    if !ft.is_file() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            let kind = if ft.is_fifo() {
                None
            } else if ft.is_char_device() {
                Some("a character device")
            } else if ft.is_block_device() {
                Some("a block device")
            } else if ft.is_socket() {
                Some("a socket")
            } else {
                Some("not a regular file")
            };
            if let Some(kind) = kind {
                return Err(format!(
                    "the {what} is {kind}, not a regular file (or a pipe)"
                ));
            }
        }
    } else if meta.len() > limit {
        return Err(too_large(what, limit));
    }
    std::fs::File::open(path).map_err(|e| e.to_string())
}

/// The message of a `what` over its `limit`: `the trial file is larger than the 2 GiB limit`.
pub fn too_large(what: &str, limit: u64) -> String {
    format!("the {what} is larger than the {} limit", limit_text(limit))
}

/// Reads `path`, the `what`, as UTF-8 text of at most `limit` bytes (see [`open_capped`]);
/// the error says why without the path.
pub fn read_text_capped(path: &Path, limit: u64, what: &str) -> Result<String, String> {
    let f = open_capped(path, limit, what)?;
    let mut bytes = Vec::new();
    f.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > limit {
        return Err(too_large(what, limit));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "the {what} is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_large_files_are_refused_with_the_limit() {
        let d = std::env::temp_dir();
        let e = read_text_capped(&d, 100, "URDF").unwrap_err();
        assert!(e.contains("directory"), "{e}");
        #[cfg(unix)]
        {
            let e = read_text_capped(Path::new("/dev/zero"), 100, "URDF").unwrap_err();
            assert!(e.contains("character device"), "{e}");
        }
        let p = d.join(format!("dynamocap-files-{}.txt", std::process::id()));
        std::fs::write(&p, "x".repeat(101)).unwrap();
        let e = read_text_capped(&p, 100, "URDF").unwrap_err();
        assert_eq!(e, "the URDF is larger than the 100 bytes limit");
        assert_eq!(read_text_capped(&p, 101, "URDF").unwrap().len(), 101);
        std::fs::write(&p, [0xffu8, 0xfe]).unwrap();
        assert!(read_text_capped(&p, 100, "URDF")
            .unwrap_err()
            .contains("not UTF-8"));
        let _ = std::fs::remove_file(&p);
        assert_eq!(limit_text(2 << 30), "2 GiB");
        assert_eq!(limit_text(16 << 20), "16 MiB");
    }
}
