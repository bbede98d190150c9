//! Procedural textures drawn on the CPU: "product box art" labels from a seed, and the floor.
//!
//! Images are sRGB-encoded RGBA8 (row 0 at the top) and uploaded as `Rgba8UnormSrgb`, so the
//! shader samples linear colour. Everything is drawn from a ChaCha8 stream seeded by the
//! pattern seed: the same seed gives the same bytes everywhere.

use image::{Rgba, RgbaImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Side of a label texture (px).
pub(super) const LABEL_SIDE_PX: u32 = 1024;
/// Side of the floor texture, one floor tile (px).
const FLOOR_SIDE_PX: u32 = 256;
/// Side of one floor tile (m).
pub(super) const FLOOR_TILE_M: f64 = 0.6;

/// The printed label of a graspable object with `Texture::Pattern { seed }`: a square
/// 1024 px image of gradients, stripes, rectangles, ellipses, a logo and lines of
/// high-contrast glyph blocks that imitate text, rich in corners for SIFT. Boxes show one 3 x 2
/// cell of it on each face; cylinders wrap it around.
pub fn label_texture(seed: u64) -> RgbaImage {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = LABEL_SIDE_PX;
    let palette: Vec<[f64; 3]> = (0..6).map(|_| random_colour(&mut rng)).collect();
    let pick = |rng: &mut ChaCha8Rng| palette[rng.random_range(0..palette.len())];
    // Background: a bilinear blend of four palette colours.
    let corners = [
        pick(&mut rng),
        pick(&mut rng),
        pick(&mut rng),
        pick(&mut rng),
    ];
    // The top and bottom edges' colours depend only on the column: computed once per column.
    let edges: Vec<[[f64; 3]; 2]> = (0..n)
        .map(|x| {
            let s = f64::from(x) / f64::from(n);
            let edge =
                |a: [f64; 3], b: [f64; 3]| std::array::from_fn(|i| a[i] * (1.0 - s) + b[i] * s);
            [edge(corners[0], corners[1]), edge(corners[2], corners[3])]
        })
        .collect();
    let mut img = RgbaImage::new(n, n);
    for (y, row) in img.chunks_exact_mut(4 * n as usize).enumerate() {
        let t = y as f64 / f64::from(n);
        for (px, [top, bottom]) in row.chunks_exact_mut(4).zip(&edges) {
            let c: [f64; 3] = std::array::from_fn(|i| top[i] * (1.0 - t) + bottom[i] * t);
            px.copy_from_slice(&rgba(c).0);
        }
    }
    let size = f64::from(n);
    // Stripes: bands across the whole label at a random slope.
    for _ in 0..rng.random_range(3..7) {
        let colour = pick(&mut rng);
        let (a, b) = (rng.random_range(-0.6..0.6), rng.random_range(0.0..size));
        let width = rng.random_range(6.0..40.0);
        let inside = |x: f64, y: f64| (y - a * x - b).abs() < width * 0.5;
        for row in 0..n {
            // The columns the band can cover in this row, 2 px wider than the exact bound so that
            // rounding cannot drop a pixel; `inside` decides each pixel.
            let y = f64::from(row) + 0.5;
            let (lo, hi) = if a.abs() < 1e-6 {
                (0.0, size)
            } else {
                let (p, q) = ((y - b - 0.5 * width) / a, (y - b + 0.5 * width) / a);
                (p.min(q) - 2.0, p.max(q) + 2.0)
            };
            let rect = [
                lo.max(0.0),
                f64::from(row),
                hi.min(size),
                f64::from(row + 1),
            ];
            fill(&mut img, rect, colour, inside);
        }
    }
    // Rectangles and ellipses of many sizes: a few large ones, then many small ones so that
    // every part of the label (a box face shows one sixth of it) is rich in corners.
    for k in 0..360 {
        let colour = pick(&mut rng);
        let max = if k < 60 { 220.0 } else { 48.0 };
        let (w, h) = (rng.random_range(6.0..max), rng.random_range(6.0..max));
        let (x0, y0) = (rng.random_range(-w..size), rng.random_range(-h..size));
        if rng.random_bool(0.5) {
            fill(&mut img, [x0, y0, x0 + w, y0 + h], colour, |_, _| true);
        } else {
            let (cx, cy, rx, ry) = (x0 + 0.5 * w, y0 + 0.5 * h, 0.5 * w, 0.5 * h);
            fill(&mut img, [x0, y0, x0 + w, y0 + h], colour, |x, y| {
                ((x - cx) / rx).powi(2) + ((y - cy) / ry).powi(2) <= 1.0
            });
        }
    }
    let (ring, tri) = (pick(&mut rng), pick(&mut rng));
    logo(&mut img, &mut rng, ring, tri);
    // Text: lines of glyphs (random 5 x 7 bit patterns) on contrasting strips.
    for _ in 0..60 {
        let cell = f64::from(rng.random_range(3u32..8));
        let glyphs = rng.random_range(6..30);
        let (x0, y0) = (
            rng.random_range(0.0..size * 0.7),
            rng.random_range(0.0..size - 10.0 * cell),
        );
        let dark = rng.random_bool(0.5);
        let (ink, paper) = if dark {
            ([0.02, 0.02, 0.02], [0.95, 0.95, 0.92])
        } else {
            ([0.97, 0.97, 0.97], [0.05, 0.05, 0.1])
        };
        let line_w = glyphs as f64 * 6.0 * cell + cell;
        fill(
            &mut img,
            [x0, y0, x0 + line_w, y0 + 9.0 * cell],
            paper,
            |_, _| true,
        );
        for g in 0..glyphs {
            if rng.random_bool(0.15) {
                continue; // a space between words
            }
            let bits: u64 = rng.random();
            let gx = x0 + cell + g as f64 * 6.0 * cell;
            for k in 0..35 {
                if bits >> k & 1 == 1 {
                    let (bx, by) = (
                        gx + (k % 5) as f64 * cell,
                        y0 + cell + (k / 5) as f64 * cell,
                    );
                    fill(&mut img, [bx, by, bx + cell, by + cell], ink, |_, _| true);
                }
            }
        }
    }
    img
}

/// One floor tile: a neutral stone colour with faint mottling and a darker grout line.
pub(super) fn floor_texture() -> RgbaImage {
    let mut rng = ChaCha8Rng::seed_from_u64(0x000f_1002);
    let n = FLOOR_SIDE_PX;
    let mut img = RgbaImage::from_pixel(n, n, rgba([0.55, 0.53, 0.5]));
    for _ in 0..120 {
        let shade = rng.random_range(0.47..0.6);
        let (cx, cy, r) = (
            rng.random_range(0.0..f64::from(n)),
            rng.random_range(0.0..f64::from(n)),
            rng.random_range(4.0..30.0),
        );
        let colour = [shade, shade * 0.97, shade * 0.92];
        fill(
            &mut img,
            [cx - r, cy - r, cx + r, cy + r],
            colour,
            |x, y| (x - cx).powi(2) + (y - cy).powi(2) <= r * r,
        );
    }
    let grout = [0.3, 0.29, 0.28];
    let g = 3.0;
    let side = f64::from(n);
    fill(&mut img, [0.0, 0.0, side, g], grout, |_, _| true);
    fill(&mut img, [0.0, 0.0, g, side], grout, |_, _| true);
    img
}

/// A 1 x 1 white image, for surfaces coloured only by their material.
pub(super) fn white() -> RgbaImage {
    RgbaImage::from_pixel(1, 1, Rgba([255, 255, 255, 255]))
}

/// The image and its mipmaps, each half the size of the one before (2 x 2 box filter), down
/// to 1 x 1.
pub(super) fn mip_chain(base: RgbaImage) -> Vec<RgbaImage> {
    let mut levels = vec![base];
    loop {
        let prev = &levels[levels.len() - 1];
        let (w, h) = prev.dimensions();
        if w == 1 && h == 1 {
            return levels;
        }
        let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
        let src = prev.as_raw();
        let at = |x: u32, y: u32| 4 * (y as usize * w as usize + x as usize);
        let mut next = RgbaImage::new(nw, nh);
        for (k, px) in next.chunks_exact_mut(4).enumerate() {
            let (x, y) = (k as u32 % nw, k as u32 / nw);
            let (x0, x1) = ((2 * x).min(w - 1), (2 * x + 1).min(w - 1));
            let (y0, y1) = ((2 * y).min(h - 1), (2 * y + 1).min(h - 1));
            let corners = [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)];
            for (i, out) in px.iter_mut().enumerate() {
                let sum: u32 = corners.iter().map(|&c| u32::from(src[c + i])).sum();
                *out = ((sum + 2) / 4) as u8;
            }
        }
        levels.push(next);
    }
}

/// A saturated colour with a random hue and brightness (sRGB 0..1).
fn random_colour(rng: &mut ChaCha8Rng) -> [f64; 3] {
    let hue = rng.random_range(0.0..6.0);
    let (sat, val) = (rng.random_range(0.5..1.0), rng.random_range(0.35..1.0));
    let x = 1.0 - ((hue % 2.0) - 1.0f64).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c| val * (1.0 - sat + sat * c))
}

/// A logo: a ring around a triangle, somewhere in the label's upper half.
fn logo(img: &mut RgbaImage, rng: &mut ChaCha8Rng, ring: [f64; 3], tri: [f64; 3]) {
    let size = f64::from(img.width());
    let r = rng.random_range(0.08..0.16) * size;
    let (cx, cy) = (
        rng.random_range(r..size - r),
        rng.random_range(r..0.5 * size),
    );
    fill(img, [cx - r, cy - r, cx + r, cy + r], ring, |x, y| {
        let d2 = (x - cx).powi(2) + (y - cy).powi(2);
        d2 <= r * r && d2 >= (0.8 * r).powi(2)
    });
    let spin = rng.random_range(0.0..std::f64::consts::TAU);
    let p: Vec<(f64, f64)> = (0..3)
        .map(|k| {
            let a = spin + std::f64::consts::TAU * f64::from(k) / 3.0;
            (cx + 0.7 * r * a.cos(), cy + 0.7 * r * a.sin())
        })
        .collect();
    let edge = |a: (f64, f64), b: (f64, f64), x: f64, y: f64| {
        (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0)
    };
    fill(img, [cx - r, cy - r, cx + r, cy + r], tri, |x, y| {
        let e = [
            edge(p[0], p[1], x, y),
            edge(p[1], p[2], x, y),
            edge(p[2], p[0], x, y),
        ];
        e.iter().all(|v| *v >= 0.0) || e.iter().all(|v| *v <= 0.0)
    });
}

/// Paints `colour` on every pixel whose centre lies in `rect` ([x0, y0, x1, y1], px) and
/// satisfies `inside(x, y)` (pixel-centre coordinates).
fn fill(img: &mut RgbaImage, rect: [f64; 4], colour: [f64; 3], inside: impl Fn(f64, f64) -> bool) {
    let (w, h) = (f64::from(img.width()), f64::from(img.height()));
    let x0 = rect[0].max(0.0).floor() as u32;
    let y0 = rect[1].max(0.0).floor() as u32;
    let x1 = rect[2].min(w).ceil().max(0.0) as u32;
    let y1 = rect[3].min(h).ceil().max(0.0) as u32;
    let px = rgba(colour).0;
    let stride = 4 * img.width() as usize;
    let buf: &mut [u8] = img;
    for y in y0..y1 {
        let fy = f64::from(y) + 0.5;
        if fy < rect[1] || fy >= rect[3] {
            continue;
        }
        let row = &mut buf[y as usize * stride..][..stride];
        for x in x0..x1 {
            let fx = f64::from(x) + 0.5;
            if fx >= rect[0] && fx < rect[2] && inside(fx, fy) {
                row[4 * x as usize..][..4].copy_from_slice(&px);
            }
        }
    }
}

/// An opaque pixel from sRGB components in 0..1.
fn rgba(c: [f64; 3]) -> Rgba<u8> {
    let [r, g, b] = c.map(|v| round_to_u8(v.clamp(0.0, 1.0) * 255.0));
    Rgba([r, g, b, 255])
}

/// `x.round() as u8` for `x` in 0..=255, without a call into libm: adding the largest double
/// below 0.5 and truncating rounds halves away from zero exactly as `round` does (the same
/// sequence LLVM emits for `round` where the CPU has no instruction for it).
fn round_to_u8(x: f64) -> u8 {
    (x + 0.499_999_999_999_999_94) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_to_u8_matches_round_at_and_beside_every_half() {
        for k in 0..255u32 {
            let half = f64::from(k) + 0.5;
            for x in [
                f64::from(k),
                half.next_down(),
                half,
                half.next_up(),
                f64::from(k + 1),
            ] {
                assert_eq!(round_to_u8(x), x.round() as u8, "x = {x:e}");
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..100_000 {
            let x = rng.random_range(0.0..=255.0);
            assert_eq!(round_to_u8(x), x.round() as u8, "x = {x:e}");
        }
    }

    #[test]
    fn each_mip_level_is_the_rounded_2x2_mean_of_the_level_above() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // 5 x 3: odd sides repeat their last row or column.
        let base = RgbaImage::from_fn(5, 3, |_, _| Rgba(rng.random()));
        let levels = mip_chain(base);
        let sizes: Vec<_> = levels.iter().map(RgbaImage::dimensions).collect();
        assert_eq!(sizes, [(5, 3), (2, 1), (1, 1)]);
        for pair in levels.windows(2) {
            let (prev, next) = (&pair[0], &pair[1]);
            let (w, h) = prev.dimensions();
            for (x, y, p) in next.enumerate_pixels() {
                for c in 0..4 {
                    let mut sum = 0u32;
                    for (sx, sy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (px, py) = ((2 * x + sx).min(w - 1), (2 * y + sy).min(h - 1));
                        sum += u32::from(prev.get_pixel(px, py)[c]);
                    }
                    assert_eq!(
                        u32::from(p[c]),
                        (sum + 2) / 4,
                        "level pixel ({x}, {y}) channel {c}"
                    );
                }
            }
        }
    }
}
