//! Writes a sample output folder to `<dir>`: three frames (5, 0, 5 parcels),
//! and a one-frame folder with zero parcels to `<dir>/empty`.
//!
//! `cargo run --example write_sample -- <dir>` then
//! `.venv/bin/python tests/python/check_output.py <dir>`.

#[path = "../tests/io_sample/mod.rs"]
mod common;

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).ok_or("usage: write_sample <dir>")?);
    std::fs::create_dir_all(&dir)?;
    let samples = [
        common::Sample::new(0, 5),
        common::Sample::new(1, 0),
        common::Sample::new(2, 5),
    ];
    common::write_folder(&dir, &samples)?;
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty)?;
    common::write_folder(&empty, &[common::Sample::new(0, 0)])?;
    println!("wrote {}", dir.display());
    Ok(())
}
