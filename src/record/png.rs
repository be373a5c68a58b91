//! PNG files of rendered views (RGB, 8 bit), written atomically.

use std::path::Path;

use image::ImageEncoder;
use image::codecs::png::PngEncoder;

use super::write_atomic;
use crate::error::Result;
use crate::vision::image::Image;

/// Writes `image` as an RGB PNG (the alpha channel is always opaque).
pub fn write_png(path: &Path, image: &Image) -> Result<()> {
    let rgb: Vec<u8> = image.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    write_atomic(path, |w| {
        PngEncoder::new(w)
            .write_image(&rgb, image.width, image.height, image::ExtendedColorType::Rgb8)
            .map_err(std::io::Error::other)
    })
}

/// Writes an RGB8 buffer (a figure's, drawn into memory) as a PNG at
/// `path` (the caller makes it atomic): plotters' own encoder would build
/// a second, older `image` crate.
pub fn write_rgb_png(path: &Path, rgb: &[u8], (width, height): (u32, u32)) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| crate::Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    PngEncoder::new(&mut w)
        .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| crate::Error::io(path, std::io::Error::other(e)))?;
    std::io::Write::flush(&mut w).map_err(|e| crate::Error::io(path, e))
}

/// Reads a PNG back as RGBA (for golden-image comparisons).
pub fn read_png(path: &Path) -> Result<Image> {
    let img = image::open(path)
        .map_err(|e| crate::Error::io(path, std::io::Error::other(e)))?
        .to_rgba8();
    Ok(Image {
        width: img.width(),
        height: img.height(),
        rgba: img.into_raw(),
    })
}
