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

/// A rectangle of a view's pixels: columns `x .. x + width`, rows
/// `y .. y + height`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Rect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl Rect {
    /// The whole of a `width` × `height` image.
    pub fn full(width: u32, height: u32) -> Self {
        Self {
            x: 0,
            y: 0,
            width,
            height,
        }
    }

    /// The rectangle of an inclusive box (u_min, v_min, u_max, v_max).
    pub fn of_box(b: [u32; 4]) -> Self {
        Self {
            x: b[0],
            y: b[1],
            width: b[2] + 1 - b[0],
            height: b[3] + 1 - b[1],
        }
    }

    /// One past the last column.
    pub fn right(&self) -> u32 {
        self.x + self.width
    }

    /// One past the last row.
    pub fn bottom(&self) -> u32 {
        self.y + self.height
    }

    pub fn area(&self) -> u64 {
        self.width as u64 * self.height as u64
    }

    /// Whether the inclusive box `b` lies inside.
    pub fn contains_box(&self, b: [u32; 4]) -> bool {
        b[0] >= self.x && b[1] >= self.y && b[2] < self.right() && b[3] < self.bottom()
    }

    /// Whether `other` lies inside.
    pub fn contains(&self, other: &Rect) -> bool {
        other.x >= self.x && other.y >= self.y && other.right() <= self.right() && other.bottom() <= self.bottom()
    }

    /// Whether the two overlap or share an edge (a component could run
    /// from one into the other).
    pub fn touches(&self, other: &Rect) -> bool {
        self.x <= other.right() && other.x <= self.right() && self.y <= other.bottom() && other.y <= self.bottom()
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, other: &Rect) -> Rect {
        let (x, y) = (self.x.min(other.x), self.y.min(other.y));
        Rect {
            x,
            y,
            width: self.right().max(other.right()) - x,
            height: self.bottom().max(other.bottom()) - y,
        }
    }

    /// Whether pixel (u, v) lies on an edge of this rectangle that is not
    /// an edge of the `width` × `height` image: a component there may go
    /// on outside the rectangle.
    pub fn on_inner_edge(&self, u: u32, v: u32, width: u32, height: u32) -> bool {
        (u == self.x && self.x > 0)
            || (v == self.y && self.y > 0)
            || (u + 1 == self.right() && self.right() < width)
            || (v + 1 == self.bottom() && self.bottom() < height)
    }
}

/// Merges rectangles until no two touch (each pixel then belongs to at
/// most one, and a component in one cannot run into another). The result
/// is sorted by row, then column.
pub fn merge_touching(mut rects: Vec<Rect>) -> Vec<Rect> {
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for a in 0..rects.len() {
            for b in a + 1..rects.len() {
                if rects[a].touches(&rects[b]) {
                    rects[a] = rects[a].union(&rects[b]);
                    rects.swap_remove(b);
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    rects.sort_by_key(|r| (r.y, r.x));
    rects
}

/// The pixels of `within` whose centres (pixel (i, j) is centred on
/// (i, j), as [`super::camera::Intrinsics::project`] has it) lie in the box
/// `b` (u_min, v_min, u_max, v_max) grown by `grow` px, as an inclusive
/// box; `None` where there are none.
pub fn pixels_centred_in(b: [f64; 4], grow: f64, within: &Rect) -> Option<[u32; 4]> {
    let lo = [
        (b[0].ceil() - grow).max(within.x as f64),
        (b[1].ceil() - grow).max(within.y as f64),
    ];
    let hi = [
        (b[2].floor() + grow).min((within.right() - 1) as f64),
        (b[3].floor() + grow).min((within.bottom() - 1) as f64),
    ];
    // Within `within`, so the casts hold.
    (lo[0] <= hi[0] && lo[1] <= hi[1]).then(|| [lo[0] as u32, lo[1] as u32, hi[0] as u32, hi[1] as u32])
}

/// The pixels of one rectangle of a view, wherever they lie: RGBA8 rows
/// `stride` bytes apart (a GPU readback pads its rows).
#[derive(Debug, Clone, Copy)]
pub struct WindowRgba<'a> {
    pub rect: Rect,
    pub stride: usize,
    pub data: &'a [u8],
}

impl<'a> WindowRgba<'a> {
    /// A whole image as one window.
    pub fn whole(img: &ImageRgba<'a>) -> Self {
        Self {
            rect: Rect::full(img.width, img.height),
            stride: 4 * img.width as usize,
            data: img.data,
        }
    }

    /// The window's rows, top first, each `4 × width` bytes (without the
    /// padding between them).
    pub fn rows(&self) -> impl Iterator<Item = &'a [u8]> + '_ {
        let row = 4 * self.rect.width as usize;
        (0..self.rect.height as usize).map(move |r| &self.data[r * self.stride..r * self.stride + row])
    }

    /// The RGB of view pixel (u, v), which must lie in the window.
    #[inline]
    pub fn rgb(&self, u: u32, v: u32) -> &[u8] {
        let at = (v - self.rect.y) as usize * self.stride + 4 * (u - self.rect.x) as usize;
        &self.data[at..at + 3]
    }
}

/// A view as far as it was rendered: its size and the windows of it that
/// hold rendered pixels (one window of the whole view when it was
/// rendered whole).
#[derive(Debug, Clone)]
pub struct ViewRgba<'a> {
    pub width: u32,
    pub height: u32,
    pub windows: Vec<WindowRgba<'a>>,
}

impl<'a> ViewRgba<'a> {
    pub fn whole(img: &ImageRgba<'a>) -> Self {
        Self {
            width: img.width,
            height: img.height,
            windows: vec![WindowRgba::whole(img)],
        }
    }

    /// Whether it is one window of the whole view.
    pub fn is_whole(&self) -> bool {
        self.windows.len() == 1 && self.windows[0].rect == Rect::full(self.width, self.height)
    }
}

/// Owned copies of a view's windows, tightly packed (what image noise and
/// motion blur alter).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewWindows {
    pub width: u32,
    pub height: u32,
    pub windows: Vec<(Rect, Vec<u8>)>,
}

impl ViewWindows {
    /// A copy of `view`.
    pub fn of(view: &ViewRgba<'_>) -> Self {
        let mut copy = Self::default();
        copy.copy_from(view);
        copy
    }

    /// Replaces the contents with a copy of `view`.
    pub fn copy_from(&mut self, view: &ViewRgba<'_>) {
        self.width = view.width;
        self.height = view.height;
        self.windows.resize_with(view.windows.len(), Default::default);
        for ((rect, data), w) in self.windows.iter_mut().zip(&view.windows) {
            *rect = w.rect;
            data.clear();
            w.rows().for_each(|r| data.extend_from_slice(r));
        }
    }

    pub fn view(&self) -> ViewRgba<'_> {
        ViewRgba {
            width: self.width,
            height: self.height,
            windows: self
                .windows
                .iter()
                .map(|(rect, data)| WindowRgba {
                    rect: *rect,
                    stride: 4 * rect.width as usize,
                    data,
                })
                .collect(),
        }
    }

    /// The whole image, when the view was rendered whole.
    pub fn to_image(&self) -> Option<Image> {
        let view = self.view();
        view.is_whole().then(|| Image {
            width: self.width,
            height: self.height,
            rgba: self.windows[0].1.clone(),
        })
    }
}

/// Copies views rendered whole (wherever they lie, rows padded or not)
/// into reused host images.
pub fn copy_whole_views(dst: &mut Vec<Image>, src: &[ViewRgba<'_>]) {
    dst.resize_with(src.len(), || Image {
        width: 0,
        height: 0,
        rgba: Vec::new(),
    });
    for (d, s) in dst.iter_mut().zip(src) {
        assert!(s.is_whole(), "a view not rendered whole has no image");
        d.width = s.width;
        d.height = s.height;
        d.rgba.clear();
        s.windows[0].rows().for_each(|r| d.rgba.extend_from_slice(r));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touching_rectangles_merge_into_disjoint_ones() {
        let r = |x, y, width, height| Rect { x, y, width, height };
        // a and b share an edge, c is apart; d overlaps c.
        let merged = merge_touching(vec![r(0, 0, 10, 10), r(10, 0, 5, 5), r(40, 40, 4, 4), r(42, 42, 8, 8)]);
        assert_eq!(merged, vec![r(0, 0, 15, 10), r(40, 40, 10, 10)]);
        for (k, a) in merged.iter().enumerate() {
            for b in &merged[k + 1..] {
                assert!(!a.touches(b));
            }
        }
    }

    #[test]
    fn inner_edges_are_the_edges_inside_the_image() {
        let full = Rect::full(64, 48);
        assert!(!full.on_inner_edge(0, 0, 64, 48) && !full.on_inner_edge(63, 47, 64, 48));
        let w = Rect {
            x: 0,
            y: 10,
            width: 20,
            height: 10,
        };
        assert!(!w.on_inner_edge(0, 15, 64, 48), "the image's own edge");
        assert!(w.on_inner_edge(19, 15, 64, 48) && w.on_inner_edge(5, 10, 64, 48) && w.on_inner_edge(5, 19, 64, 48));
        assert!(!w.on_inner_edge(5, 15, 64, 48));
    }
}
