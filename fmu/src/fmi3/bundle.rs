//! An `.fmu` archive: modelDescription.xml and the shared library under
//! `binaries/x86_64-linux/`, written to a temporary file and renamed into place.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

use super::description::model_description;
use super::model::Model;

/// FMI 3.0's platform tuple for this build.
pub const PLATFORM: &str = "x86_64-linux";

/// Writes `out` (an .fmu) for model `M` with the shared library at `library`.
pub fn bundle<M: Model>(library: &Path, out: &Path) -> anyhow::Result<()> {
    let info = M::info();
    let lib = std::fs::read(library).with_context(|| format!("reading {}", library.display()))?;
    let tmp = out.with_extension("fmu.tmp");
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    zip.start_file("modelDescription.xml", opts)?;
    zip.write_all(model_description::<M>().as_bytes())?;
    zip.add_directory("binaries/", opts)?;
    zip.add_directory(format!("binaries/{PLATFORM}/"), opts)?;
    zip.start_file(
        format!("binaries/{PLATFORM}/{}.so", info.identifier),
        opts.unix_permissions(0o755),
    )?;
    zip.write_all(&lib)?;
    zip.finish()?;
    std::fs::rename(&tmp, out).with_context(|| format!("renaming into {}", out.display()))?;
    Ok(())
}
