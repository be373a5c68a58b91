//! Metrics over the whole run that span robots: how close any two markers
//! came (closest approach, exact for motion that is linear between camera
//! frames), and whether and where the followers' paths crossed in the
//! plane. Both are updated with every robot's tip at each camera frame.

use std::collections::HashMap;

use nalgebra::Vector2;

/// The closest approach of two robots, robots by index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    pub robots: [usize; 2],
    /// Distance between the marker centres, m.
    pub distance: f64,
    /// When, s.
    pub t: f64,
}

/// Closest approaches over the run: per follower (to any other robot) and
/// of any pair of robots.
#[derive(Debug, Clone, Default)]
pub struct Separation {
    /// The tips at the previous frame, and its time.
    last: Option<(f64, Vec<Vector2<f64>>)>,
    per_follower: Vec<Option<Approach>>,
    overall: Option<Approach>,
}

/// The minimum over s ∈ [0, 1] of |r0 + s d|, and its s.
fn closest_on_segment(r0: Vector2<f64>, d: Vector2<f64>) -> (f64, f64) {
    let dd = d.norm_squared();
    let s = if dd > 0.0 {
        (-r0.dot(&d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((r0 + s * d).norm(), s)
}

impl Separation {
    /// Adds the frame at `t` with every robot's tip (followers first, the
    /// first `followers` of them). Between this frame and the last, every
    /// tip is taken to move on a straight line at constant speed, and the
    /// closest approach of each pair on those lines is found exactly.
    pub fn frame(&mut self, t: f64, tips: &[Vector2<f64>], followers: usize) {
        self.per_follower.resize(followers, None);
        let (t0, before) = match &self.last {
            Some((t0, before)) if before.len() == tips.len() => (*t0, before.as_slice()),
            _ => (t, tips),
        };
        for a in 0..tips.len() {
            for b in a + 1..tips.len() {
                let r0 = before[a] - before[b];
                let d = (tips[a] - tips[b]) - r0;
                let (distance, s) = closest_on_segment(r0, d);
                let approach = Approach {
                    robots: [a, b],
                    distance,
                    t: t0 + s * (t - t0),
                };
                let closer = |best: &Option<Approach>| best.is_none_or(|b| distance < b.distance);
                if closer(&self.overall) {
                    self.overall = Some(approach);
                }
                for (me, other) in [(a, b), (b, a)] {
                    if me < followers && closer(&self.per_follower[me]) {
                        self.per_follower[me] = Some(Approach {
                            robots: [me, other],
                            ..approach
                        });
                    }
                }
            }
        }
        self.last = Some((t, tips.to_vec()));
    }

    /// Follower `i`'s closest approach to any other robot (`robots[0]` is
    /// `i`).
    pub fn of_follower(&self, i: usize) -> Option<Approach> {
        self.per_follower.get(i).copied().flatten()
    }

    /// The closest any two robots came.
    pub fn overall(&self) -> Option<Approach> {
        self.overall
    }
}

/// Where two followers' paths first crossed in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// The followers, the later-drawn path first.
    pub followers: [usize; 2],
    /// Where the paths cross, m.
    pub at: Vector2<f64>,
    /// When each follower passed there, s.
    pub t: [f64; 2],
}

/// One piece of a follower's path.
#[derive(Debug, Clone, Copy)]
struct Segment {
    follower: usize,
    a: Vector2<f64>,
    b: Vector2<f64>,
    t: [f64; 2],
}

/// Grid cell side for finding nearby segments, m: a follower moves well
/// under this between two frames, so a segment covers a few cells.
const CELL: f64 = 0.02;
/// A segment over more cells than this along an axis (a scenario of
/// kilometre-long arms) is kept in a list every segment is checked
/// against, rather than in the grid.
const MAX_CELLS: i64 = 64;
/// A path gets a new vertex once the tip has moved this far from the last
/// one, m: a follower holding still adds nothing (which would make a long
/// run's paths grow without bound and every check slower), and the path
/// is still within this of the sampled one.
const MIN_STEP: f64 = 1e-4;

/// The followers' paths, sampled at the camera frames, and for each pair
/// of followers the first point where their paths cross (at any times:
/// the paths, not the robots, meet). A pair is not looked at again once
/// it has crossed: followers that track moving targets over the same
/// ground cross back and forth thousands of times in a long run, which
/// says nothing more than the first crossing does and would cost a check
/// against every one of those segments.
#[derive(Debug, Clone, Default)]
pub struct Crossings {
    /// Each follower's last path vertex and its time.
    last: Vec<Option<(f64, Vector2<f64>)>>,
    segments: Vec<Segment>,
    /// Per follower, its segments by grid cell.
    cells: Vec<HashMap<(i64, i64), Vec<usize>>>,
    /// Segments too long for the grid.
    long: Vec<usize>,
    found: Vec<Crossing>,
}

/// Twice the signed area of (a, b, c).
fn orient(a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>) -> f64 {
    (b - a).perp(&(c - a))
}

/// Where segments p and q cross properly (each one's ends strictly on
/// either side of the other), as the fraction along p.
fn proper_crossing(p: (&Vector2<f64>, &Vector2<f64>), q: (&Vector2<f64>, &Vector2<f64>)) -> Option<f64> {
    let (d1, d2) = (orient(q.0, q.1, p.0), orient(q.0, q.1, p.1));
    let (d3, d4) = (orient(p.0, p.1, q.0), orient(p.0, p.1, q.1));
    (d1 * d2 < 0.0 && d3 * d4 < 0.0).then(|| d1 / (d1 - d2))
}

/// The grid cells a segment's box covers, or `None` if it is too long.
fn cells_of(s: &Segment) -> Option<impl Iterator<Item = (i64, i64)> + use<>> {
    let cell = |v: f64| (v / CELL).floor() as i64;
    let (x0, x1) = (cell(s.a.x.min(s.b.x)), cell(s.a.x.max(s.b.x)));
    let (y0, y1) = (cell(s.a.y.min(s.b.y)), cell(s.a.y.max(s.b.y)));
    (x1.saturating_sub(x0) <= MAX_CELLS && y1.saturating_sub(y0) <= MAX_CELLS)
        .then(|| (x0..=x1).flat_map(move |x| (y0..=y1).map(move |y| (x, y))))
}

impl Crossings {
    /// Whether followers `a` and `b` have crossed paths already.
    fn crossed(&self, a: usize, b: usize) -> bool {
        self.found
            .iter()
            .any(|c| c.followers == [a, b] || c.followers == [b, a])
    }

    /// Adds the followers' tips at frame time `t`.
    pub fn frame(&mut self, t: f64, tips: &[Vector2<f64>]) {
        self.last.resize(tips.len(), None);
        self.cells.resize_with(tips.len(), HashMap::new);
        for (i, tip) in tips.iter().enumerate() {
            match self.last[i] {
                None => self.last[i] = Some((t, *tip)),
                Some((t0, a)) if (tip - a).norm() >= MIN_STEP => {
                    self.add(Segment {
                        follower: i,
                        a,
                        b: *tip,
                        t: [t0, t],
                    });
                    self.last[i] = Some((t, *tip));
                }
                Some(_) => {}
            }
        }
    }

    fn check(&mut self, s: &Segment, k: usize) {
        let other = self.segments[k];
        if self.crossed(s.follower, other.follower) {
            return;
        }
        if let Some(f) = proper_crossing((&s.a, &s.b), (&other.a, &other.b)) {
            let at = s.a + f * (s.b - s.a);
            let g = (at - other.a).norm() / (other.b - other.a).norm();
            self.found.push(Crossing {
                followers: [s.follower, other.follower],
                at,
                t: [
                    s.t[0] + f * (s.t[1] - s.t[0]),
                    other.t[0] + g * (other.t[1] - other.t[0]),
                ],
            });
        }
    }

    fn add(&mut self, s: Segment) {
        let open = |f: usize| f != s.follower && !self.crossed(s.follower, f);
        let mut candidates: Vec<usize> = self
            .long
            .iter()
            .copied()
            .filter(|&k| open(self.segments[k].follower))
            .collect();
        match cells_of(&s) {
            Some(cells) => {
                let cells: Vec<(i64, i64)> = cells.collect();
                for (f, grid) in self.cells.iter().enumerate() {
                    if !open(f) {
                        continue;
                    }
                    for cell in &cells {
                        candidates.extend(grid.get(cell).into_iter().flatten());
                    }
                }
            }
            // A long segment meets everything of the others.
            None => candidates.extend((0..self.segments.len()).filter(|&k| open(self.segments[k].follower))),
        }
        candidates.sort_unstable();
        candidates.dedup();
        for k in candidates {
            self.check(&s, k);
        }
        let index = self.segments.len();
        self.segments.push(s);
        match cells_of(&s) {
            Some(cells) => {
                for cell in cells {
                    self.cells[s.follower].entry(cell).or_default().push(index);
                }
            }
            None => self.long.push(index),
        }
    }

    /// The first crossing of each pair of followers whose paths crossed,
    /// in the order found.
    pub fn found(&self) -> &[Crossing] {
        &self.found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_approach_between_frames_is_found_exactly() {
        // Two robots passing each other 3 cm apart, halfway between frames.
        let mut sep = Separation::default();
        sep.frame(0.0, &[Vector2::new(-0.5, 0.0), Vector2::new(0.5, 0.03)], 2);
        sep.frame(1.0, &[Vector2::new(0.5, 0.0), Vector2::new(-0.5, 0.03)], 2);
        let a = sep.overall().unwrap();
        assert!((a.distance - 0.03).abs() < 1e-12 && (a.t - 0.5).abs() < 1e-12, "{a:?}");
        assert_eq!(sep.of_follower(1).unwrap().robots, [1, 0]);
        // A leader (robot 2, not a follower) is nobody's follower entry.
        let mut sep = Separation::default();
        sep.frame(
            0.0,
            &[Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0), Vector2::new(0.0, 0.1)],
            1,
        );
        assert_eq!(sep.of_follower(0).unwrap().robots, [0, 2]);
        assert!((sep.overall().unwrap().distance - 0.1).abs() < 1e-12);
    }

    #[test]
    fn crossing_paths_are_found_where_and_when_each_passed() {
        // Follower 0 goes along y = 0 from x = 0 to 1 over 1 s; follower 1
        // along x = 0.25 from y = −0.55 to 0.45 over the same second, in
        // ten frames: they cross at (0.25, 0), follower 0 at 0.25 s and
        // follower 1 at 0.55 s, both between frames.
        let mut c = Crossings::default();
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            c.frame(s, &[Vector2::new(s, 0.0), Vector2::new(0.25, s - 0.55)]);
        }
        assert_eq!(c.found().len(), 1, "{:?}", c.found());
        let x = c.found()[0];
        assert!((x.at - Vector2::new(0.25, 0.0)).norm() < 1e-12);
        let t_of = |f: usize| x.t[x.followers.iter().position(|&g| g == f).unwrap()];
        assert!(
            (t_of(0) - 0.25).abs() < 1e-12 && (t_of(1) - 0.55).abs() < 1e-12,
            "{x:?}"
        );
        // Parallel paths never cross, and a path never crosses itself.
        let mut c = Crossings::default();
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            c.frame(s, &[Vector2::new(s, 0.0), Vector2::new(s, 0.01)]);
        }
        assert!(c.found().is_empty());
    }
}
