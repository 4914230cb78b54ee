//! Integer line walks over a grid: the LIDAR ray cast (Bresenham) and the planner's
//! line-of-sight test (every cell a segment touches). Both are bounded by the segment
//! length and stop as soon as the walk leaves the `w × h` grid.

/// Visits the cells of the Bresenham line from `a` (inside the grid) to `b` (anywhere),
/// calling `visit(cx, cy, is_last)`; stops at the grid edge. `is_last` is true only for `b`.
pub(crate) fn bresenham(
    a: (i32, i32),
    b: (i32, i32),
    w: i32,
    h: i32,
    mut visit: impl FnMut(i32, i32, bool),
) {
    let dx = (i64::from(b.0) - i64::from(a.0)).abs();
    let dy = -(i64::from(b.1) - i64::from(a.1)).abs();
    let sx: i64 = if b.0 >= a.0 { 1 } else { -1 };
    let sy: i64 = if b.1 >= a.1 { 1 } else { -1 };
    let (mut x, mut y) = (i64::from(a.0), i64::from(a.1));
    let mut err = dx + dy;
    let steps = dx.max(-dy);
    for _ in 0..=steps {
        if x < 0 || y < 0 || x >= i64::from(w) || y >= i64::from(h) {
            return;
        }
        let last = x == i64::from(b.0) && y == i64::from(b.1);
        visit(x as i32, y as i32, last);
        if last {
            return;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// True when `pred` holds for every cell the segment between the centres of cells `a`
/// and `b` touches (a supercover walk: a diagonal step through a corner visits both
/// side cells, so a line of sight never squeezes between two diagonal obstacles).
/// Cells outside the grid fail.
pub(crate) fn line_clear(
    a: (i32, i32),
    b: (i32, i32),
    w: i32,
    h: i32,
    mut pred: impl FnMut(usize, usize) -> bool,
) -> bool {
    let mut ok = |x: i64, y: i64| -> bool {
        x >= 0 && y >= 0 && x < i64::from(w) && y < i64::from(h) && pred(x as usize, y as usize)
    };
    let dx = i64::from(b.0) - i64::from(a.0);
    let dy = i64::from(b.1) - i64::from(a.1);
    let (nx, ny) = (dx.abs(), dy.abs());
    let sx = dx.signum();
    let sy = dy.signum();
    let (mut x, mut y) = (i64::from(a.0), i64::from(a.1));
    if !ok(x, y) {
        return false;
    }
    let (mut ix, mut iy) = (0i64, 0i64);
    for _ in 0..(nx + ny + 1) {
        if ix >= nx && iy >= ny {
            break;
        }
        // Compare (ix + 0.5) / nx with (iy + 0.5) / ny without division.
        let lhs = (1 + 2 * ix) * ny;
        let rhs = (1 + 2 * iy) * nx;
        if lhs == rhs {
            // Through a corner: both side cells must be clear.
            if !ok(x + sx, y) || !ok(x, y + sy) {
                return false;
            }
            x += sx;
            y += sy;
            ix += 1;
            iy += 1;
        } else if lhs < rhs {
            x += sx;
            ix += 1;
        } else {
            y += sy;
            iy += 1;
        }
        if !ok(x, y) {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bresenham_stops_at_edge_and_marks_last() {
        let mut cells = [[0u8; 10]; 10];
        bresenham((2, 2), (20, 2), 10, 10, |x, y, last| {
            cells[y as usize][x as usize] = if last { 2 } else { 1 };
        });
        assert_eq!(cells[2][2..10], [1; 8]);
        let mut n = 0;
        bresenham((2, 2), (5, 5), 10, 10, |x, y, last| {
            n += 1;
            assert_eq!(last, x == 5 && y == 5);
        });
        assert_eq!(n, 4);
    }

    #[test]
    fn line_clear_blocks_diagonal_squeeze() {
        // Obstacles at (1,0) and (0,1): the diagonal (0,0)→(1,1) passes their shared corner.
        let blocked = |x: usize, y: usize| !((x == 1 && y == 0) || (x == 0 && y == 1));
        assert!(!line_clear((0, 0), (1, 1), 5, 5, blocked));
        assert!(line_clear((0, 0), (4, 0), 5, 5, |_, y| y == 0));
        assert!(!line_clear((0, 0), (5, 0), 5, 5, |_, _| true));
    }
}
