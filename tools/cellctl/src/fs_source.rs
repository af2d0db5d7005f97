//! Robot descriptions from the file system, for the model crate's loader (which does no I/O).

use model::DescriptionSource;

/// Reads description files relative to the current directory (or absolute).
pub struct FsSource;

impl DescriptionSource for FsSource {
    fn read(&mut self, path: &str) -> Result<String, String> {
        std::fs::read_to_string(path).map_err(|e| e.to_string())
    }
}
