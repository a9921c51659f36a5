//! Pixel windows of a frame: the part of the full image (OpenEXR's display window) a film
//! holds (its data window), as `--crop` names it or `--tile I/N` derives it.

/// A rectangle of pixels of a `width × height` frame: columns `x0..x1`, rows `y0..y1`
/// (half-open, so an empty window has `x0 == x1` or `y0 == y1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Window {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

/// Why a window or a tile cannot be had.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WindowError {
    /// The window is empty or leaves the frame.
    #[error("window {window} is not a non-empty window of the {width}×{height} frame")]
    Outside {
        window: Window,
        width: u32,
        height: u32,
    },
    /// `--tile I/N` with I ≥ N, N = 0, or more tiles than the frame has row pairs.
    #[error("tile {index}/{count}: {problem}")]
    Tile {
        index: u32,
        count: u32,
        problem: String,
    },
}

impl std::fmt::Display for Window {
    /// As `--crop` takes it: `x0,y0,x1,y1`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

impl Window {
    /// The whole `width × height` frame.
    pub fn full(width: u32, height: u32) -> Window {
        Window {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// Columns.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// Pixels.
    pub fn pixel_count(&self) -> u64 {
        u64::from(self.width()) * u64::from(self.height())
    }

    /// Whether the window is non-empty and lies inside a `width × height` frame.
    pub fn check_inside(&self, width: u32, height: u32) -> Result<(), WindowError> {
        if self.x0 < self.x1 && self.y0 < self.y1 && self.x1 <= width && self.y1 <= height {
            Ok(())
        } else {
            Err(WindowError::Outside {
                window: *self,
                width,
                height,
            })
        }
    }

    /// Whether `other` lies inside this window.
    pub fn contains(&self, other: &Window) -> bool {
        other.x0 >= self.x0 && other.y0 >= self.y0 && other.x1 <= self.x1 && other.y1 <= self.y1
    }

    /// The smallest window holding this one whose columns start and end on multiples of 4
    /// and rows on even numbers (or at the frame's edge): the renderer's 4×2-pixel camera
    /// packets of the full frame, so a crop traces exactly the packets — and so the bits —
    /// the full render traces for its pixels.
    pub fn on_packet_grid(&self, width: u32, height: u32) -> Window {
        let up = |v: u32, to: u32, edge: u32| v.div_ceil(to).saturating_mul(to).min(edge);
        Window {
            x0: self.x0 & !3,
            y0: self.y0 & !1,
            x1: up(self.x1, 4, width),
            y1: up(self.y1, 2, height),
        }
    }

    /// Tile `index` of `count` of a `width × height` frame: a band of whole rows, the bands
    /// equal to within two rows, each starting and ending on an even row (the frame's last
    /// ends at its bottom edge) so it is whole camera packets and traces only its own pixels.
    ///
    /// Rows rather than blocks: a scan-line EXR stores rows, so each part is a full-width run
    /// of the file's lines and the merge a concatenation; and a band needs no widening to the
    /// packet grid, so the parts' ray counts add up to the full render's. Bands do not even
    /// out cost (a band through the subject costs more than sky); more tiles than nodes let
    /// the scheduler's queue even it out.
    pub fn tile(width: u32, height: u32, index: u32, count: u32) -> Result<Window, WindowError> {
        let fail = |problem: String| WindowError::Tile {
            index,
            count,
            problem,
        };
        if count == 0 {
            return Err(fail("the tile count must be at least 1".into()));
        }
        if index >= count {
            return Err(fail(format!(
                "the tile index counts from 0 and must be below {count}"
            )));
        }
        let pairs = height.div_ceil(2);
        if count > pairs {
            return Err(fail(format!(
                "a {height}-row frame splits into at most {pairs} tiles (two rows each)"
            )));
        }
        // Row pair k of `pairs` starts row 2k; tile i holds pairs ⌊i·P/N⌋..⌊(i+1)·P/N⌋.
        let edge = |i: u32| {
            let pair = u64::from(i) * u64::from(pairs) / u64::from(count);
            (pair as u32 * 2).min(height)
        };
        Ok(Window {
            x0: 0,
            y0: edge(index),
            x1: width,
            y1: edge(index + 1),
        })
    }

    /// Parses `--crop`'s `x0,y0,x1,y1`.
    pub fn parse(text: &str) -> Result<Window, String> {
        let numbers: Vec<&str> = text.split(',').map(str::trim).collect();
        let [x0, y0, x1, y1] = numbers[..] else {
            return Err(format!(
                "'{text}': expected X0,Y0,X1,Y1 (four pixel coordinates; X1, Y1 exclusive)"
            ));
        };
        let number = |s: &str| {
            s.parse::<u32>()
                .map_err(|_| format!("'{text}': '{s}' is not a pixel coordinate"))
        };
        let w = Window {
            x0: number(x0)?,
            y0: number(y0)?,
            x1: number(x1)?,
            y1: number(y1)?,
        };
        if w.x0 >= w.x1 || w.y0 >= w.y1 {
            return Err(format!(
                "'{text}': the window is empty (X1 must exceed X0 and Y1 exceed Y0)"
            ));
        }
        Ok(w)
    }

    /// Parses `--tile`'s `I/N`.
    pub fn parse_tile(text: &str) -> Result<(u32, u32), String> {
        let bad = || format!("'{text}': expected I/N (tile I of N, I counting from 0)");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let i = i.trim().parse::<u32>().map_err(|_| bad())?;
        let n = n.trim().parse::<u32>().map_err(|_| bad())?;
        if n == 0 || i >= n {
            return Err(format!(
                "'{text}': the tile index counts from 0 and must be below the count (0/{n} … {}/{n})",
                n.saturating_sub(1)
            ));
        }
        Ok((i, n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_cover_every_row_once_on_even_rows() {
        for height in [1u32, 2, 3, 7, 64, 99, 720, 1081] {
            for count in 1..=height.div_ceil(2).min(13) {
                let mut next = 0;
                for i in 0..count {
                    let t = Window::tile(33, height, i, count).unwrap();
                    assert_eq!((t.x0, t.x1, t.y0), (0, 33, next), "{height} {i}/{count}");
                    assert!(t.y1 > t.y0, "empty tile {i}/{count} of {height}");
                    assert_eq!(t.y0 % 2, 0);
                    assert!(t.y1 % 2 == 0 || t.y1 == height);
                    assert!(t.height() <= (height.div_ceil(2) / count + 1) * 2);
                    next = t.y1;
                }
                assert_eq!(next, height, "{count} tiles of {height}");
            }
        }
    }

    #[test]
    fn bad_tiles_are_refused() {
        assert!(Window::tile(10, 10, 0, 0).is_err());
        assert!(Window::tile(10, 10, 3, 3).is_err());
        assert!(Window::tile(10, 10, 0, 6).is_err(), "5 row pairs, 6 tiles");
        assert!(Window::tile(10, 10, 4, 5).is_ok());
        assert_eq!(Window::parse_tile("2/4"), Ok((2, 4)));
        for bad in ["4/4", "1/0", "-1/4", "1", "a/b", "1/2/3"] {
            assert!(Window::parse_tile(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn crops_parse_and_widen_to_the_packet_grid() {
        let w = Window::parse("5, 3,10,8").unwrap();
        assert_eq!(
            w,
            Window {
                x0: 5,
                y0: 3,
                x1: 10,
                y1: 8
            }
        );
        assert_eq!(w.to_string(), "5,3,10,8");
        assert_eq!(
            w.on_packet_grid(11, 9),
            Window {
                x0: 4,
                y0: 2,
                x1: 11,
                y1: 8
            }
        );
        assert_eq!(w.on_packet_grid(100, 100).x1, 12);
        for bad in ["1,2,3", "1,1,1,5", "4,0,2,2", "a,0,1,1", "0,0,1,-1"] {
            assert!(Window::parse(bad).is_err(), "{bad}");
        }
        assert!(w.check_inside(10, 8).is_ok());
        assert!(w.check_inside(9, 8).is_err());
    }
}
