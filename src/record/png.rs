//! PNG files of rendered views and figures (RGB, 8 bit), through the `png`
//! crate alone: the `image` crate around it (with its colour management)
//! was 23 s of a fresh build's compile time for these few calls.

use std::io::Write;
use std::path::Path;

use super::write_atomic;
use crate::error::Result;
use crate::vision::image::Image;

/// Writes `image` as an RGB PNG (the alpha channel is always opaque).
pub fn write_png(path: &Path, image: &Image) -> Result<()> {
    let rgb: Vec<u8> = image.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    write_rgb_png(path, &rgb, (image.width, image.height))
}

/// Writes RGB8 rows (a view's, or a figure's drawn into memory) as a PNG
/// at `path`, atomically.
pub fn write_rgb_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<()> {
    write_atomic(path, |w| encode_rgb(w, rgb, size))
}

/// RGB8 rows as a PNG, with the settings the files always had (fast
/// deflate, adaptive filtering: what `image`'s `PngEncoder::new` chose),
/// so that every PNG written before is written again byte for byte.
fn encode_rgb(w: impl Write, rgb: &[u8], (width, height): (u32, u32)) -> std::io::Result<()> {
    let mut encoder = png::Encoder::new(w, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::Filter::Adaptive);
    let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
    writer.write_image_data(rgb).map_err(std::io::Error::other)?;
    writer.finish().map_err(std::io::Error::other)
}

/// Reads an 8-bit PNG (grey, grey and alpha, RGB or RGBA; palettes
/// expanded) back as RGBA, for golden-image comparisons.
pub fn read_png(path: &Path) -> Result<Image> {
    let io = |e: std::io::Error| crate::Error::io(path, e);
    let file = std::fs::File::open(path).map_err(io)?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| io(std::io::Error::other(e)))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| io(std::io::Error::other("the image is too large to read")))?;
    let mut buf = vec![0; size];
    let frame = reader.next_frame(&mut buf).map_err(|e| io(std::io::Error::other(e)))?;
    let pixels = &buf[..frame.buffer_size()];
    let rgba: Vec<u8> = match (frame.color_type, frame.bit_depth) {
        (png::ColorType::Rgba, png::BitDepth::Eight) => pixels.to_vec(),
        (png::ColorType::Rgb, png::BitDepth::Eight) => {
            pixels.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect()
        }
        (png::ColorType::GrayscaleAlpha, png::BitDepth::Eight) => {
            pixels.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0], p[1]]).collect()
        }
        (png::ColorType::Grayscale, png::BitDepth::Eight) => pixels.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        (color, depth) => {
            return Err(io(std::io::Error::other(format!(
                "{color:?} at {depth:?} bits per channel: only 8-bit PNGs are read"
            ))));
        }
    };
    Ok(Image {
        width: frame.width,
        height: frame.height,
        rgba,
    })
}
