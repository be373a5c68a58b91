//! Images as the vision code reads them: an owned RGBA8 buffer
//! ([`Image`]) and a borrowed view of one ([`ImageRgba`]), wherever its
//! bytes lie (a host copy, or a mapped GPU readback).

/// An RGBA8 image, rows top to bottom, tightly packed.
#[derive(Debug, Clone, Copy)]
pub struct ImageRgba<'a> {
    pub width: u32,
    pub height: u32,
    pub data: &'a [u8],
}

/// One rendered view: tightly packed RGBA8 rows, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Image {
    /// The image as the extractor reads it.
    pub fn view(&self) -> ImageRgba<'_> {
        ImageRgba {
            width: self.width,
            height: self.height,
            data: &self.rgba,
        }
    }

    /// The pixel at column `u`, row `v`.
    pub fn pixel(&self, u: u32, v: u32) -> [u8; 4] {
        let i = 4 * (v as usize * self.width as usize + u as usize);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }
}

/// Copies views (wherever they lie) into reused host images.
pub fn copy_views(dst: &mut Vec<Image>, src: &[ImageRgba<'_>]) {
    dst.resize_with(src.len(), || Image {
        width: 0,
        height: 0,
        rgba: Vec::new(),
    });
    for (d, s) in dst.iter_mut().zip(src) {
        d.width = s.width;
        d.height = s.height;
        d.rgba.clear();
        d.rgba.extend_from_slice(s.data);
    }
}
