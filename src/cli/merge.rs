//! `raytree merge`: the parts of a farm render joined into the full frame.

use std::time::Instant;

use super::args::MergeArgs;
use super::CliError;
use crate::film::{self, merge::merge_exr};

pub(super) fn run(a: &MergeArgs) -> Result<(), CliError> {
    let start = Instant::now();
    film::check_writable(&a.output)?;
    if let Some(p) = a.parts.iter().find(|p| **p == a.output) {
        return Err(CliError::Usage(format!(
            "{}: the output is one of the parts",
            p.display()
        )));
    }
    let s = merge_exr(&a.parts, &a.output)?;
    if !a.quiet {
        eprintln!(
            "merged {} parts into {}×{} ({} channels) in {:.3} s → {}",
            s.parts,
            s.width,
            s.height,
            s.channels,
            start.elapsed().as_secs_f64(),
            a.output.display()
        );
    }
    Ok(())
}
