//! Run outputs: CSV time series, VTK frames (+ .pvd series), the JSON summary, PNG pictures.
//! Everything is flushed as it is written, so an interrupted run leaves valid files.

pub mod csv;
pub mod earlier_run;
#[cfg(feature = "cli")]
pub mod picture;
#[cfg(feature = "cli")]
pub mod run_folder;
pub mod summary;
pub mod vtk;

use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Write a file through a temporary one beside it and rename it into place, so that a reader
/// (or a run that is interrupted) only ever sees the old file or the whole new one. On an
/// error the temporary file is removed and the old file is left as it was.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    let result = std::fs::File::create(&tmp).and_then(|file| {
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        out.flush()
    });
    match result.and_then(|()| std::fs::rename(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The new contents replace the old whole; a failing writer leaves the old file and no
    /// temporary one behind.
    #[test]
    fn write_atomically_replaces_whole_or_not_at_all() {
        let dir = std::env::temp_dir().join(format!("karman-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("table.csv");
        write_atomically(&path, |w| writeln!(w, "a,b")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n");
        let failed = write_atomically(&path, |w| {
            writeln!(w, "half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(failed.is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n");
        assert!(!dir.join("table.csv.tmp").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
