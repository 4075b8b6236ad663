//! Where a call's time went, part by part: the perception stage's breakdown, which its
//! benchmark reports so that a regression names its part.

use std::time::Instant;

/// Milliseconds spent in each named part since the last [`Laps::clear`], in the order the
/// parts first ran; a part run twice adds up.
#[derive(Clone, Debug, Default)]
pub struct Laps {
    parts: Vec<(&'static str, f64)>,
}

impl Laps {
    pub fn clear(&mut self) {
        self.parts.clear();
    }

    /// Runs `f`, adding its time to `part`.
    pub fn time<T>(&mut self, part: &'static str, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = f();
        let ms = start.elapsed().as_secs_f64() * 1e3;
        match self.parts.iter_mut().find(|(p, _)| *p == part) {
            Some((_, total)) => *total += ms,
            None => self.parts.push((part, ms)),
        }
        out
    }

    pub fn parts(&self) -> &[(&'static str, f64)] {
        &self.parts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_run_twice_adds_up_in_first_run_order() {
        let mut laps = Laps::default();
        let spin = || std::thread::sleep(std::time::Duration::from_millis(2));
        laps.time("b", spin);
        laps.time("a", spin);
        let two = laps.time("b", || {
            spin();
            2
        });
        assert_eq!(two, 2);
        let names: Vec<_> = laps.parts().iter().map(|(p, _)| *p).collect();
        assert_eq!(names, ["b", "a"]);
        assert!(laps.parts()[0].1 >= 4.0 && laps.parts()[1].1 >= 2.0, "{:?}", laps.parts());
        laps.clear();
        assert!(laps.parts().is_empty());
    }
}
