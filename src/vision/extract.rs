//! Marker extraction: coloured blobs → per-robot area and sub-pixel
//! centroid, corrected for the sphere-ellipse bias.
//!
//! The scene is built so that every pixel is one marker colour c plus some
//! grey: p = α c + γ (1, 1, 1) (background, arms and posts are exactly
//! grey, markers emissive and saturated with one channel at 0). So
//! - a pixel is marker-coloured when its chroma max(p) − min(p) is large,
//!   and its hue names the marker;
//! - its coverage α follows linearly from p by least squares over the
//!   three channels, unbiased under additive noise, whatever the grey
//!   behind it (a link, the post, the background).
//!
//! Stages: label (chroma + hue → palette entry), connected components
//! (4-connected flood fill; specks below `min_pixels` dropped; one blob per
//! colour, the largest), refine (coverage-weighted centroid over the blob's
//! window dilated by 2 px, pixels of other colours left out, α snapped to 0
//! or 1 within 3.5 σ̂ of those values so that only the rim, where the
//! position information is, carries noise), and the sphere-bias
//! correction (the centroid is the ellipse centre; the result is the
//! projection of the sphere centre).

use super::camera::Intrinsics;
use super::image::{ImageRgba, ViewRgba, WindowRgba};
use super::undistort::UndistortMap;

/// Parameters of the extractor. Defaults suit the palette and noise up to
/// σ ≈ 10 grey levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractorParams {
    /// Chroma (max − min channel) from which a pixel counts as coloured,
    /// grey levels. Default 40: above 4σ of σ = 8 noise on grey, below the
    /// 50 % rim of any palette colour (≥ 128).
    pub chroma_threshold: u8,
    /// Largest hue distance to a palette colour, degrees (palette hues are
    /// 15° apart). Default 6.
    pub hue_tolerance_deg: f64,
    /// Fewest labelled pixels of a blob; smaller components are specks.
    /// Default 4.
    pub min_pixels: usize,
}

impl Default for ExtractorParams {
    fn default() -> Self {
        Self {
            chroma_threshold: 40,
            hue_tolerance_deg: 6.0,
            min_pixels: 4,
        }
    }
}

/// One marker found in one image.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Blob {
    /// Palette index = robot index.
    pub robot: usize,
    /// Σ α: the blob's area in pixels (with a lens: in the pinhole image,
    /// Σ α × each pixel's pinhole area).
    pub area_px: f64,
    /// Projection of the marker centre (sphere bias corrected), px; with a
    /// lens in the pinhole (undistorted) image.
    pub u: f64,
    pub v: f64,
    /// Coverage-weighted centroid in the image, px: without a lens the
    /// image ellipse's centre.
    pub centroid_u: f64,
    pub centroid_v: f64,
    /// Inclusive bounding box of the labelled pixels: u_min, v_min, u_max, v_max.
    pub bbox: [u32; 4],
    /// The blob reaches the image border: its centroid is not to be trusted.
    pub touches_border: bool,
    /// Components of the same colour dropped as specks or duplicates (in
    /// the windows extracted, when only windows were).
    pub rejected_components: u32,
}

/// Smallest coverage the refinement keeps, and how far from 1 it still
/// counts as full: the snap threshold 3.5 σ̂ is clamped to at least this,
/// so it is the threshold of a noise-free image (σ̂ = 0).
pub const MIN_SNAP: f64 = 0.02;

/// Pixels the refinement window extends past a blob's labelled box.
const WINDOW_PAD: u32 = 2;

/// The window a blob with labelled box `bbox` is refined in: the box grown
/// by [`WINDOW_PAD`], clipped to a `width` × `height` image.
pub fn refine_window(bbox: [u32; 4], width: u32, height: u32) -> [u32; 4] {
    [
        bbox[0].saturating_sub(WINDOW_PAD),
        bbox[1].saturating_sub(WINDOW_PAD),
        (bbox[2] + WINDOW_PAD).min(width - 1),
        (bbox[3] + WINDOW_PAD).min(height - 1),
    ]
}

/// Whether a labelled box reaches the image border.
pub fn touches_border(bbox: [u32; 4], width: u32, height: u32) -> bool {
    bbox[0] == 0 || bbox[1] == 0 || bbox[2] == width - 1 || bbox[3] == height - 1
}

/// The least-squares coverage of palette colour `c` in a pixel p = α c +
/// γ (1, 1, 1) is α = (3 p·c − Σc Σp) / det: returns (Σc, det), with
/// det = 3 ‖c‖² − (Σc)², exact integers.
pub fn coverage_system(c: [u8; 3]) -> (u32, u32) {
    let c = c.map(u32::from);
    let sum: u32 = c.iter().sum();
    (sum, 3 * c.iter().map(|v| v * v).sum::<u32>() - sum * sum)
}

/// Hue in degrees [0, 360) of a chroma vector (r, g, b ≥ 0).
fn hue_deg(r: f64, g: f64, b: f64) -> f64 {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    if d <= 0.0 {
        return 0.0;
    }
    let h = if max == r {
        ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        (b - r) / d + 2.0
    } else {
        (r - g) / d + 4.0
    };
    60.0 * h
}

/// Extractor with reusable scratch buffers (setup apart from work).
pub struct Extractor {
    params: ExtractorParams,
    /// Palette colours, index = robot.
    palette: Vec<[u8; 3]>,
    /// Half-degree hue bins → palette index + 1 (0: no marker).
    hue_table: Vec<u16>,
    /// Per pixel: palette index + 1, or 0. Only the pixels in `marked` are
    /// non-zero, so the next image clears just those.
    labels: Vec<u16>,
    /// Labelled pixels of the last image, in increasing index.
    marked: Vec<u32>,
    stack: Vec<u32>,
    seen: Vec<bool>,
}

/// Whether every RGBA pixel of `px` is exactly grey (r = g = b), two
/// pixels per 64-bit word: in `w ^ (w >> 8)` bytes 0, 1 (and 4, 5) are
/// r ⊕ g and g ⊕ b of the first (second) pixel.
fn all_grey(px: &[u8]) -> bool {
    const MASK: u64 = 0x0000_ffff_0000_ffff;
    let mut words = px.chunks_exact(8);
    let mut diff = 0u64;
    for w in &mut words {
        let w = u64::from_le_bytes(w.try_into().expect("8 bytes"));
        diff |= (w ^ (w >> 8)) & MASK;
    }
    let tail = words.remainder();
    diff == 0 && tail.chunks_exact(4).all(|p| p[0] == p[1] && p[1] == p[2])
}

impl Extractor {
    /// `palette[k]` is robot k's colour; every colour must be saturated
    /// (one channel 0).
    pub fn new(params: ExtractorParams, palette: Vec<[u8; 3]>) -> Self {
        let mut hue_table = vec![0u16; 720];
        for (bin, slot) in hue_table.iter_mut().enumerate() {
            let h = (bin as f64 + 0.5) * 0.5;
            let best = palette
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    let hk = hue_deg(c[0] as f64, c[1] as f64, c[2] as f64);
                    let d = (h - hk).abs();
                    (k, d.min(360.0 - d))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((k, d)) = best
                && d <= params.hue_tolerance_deg
            {
                *slot = k as u16 + 1;
            }
        }
        Self {
            params,
            palette,
            hue_table,
            labels: Vec::new(),
            marked: Vec::new(),
            stack: Vec::new(),
            seen: Vec::new(),
        }
    }

    /// Stage 1 for one pixel: palette index + 1 of its colour, or 0 (too
    /// grey, or no palette hue near). The GPU path tabulates this for all
    /// 2^24 colours, so both paths label alike.
    #[inline]
    pub fn label_of(&self, r: u8, g: u8, b: u8) -> u16 {
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        if max - min < self.params.chroma_threshold {
            return 0;
        }
        let hue = hue_deg(r as f64, g as f64, b as f64);
        self.hue_table[((hue * 2.0) as usize).min(719)]
    }

    pub fn params(&self) -> &ExtractorParams {
        &self.params
    }

    /// Robot k's colour is entry k.
    pub fn palette(&self) -> &[[u8; 3]] {
        &self.palette
    }

    /// Finds every palette colour's marker in `img`.
    pub fn extract(&mut self, img: &ImageRgba, intrinsics: &Intrinsics) -> Vec<Blob> {
        self.extract_view(&ViewRgba::whole(img), intrinsics).blobs
    }

    /// Finds every palette colour's marker in the rendered windows of a
    /// view. A marker that lies, with its refinement window, inside one
    /// window gives exactly the blob it gives in the whole image: pixels
    /// are labelled, joined and refined in the whole image's coordinates
    /// and order. Colours that may go on outside the windows are listed in
    /// [`Extracted::cut`].
    pub fn extract_view(&mut self, view: &ViewRgba, intrinsics: &Intrinsics) -> Extracted {
        self.extract_view_through(view, intrinsics, None)
    }

    /// As [`Extractor::extract_view`], through a lens: each blob pixel
    /// enters the refinement at its pinhole position with its pinhole area
    /// (`lens`, the believed lens tabulated over the image), so that the
    /// centroid, the area and the sphere-bias correction are the pinhole
    /// image's (`intrinsics`: the believed ones). Labelling, components and
    /// boxes stay in the image.
    pub fn extract_view_through(
        &mut self,
        view: &ViewRgba,
        intrinsics: &Intrinsics,
        lens: Option<&UndistortMap>,
    ) -> Extracted {
        let (w, h) = (view.width as usize, view.height as usize);
        let n = w * h;
        if self.labels.len() == n {
            for &i in &self.marked {
                self.labels[i as usize] = 0;
                self.seen[i as usize] = false;
            }
        } else {
            self.labels.clear();
            self.labels.resize(n, 0);
            self.seen.clear();
            self.seen.resize(n, false);
        }
        self.marked.clear();
        let mut cut = vec![false; self.palette.len() + 1];
        for window in &view.windows {
            self.label_window(window, view.width, view.height, &mut cut);
        }
        let cut_robots = |cut: &[bool]| (1..cut.len()).filter(|&l| cut[l]).map(|l| l - 1).collect();
        if self.marked.is_empty() {
            return Extracted {
                blobs: Vec::new(),
                cut: cut_robots(&cut),
            };
        }
        // Stage 2: connected components, largest per colour; of equal ones
        // the first in the whole image's scan order, i.e. the one whose
        // first pixel comes first (a component inside one window is met
        // first at that pixel, as the windows are scanned row by row).
        // Per label: (pixel count, first pixel, bbox) of the best component,
        // and the count of components.
        let mut best: Vec<Option<(usize, usize, [u32; 4])>> = vec![None; self.palette.len() + 1];
        let mut components = vec![0u32; self.palette.len() + 1];
        for m in 0..self.marked.len() {
            let start = self.marked[m] as usize;
            let label = self.labels[start];
            if self.seen[start] {
                continue;
            }
            self.seen[start] = true;
            self.stack.clear();
            self.stack.push(start as u32);
            let mut count = 0usize;
            let mut bbox = [u32::MAX, u32::MAX, 0, 0];
            while let Some(p) = self.stack.pop() {
                let p = p as usize;
                count += 1;
                let (u, v) = ((p % w) as u32, (p / w) as u32);
                bbox = [bbox[0].min(u), bbox[1].min(v), bbox[2].max(u), bbox[3].max(v)];
                let mut visit = |q: usize| {
                    if self.labels[q] == label && !self.seen[q] {
                        self.seen[q] = true;
                        self.stack.push(q as u32);
                    }
                };
                if u > 0 {
                    visit(p - 1);
                }
                if (u as usize) + 1 < w {
                    visit(p + 1);
                }
                if v > 0 {
                    visit(p - w);
                }
                if (v as usize) + 1 < h {
                    visit(p + w);
                }
            }
            let l = label as usize;
            components[l] += 1;
            let better = |&(c, first, _): &(usize, usize, [u32; 4])| count > c || (count == c && start < first);
            if count >= self.params.min_pixels && best[l].as_ref().is_none_or(better) {
                best[l] = Some((count, start, bbox));
            }
        }
        // Stage 3: refine each colour's blob, in the window that holds its
        // refinement window.
        let mut blobs = Vec::new();
        for (l, found) in best.iter().enumerate() {
            let Some((_, _, bbox)) = *found else { continue };
            let robot = l - 1;
            let win = refine_window(bbox, view.width, view.height);
            let Some(window) = view.windows.iter().find(|x| x.rect.contains_box(win)) else {
                cut[l] = true;
                continue;
            };
            if let Some((mut blob, pinhole)) = self.refine(window, view.width, view.height, robot, bbox, lens) {
                blob.rejected_components = components[l] - 1;
                let [u, v] = sphere_bias_corrected(intrinsics, pinhole[0], pinhole[1], blob.area_px);
                blob.u = u;
                blob.v = v;
                blobs.push(blob);
            }
        }
        Extracted {
            blobs,
            cut: cut_robots(&cut),
        }
    }

    /// Stage 1 for one window: labels its coloured pixels (in the whole
    /// image's indices) and marks the colours found on its inner edges.
    /// Background and arms are exactly grey (r = g = b, chroma 0), so runs
    /// of 16 grey pixels are skipped with one test the compiler
    /// vectorises; only runs holding colour are classified.
    fn label_window(&mut self, window: &WindowRgba, width: u32, height: u32, cut: &mut [bool]) {
        const RUN: usize = 16;
        let threshold = self.params.chroma_threshold;
        let rect = window.rect;
        let row = 4 * rect.width as usize;
        // A window of unpadded rows is one run of pixels, as a whole image.
        let (lines, line_px) = if window.stride == row {
            (1, rect.width as usize * rect.height as usize)
        } else {
            (rect.height as usize, rect.width as usize)
        };
        let mut last = ([0u8; 3], self.label_of(0, 0, 0));
        for line in 0..lines {
            let data = &window.data[line * window.stride..line * window.stride + 4 * line_px];
            for (run, chunk) in data.chunks(4 * RUN).enumerate() {
                if threshold > 0 && all_grey(chunk) {
                    continue;
                }
                for (k, px) in chunk.chunks_exact(4).enumerate() {
                    // A marker's inside is one colour: the last pixel's
                    // label is looked up again only when the colour changes.
                    let rgb = [px[0], px[1], px[2]];
                    if rgb != last.0 {
                        last = (rgb, self.label_of(rgb[0], rgb[1], rgb[2]));
                    }
                    let label = last.1;
                    if label != 0 {
                        // Position in the window, then in the image.
                        let at = line * line_px + run * RUN + k;
                        let (u, v) = (
                            rect.x + (at % rect.width as usize) as u32,
                            rect.y + (at / rect.width as usize) as u32,
                        );
                        let i = v as usize * width as usize + u as usize;
                        self.labels[i] = label;
                        self.marked.push(i as u32);
                        if rect.on_inner_edge(u, v, width, height) {
                            cut[label as usize] = true;
                        }
                    }
                }
            }
        }
    }

    /// The blob of `robot` whose labelled box is `bbox`, and its centroid
    /// in the pinhole image (the image's own without a lens).
    fn refine(
        &self,
        img: &WindowRgba,
        w: u32,
        h: u32,
        robot: usize,
        bbox: [u32; 4],
        lens: Option<&UndistortMap>,
    ) -> Option<(Blob, [f64; 2])> {
        let own = robot as u16 + 1;
        let c = self.palette[robot].map(|v| v as f64);
        let (c_sum, det) = coverage_system(self.palette[robot]);
        let (c_sum, det) = (c_sum as f64, det as f64);
        let alpha_of = |u: u32, v: u32| {
            let p = img.rgb(u, v);
            // A grey pixel's α is exactly 0 (every product and sum below
            // is an integer well within f64), and most of a window is grey.
            if p[0] == p[1] && p[1] == p[2] {
                return 0.0;
            }
            let (p_c, p_sum) = (
                p[0] as f64 * c[0] + p[1] as f64 * c[1] + p[2] as f64 * c[2],
                p[0] as f64 + p[1] as f64 + p[2] as f64,
            );
            (3.0 * p_c - c_sum * p_sum) / det
        };
        let win = refine_window(bbox, w, h);
        // Noise level of α from the ring outside the labelled box: the
        // median of |α| there, where the zeros (grey pixels) come first.
        let (mut zeros, mut ring) = (0usize, Vec::new());
        for v in win[1]..=win[3] {
            for u in win[0]..=win[2] {
                let inside = u >= bbox[0] && u <= bbox[2] && v >= bbox[1] && v <= bbox[3];
                let i = (v * w + u) as usize;
                if !inside && self.labels[i] == 0 {
                    let a = alpha_of(u, v).abs();
                    if a == 0.0 {
                        zeros += 1;
                    } else {
                        ring.push(a);
                    }
                }
            }
        }
        let mid = (zeros + ring.len()) / 2;
        let sigma = if mid < zeros || ring.is_empty() {
            0.0
        } else {
            let at = mid - zeros;
            ring.select_nth_unstable_by(at, f64::total_cmp);
            1.4826 * ring[at]
        };
        let snap = (3.5 * sigma).clamp(MIN_SNAP, 0.4);
        let (mut sa, mut su, mut sv) = (0.0, 0.0, 0.0);
        // The same sums over the pixels' pinhole positions and areas.
        let (mut pa, mut pu, mut pv) = (0.0, 0.0, 0.0);
        for v in win[1]..=win[3] {
            for u in win[0]..=win[2] {
                let i = (v * w + u) as usize;
                let label = self.labels[i];
                if label != 0 && label != own {
                    continue;
                }
                let mut a = alpha_of(u, v);
                if a < snap {
                    continue;
                }
                if a > 1.0 - snap {
                    a = 1.0;
                }
                sa += a;
                su += a * u as f64;
                sv += a * v as f64;
                if let Some(map) = lens {
                    let ([x, y], area) = map.at(u, v);
                    let weight = a * area;
                    pa += weight;
                    pu += weight * x;
                    pv += weight * y;
                }
            }
        }
        if sa <= 0.0 {
            return None;
        }
        let (area_px, pinhole) = match lens {
            Some(_) => (pa, [pu / pa, pv / pa]),
            None => (sa, [su / sa, sv / sa]),
        };
        Some((
            Blob {
                robot,
                area_px,
                u: pinhole[0],
                v: pinhole[1],
                centroid_u: su / sa,
                centroid_v: sv / sa,
                bbox,
                touches_border: touches_border(bbox, w, h),
                rejected_components: 0,
            },
            pinhole,
        ))
    }
}

/// The blobs of a view's windows, and the colours that may go on outside
/// them.
#[derive(Debug, Clone, PartialEq)]
pub struct Extracted {
    pub blobs: Vec<Blob>,
    /// Robots (palette indices) whose colour has pixels on an inner edge
    /// of a window, or whose blob's refinement window is not inside one
    /// window: their blob, or its absence, may differ from the whole
    /// image's. Empty for a whole image.
    pub cut: Vec<usize>,
}

/// From the image ellipse of a sphere (its centre and area, px) back to the
/// projection of the sphere's centre. With C = cos²θ (θ: the centre ray's
/// angle to the optical axis) and s = sin²α (α: the sphere's angular
/// radius), the ellipse centre is the projection scaled by C/(C − s) and
/// its area is π f² s √(1 − s)/(C − s)^{3/2} (see
/// [`super::camera::sphere_image`]); both are solved by fixed-point
/// iteration, which converges in a few steps for small spheres.
pub fn sphere_bias_corrected(intrinsics: &Intrinsics, u: f64, v: f64, area_px: f64) -> [f64; 2] {
    let f = intrinsics.focal_px;
    let (xe, ye) = ((u - intrinsics.cx) / f, (v - intrinsics.cy) / f);
    let t_e2 = xe * xe + ye * ye;
    let area_n = area_px / (std::f64::consts::PI * f * f);
    let mut c2 = 1.0 / (1.0 + t_e2);
    let mut s = area_n * c2.powf(1.5);
    let mut k = 1.0;
    for _ in 0..6 {
        k = c2 / (c2 - s).max(1e-12);
        let tan2 = t_e2 / (k * k);
        c2 = 1.0 / (1.0 + tan2);
        s = (area_n * (c2 - s).max(0.0).powf(1.5) / (1.0 - s).max(1e-12).sqrt()).min(0.5 * c2);
    }
    [intrinsics.cx + f * xe / k, intrinsics.cy + f * ye / k]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::image::Rect;

    /// A 96 × 64 image: grey 10 with a grey-90 bar across it, and discs of
    /// `palette[k]` at `centres[k]` (radius 6 px, coverage by 8 × 8
    /// supersampling, blended over what is behind).
    fn image(palette: &[[u8; 3]], centres: &[[f64; 2]]) -> Vec<u8> {
        let (w, h) = (96usize, 64usize);
        let mut rgba = vec![0u8; 4 * w * h];
        for v in 0..h {
            for u in 0..w {
                let grey = if (30..34).contains(&v) { 90.0 } else { 10.0 };
                let mut px = [grey; 3];
                for (c, centre) in palette.iter().zip(centres) {
                    let mut inside = 0;
                    for sy in 0..8 {
                        for sx in 0..8 {
                            let x = u as f64 - 0.5 + (sx as f64 + 0.5) / 8.0 - centre[0];
                            let y = v as f64 - 0.5 + (sy as f64 + 0.5) / 8.0 - centre[1];
                            inside += (x * x + y * y <= 36.0) as u32;
                        }
                    }
                    let a = inside as f64 / 64.0;
                    for k in 0..3 {
                        px[k] = a * c[k] as f64 + (1.0 - a) * px[k];
                    }
                }
                let i = 4 * (v * w + u);
                for k in 0..3 {
                    rgba[i + k] = px[k].round() as u8;
                }
                rgba[i + 3] = 255;
            }
        }
        rgba
    }

    /// The pixels of `rect` of a 96-wide image, rows packed.
    fn crop(rgba: &[u8], rect: Rect) -> Vec<u8> {
        let mut out = Vec::new();
        for v in rect.y..rect.bottom() {
            let at = 4 * (v as usize * 96 + rect.x as usize);
            out.extend_from_slice(&rgba[at..at + 4 * rect.width as usize]);
        }
        out
    }

    #[test]
    fn a_marker_inside_a_window_gives_the_blob_of_the_whole_image() {
        let palette = vec![[255, 0, 0], [0, 255, 0], [0, 0, 255]];
        // Robot 1 sits on the bar; robot 2 is cut by the second window.
        let rgba = image(&palette, &[[20.3, 15.7], [60.6, 31.2], [85.0, 50.0]]);
        let intr = Intrinsics {
            width: 96,
            height: 64,
            focal_px: 80.0,
            cx: 47.5,
            cy: 31.5,
            ..Default::default()
        };
        let mut ex = Extractor::new(ExtractorParams::default(), palette);
        let whole = ex.extract(
            &ImageRgba {
                width: 96,
                height: 64,
                data: &rgba,
            },
            &intr,
        );
        assert_eq!(whole.len(), 3);
        let rects = [
            Rect {
                x: 8,
                y: 4,
                width: 25,
                height: 24,
            },
            Rect {
                x: 48,
                y: 18,
                width: 40,
                height: 36,
            },
        ];
        let crops: Vec<Vec<u8>> = rects.iter().map(|&r| crop(&rgba, r)).collect();
        // Windows given in either order, packed or with padded rows.
        for order in [[0, 1], [1, 0]] {
            let windows = order
                .iter()
                .map(|&k| WindowRgba {
                    rect: rects[k],
                    stride: 4 * rects[k].width as usize,
                    data: &crops[k],
                })
                .collect();
            let got = ex.extract_view(
                &ViewRgba {
                    width: 96,
                    height: 64,
                    windows,
                },
                &intr,
            );
            for robot in [0, 1] {
                let find = |blobs: &[Blob]| *blobs.iter().find(|b| b.robot == robot).unwrap();
                assert_eq!(find(&got.blobs), find(&whole), "robot {robot}, windows {order:?}");
            }
            assert_eq!(got.cut, vec![2], "robot 2 runs over the second window's edge");
        }
        // The whole image as a window of padded rows is the whole image.
        let stride = 4 * 96 + 64;
        let mut padded = vec![0u8; stride * 64];
        for v in 0..64 {
            padded[v * stride..v * stride + 4 * 96].copy_from_slice(&rgba[4 * 96 * v..4 * 96 * (v + 1)]);
        }
        let got = ex.extract_view(
            &ViewRgba {
                width: 96,
                height: 64,
                windows: vec![WindowRgba {
                    rect: Rect::full(96, 64),
                    stride,
                    data: &padded,
                }],
            },
            &intr,
        );
        assert_eq!(got.blobs, whole);
        assert!(got.cut.is_empty());
    }
}
