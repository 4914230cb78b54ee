//! Turns the A* parent chain into a short waypoint list: the chain is reversed in place
//! (parent links become child links), then walked from the start keeping a waypoint
//! only where the line of sight from the previous waypoint breaks (string pulling).

use super::{GridPlanner, MAX_SEGMENT_CELLS, Path, step_cell};
use crate::perception::map::raycast::line_clear;
use crate::perception::map::{COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN};

/// Fills `path` from `start` to `end`; returns true if it had to stop early (full).
pub(super) fn simplify<const W: usize, const H: usize, const O: usize>(
    p: &mut GridPlanner<W, H, O>,
    start: (usize, usize),
    end: (usize, usize),
    path: &mut Path,
) -> bool {
    reverse_chain(p, end);
    let start_code = p.costmap.code(start.0, start.1).unwrap_or(COST_UNKNOWN);
    let escape = start_code == COST_INSCRIBED || start_code == COST_LETHAL;
    let world = |p: &GridPlanner<W, H, O>, c: (usize, usize)| p.costmap.cell_to_world(c.0, c.1);
    if path.push(world(p, start)).is_err() {
        return true;
    }
    let (mut anchor, mut prev) = (start, start);
    for _ in 0..W * H {
        let Some(next) = p
            .parent_dir(prev.0, prev.1)
            .and_then(|d| step_cell::<W, H>(prev.0, prev.1, d))
        else {
            break;
        };
        let span = (anchor.0.abs_diff(next.0)).max(anchor.1.abs_diff(next.1));
        let visible = span <= MAX_SEGMENT_CELLS as usize
            && line_clear(
                (anchor.0 as i32, anchor.1 as i32),
                (next.0 as i32, next.1 as i32),
                W as i32,
                H as i32,
                |x, y| p.costmap.code(x, y).is_some_and(|c| p.passable(c, escape)),
            );
        if !visible {
            if path.push(world(p, prev)).is_err() {
                return true;
            }
            anchor = prev;
        }
        prev = next;
    }
    if end != start && path.push(world(p, end)).is_err() {
        return true;
    }
    false
}

/// Rewrites the parent links along the chain ending at `end` into child links.
fn reverse_chain<const W: usize, const H: usize, const O: usize>(
    p: &mut GridPlanner<W, H, O>,
    end: (usize, usize),
) {
    let mut cur = end;
    let mut child: Option<u8> = None;
    for _ in 0..W * H {
        let parent = p.parent_dir(cur.0, cur.1);
        p.set_link(cur.0, cur.1, child);
        let Some(d) = parent else {
            return;
        };
        let Some(next) = step_cell::<W, H>(cur.0, cur.1, d) else {
            return;
        };
        child = Some((d + 4) % 8);
        cur = next;
    }
}
