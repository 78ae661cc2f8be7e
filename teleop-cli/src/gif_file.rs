//! RGB frames written as an animated GIF that loops: one fixed global palette, delays in
//! whole centiseconds that add up to the intended playback time, and per frame only the
//! rectangle that changed (the axes and labels are drawn once).

use std::collections::HashMap;
use std::io::Write;

/// Blends of each base colour with white, per base colour (antialiased edges and text).
const BLENDS: u8 = 8;
/// Grey levels added for antialiased text and grid lines.
const GREYS: u8 = 24;

/// A palette of at most 256 colours and the nearest-colour map onto it (cached: a frame has
/// few distinct colours, most of it white).
#[derive(Debug, Clone)]
pub struct Palette {
    colours: Vec<[u8; 3]>,
    cache: HashMap<[u8; 3], u8>,
}

impl Palette {
    /// The base colours exactly, each blended with white in [`BLENDS`] steps, and greys.
    pub fn new(base: &[[u8; 3]]) -> Self {
        let mut colours: Vec<[u8; 3]> = Vec::new();
        let mut add = |c: [u8; 3]| {
            if !colours.contains(&c) && colours.len() < 256 {
                colours.push(c);
            }
        };
        base.iter().for_each(|c| add(*c));
        for c in base {
            for k in 1..BLENDS {
                let w = f64::from(k) / f64::from(BLENDS);
                add(c.map(|v| (f64::from(v) + w * (255.0 - f64::from(v))).round() as u8));
            }
        }
        for k in 0..=GREYS {
            let g = (255.0 * f64::from(k) / f64::from(GREYS)).round() as u8;
            add([g, g, g]);
        }
        Self {
            colours,
            cache: HashMap::new(),
        }
    }

    /// Number of colours.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.colours.len()
    }

    /// The colour at `index`.
    #[cfg(test)]
    fn colour(&self, index: u8) -> [u8; 3] {
        self.colours[usize::from(index)]
    }

    /// The index of the colour nearest to `rgb` (squared RGB distance; exact for palette
    /// colours).
    pub fn index(&mut self, rgb: [u8; 3]) -> u8 {
        if let Some(i) = self.cache.get(&rgb) {
            return *i;
        }
        let d = |c: &[u8; 3]| -> i32 {
            (0..3)
                .map(|k| (i32::from(c[k]) - i32::from(rgb[k])).pow(2))
                .sum()
        };
        let (i, _) = self
            .colours
            .iter()
            .enumerate()
            .min_by_key(|(_, c)| d(c))
            .expect("a palette has colours");
        let i = u8::try_from(i).expect("at most 256 colours");
        self.cache.insert(rgb, i);
        i
    }

    /// The palette as the GIF's flat `r, g, b, …` table.
    fn flat(&self) -> Vec<u8> {
        self.colours.iter().flatten().copied().collect()
    }
}

/// The delays (cs) of `n` frames at `fps`: frame `k` lasts `round(100 (k+1)/fps) −
/// round(100 k/fps)`, so every delay is within one centisecond of `100/fps` and the first `k`
/// frames always last `100 k/fps` cs to within half a centisecond.
pub fn frame_delays(n: usize, fps: f64) -> Vec<u16> {
    let at = |k: usize| (100.0 * k as f64 / fps).round() as i64;
    (0..n)
        .map(|k| u16::try_from(at(k + 1) - at(k)).unwrap_or(u16::MAX))
        .collect()
}

/// An animated GIF being written frame by frame.
pub struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    palette: Palette,
    width: u16,
    height: u16,
    delays: Vec<u16>,
    written: usize,
    previous: Vec<u8>,
    current: Vec<u8>,
}

impl<W: Write> GifWriter<W> {
    /// Starts a looping GIF of `frames` frames of `width × height` at `fps`, with the palette
    /// built from `base` colours.
    pub fn new(
        out: W,
        (width, height): (u32, u32),
        fps: f64,
        frames: usize,
        base: &[[u8; 3]],
    ) -> std::io::Result<Self> {
        let size = |v: u32| {
            u16::try_from(v).map_err(|_| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("GIF side {v} px exceeds 65535"),
                )
            })
        };
        let (w, h) = (size(width)?, size(height)?);
        let palette = Palette::new(base);
        let mut encoder = gif::Encoder::new(out, w, h, &palette.flat()).map_err(io)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(io)?;
        Ok(Self {
            encoder,
            palette,
            width: w,
            height: h,
            delays: frame_delays(frames, fps),
            written: 0,
            previous: Vec::new(),
            current: vec![0; usize::from(w) * usize::from(h)],
        })
    }

    /// Appends the next frame (row-major RGB, `width × height × 3` bytes).
    pub fn push(&mut self, rgb: &[u8]) -> std::io::Result<()> {
        let (w, h) = (usize::from(self.width), usize::from(self.height));
        let Some(&delay) = self.delays.get(self.written) else {
            return Err(std::io::Error::other(format!(
                "more than the {} frames announced",
                self.delays.len()
            )));
        };
        if rgb.len() != w * h * 3 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("frame of {} bytes, need {}", rgb.len(), w * h * 3),
            ));
        }
        for (dst, px) in self.current.iter_mut().zip(rgb.chunks_exact(3)) {
            *dst = self.palette.index([px[0], px[1], px[2]]);
        }
        // The rectangle that differs from the previous frame (all of the first one).
        let (x0, y0, x1, y1) = if self.previous.is_empty() {
            (0, 0, w, h)
        } else {
            changed_rect(&self.previous, &self.current, w, h).unwrap_or((0, 0, 1, 1))
        };
        let mut buffer = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            buffer.extend_from_slice(&self.current[y * w + x0..y * w + x1]);
        }
        let frame = gif::Frame {
            left: x0 as u16,
            top: y0 as u16,
            width: (x1 - x0) as u16,
            height: (y1 - y0) as u16,
            delay,
            dispose: gif::DisposalMethod::Keep,
            buffer: std::borrow::Cow::Owned(buffer),
            ..gif::Frame::default()
        };
        self.encoder.write_frame(&frame).map_err(io)?;
        std::mem::swap(&mut self.previous, &mut self.current);
        if self.current.is_empty() {
            self.current = vec![0; w * h];
        }
        self.written += 1;
        Ok(())
    }

    /// Ends the file, checking that every announced frame was written.
    pub fn finish(self) -> std::io::Result<W> {
        if self.written != self.delays.len() {
            return Err(std::io::Error::other(format!(
                "{} of {} frames written",
                self.written,
                self.delays.len()
            )));
        }
        self.encoder.into_inner().map_err(io)
    }
}

/// The smallest `[x0, x1) × [y0, y1)` holding every index that differs, if any.
fn changed_rect(a: &[u8], b: &[u8], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let row_differs = |y: usize| a[y * w..(y + 1) * w] != b[y * w..(y + 1) * w];
    let y0 = (0..h).find(|&y| row_differs(y))?;
    let y1 = (y0..h).rev().find(|&y| row_differs(y)).expect("y0 differs") + 1;
    let col_differs = |x: usize| (y0..y1).any(|y| a[y * w + x] != b[y * w + x]);
    let x0 = (0..w).find(|&x| col_differs(x)).expect("a row differs");
    let x1 = (x0..w).rev().find(|&x| col_differs(x)).expect("x0 differs") + 1;
    Some((x0, y0, x1, y1))
}

fn io(e: gif::EncodingError) -> std::io::Error {
    match e {
        gif::EncodingError::Io(e) => e,
        other => std::io::Error::other(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_add_up_to_the_playback_time() {
        // 30 fps is 3.33 cs per frame: 3, 3, 4, … summing to 100 cs per 30 frames.
        let d = frame_delays(90, 30.0);
        assert_eq!(d.iter().map(|&v| u32::from(v)).sum::<u32>(), 300);
        assert!(d.iter().all(|&v| v == 3 || v == 4), "{d:?}");
        assert!(frame_delays(10, 25.0).iter().all(|&v| v == 4));
    }

    #[test]
    fn palette_colours_map_to_themselves_and_others_to_the_nearest() {
        let mut p = Palette::new(&[[255, 255, 255], [0, 0, 0], [230, 0, 126]]);
        assert!(p.len() <= 256);
        let i = p.index([230, 0, 126]);
        assert_eq!(p.colour(i), [230, 0, 126]);
        // A near-magenta maps to the magenta, not to a grey.
        let j = p.index([228, 3, 124]);
        assert_eq!(p.colour(j), [230, 0, 126]);
        // Mid grey is in the grey ramp to within half a step (255/24/2 ≈ 5.3).
        let gi = p.index([128, 128, 128]);
        let g = p.colour(gi);
        assert!((i32::from(g[0]) - 128).abs() <= 6, "{g:?}");
    }

    #[test]
    fn decoded_frames_composited_give_back_every_frame() {
        // Frames of a moving square; the decoder's view of frame k (every sub-frame pasted
        // onto the canvas in turn, disposal "keep") must equal frame k exactly, since every
        // colour drawn is in the palette.
        let (w, h) = (40usize, 30usize);
        let base = [[255, 255, 255], [0, 90, 181], [230, 0, 126]];
        let frame = |k: usize| {
            let mut rgb = vec![255u8; w * h * 3];
            for y in 5..12 {
                for x in (3 + 2 * k)..(10 + 2 * k) {
                    rgb[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&base[1 + k % 2]);
                }
            }
            rgb
        };
        let n = 6;
        let mut out = GifWriter::new(Vec::new(), (w as u32, h as u32), 20.0, n, &base).unwrap();
        for k in 0..n {
            out.push(&frame(k)).unwrap();
        }
        let bytes = out.finish().unwrap();
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut d = options.read_info(bytes.as_slice()).unwrap();
        let mut canvas = vec![0u8; w * h * 3];
        let mut k = 0;
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!(f.delay, 5);
            let (l, t, fw) = (f.left as usize, f.top as usize, f.width as usize);
            for (i, px) in f.buffer.chunks_exact(4).enumerate() {
                let (x, y) = (l + i % fw, t + i / fw);
                canvas[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&px[..3]);
            }
            assert!(canvas == frame(k), "frame {k} differs after decoding");
            k += 1;
        }
        assert_eq!(k, n);
    }

    #[test]
    fn the_changed_rectangle_is_tight() {
        let (w, h) = (6, 5);
        let a = vec![0u8; w * h];
        let mut b = a.clone();
        b[w + 2] = 1; // (2, 1)
        b[3 * w + 4] = 1; // (4, 3)
        assert_eq!(changed_rect(&a, &b, w, h), Some((2, 1, 5, 4)));
        assert_eq!(changed_rect(&a, &a, w, h), None);
    }
}
