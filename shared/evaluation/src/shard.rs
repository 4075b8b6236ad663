//! `--shard I/N`: which of N disjoint parts of a run this process does, the one convention of
//! `eval` and `datagen` (and of Slurm's `--array=1-N`), so a job array passes its task id as is.

use serde::{Deserialize, Serialize};

/// Which of `count` disjoint parts of a list of work a run does (`index` from 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole list: a run without `--shard`, or a merged one.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether item `i` (0-based, in the whole run's order) is this part's: every `count`-th
    /// item from the `index`-th, so each part gets its share of every kind of item.
    pub fn owns(self, i: usize) -> bool {
        i % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// `--shard I/N`: whole numbers with 1 <= I <= N.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = |why: String| format!("{why}; expected I/N with 1 <= I <= N, e.g. 1/4");
    let (i, n) = s.split_once('/').ok_or_else(|| bad("no '/'".into()))?;
    let index: usize = i.trim().parse().map_err(|_| bad(format!("I = {i:?} is not a whole number")))?;
    let count: usize = n.trim().parse().map_err(|_| bad(format!("N = {n:?} is not a whole number")))?;
    if count == 0 {
        return Err(bad("N is 0".into()));
    }
    if index == 0 {
        return Err(bad("I is 0 (shards are numbered from 1)".into()));
    }
    if index > count {
        return Err(bad(format!("I = {index} is over N = {count}")));
    }
    Ok(Shard { index, count })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_values_are_one_based_and_checked() {
        assert_eq!(parse_shard("1/1"), Ok(Shard::WHOLE));
        assert_eq!(parse_shard(" 3 / 4 "), Ok(Shard { index: 3, count: 4 }));
        for bad in ["0/2", "3/2", "x", "1/0", "a/2", "1/b", "", "-1/2"] {
            let e = parse_shard(bad).expect_err(bad);
            assert!(e.contains("1 <= I <= N"), "{bad}: {e}");
        }
        assert_eq!(Shard { index: 2, count: 5 }.to_string(), "2/5");
    }

    #[test]
    fn the_parts_are_disjoint_and_cover_the_list() {
        for n in 1..=5 {
            for i in 0..23 {
                let owners = (1..=n).filter(|&k| Shard { index: k, count: n }.owns(i)).count();
                assert_eq!(owners, 1, "item {i} of {n} parts");
            }
        }
    }
}
