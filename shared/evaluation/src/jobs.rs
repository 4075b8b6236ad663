//! The run's work: one job per (planner, setting, episode seed), split into shards.

use std::collections::{HashMap, HashSet};

use crate::settings::Setting;
use crate::shard::Shard;

/// One episode to run: the planner, the setting and the episode seed.
pub type Job = (String, Setting, u64);

/// A job's key in `episodes.jsonl`: `planner/scene seed/task index/episode seed`.
pub fn key(planner: &str, s: Setting, k: u64) -> String {
    format!("{planner}/{}/{}/{k}", s.seed, s.task)
}

pub fn job_key((p, s, k): &Job) -> String {
    key(p, *s, *k)
}

/// Every (planner, setting, episode seed), planner by planner: the whole run's job list.
pub fn all_jobs(planners: &[String], settings: &[Setting], seeds: u64) -> Vec<Job> {
    let mut jobs = Vec::new();
    for p in planners {
        for &s in settings {
            for k in 0..seeds {
                jobs.push((p.clone(), s, k));
            }
        }
    }
    jobs
}

/// The jobs of `all` that `shard` owns, in order.
pub fn shard_jobs(all: &[Job], shard: Shard) -> Vec<Job> {
    all.iter().enumerate().filter(|(i, _)| shard.owns(*i)).map(|(_, j)| j.clone()).collect()
}

/// `rows` reduced to those of `jobs` (the first row of each key) and put in the jobs' order, so
/// the tables do not depend on the order episodes finished in. `key_of` gives a row's key.
pub fn in_job_order<T>(jobs: &[Job], rows: Vec<T>, key_of: impl Fn(&T) -> &str) -> Vec<T> {
    let index: HashMap<String, usize> = jobs.iter().enumerate().map(|(i, j)| (job_key(j), i)).collect();
    let mut seen = HashSet::new();
    let mut kept: Vec<(usize, T)> = rows
        .into_iter()
        .filter_map(|r| {
            let i = *index.get(key_of(&r))?;
            seen.insert(i).then_some((i, r))
        })
        .collect();
    kept.sort_by_key(|(i, _)| *i);
    kept.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_jobs_into_disjoint_parts_balanced_over_planners() {
        let planners = ["a".to_string(), "b".to_string(), "c".to_string()];
        let settings: Vec<Setting> = (0..5).map(|i| Setting { seed: 100 + i, task: 1 }).collect();
        let all = all_jobs(&planners, &settings, 3);
        assert_eq!(all.len(), 45);
        for n in 1..=7 {
            let parts: Vec<Vec<Job>> =
                (1..=n).map(|i| shard_jobs(&all, Shard { index: i, count: n })).collect();
            assert_eq!(parts.iter().map(Vec::len).sum::<usize>(), all.len());
            let keys: HashSet<String> = parts.iter().flatten().map(job_key).collect();
            assert_eq!(keys.len(), all.len(), "{n} parts: disjoint and complete");
            for part in &parts {
                for p in &planners {
                    let c = part.iter().filter(|j| &j.0 == p).count();
                    assert!(c == 15 / n || c == 15_usize.div_ceil(n), "{n} parts: {c} jobs of {p}");
                }
            }
        }
    }

    #[test]
    fn rows_are_put_in_job_order_once_each() {
        let settings = [Setting { seed: 7, task: 0 }];
        let jobs = all_jobs(&["p".to_string()], &settings, 3);
        let row = |k: u64, n: u64| (key("p", settings[0], k), n);
        let rows = vec![row(2, 0), row(0, 1), ("q/7/0/0".to_string(), 8), row(0, 2), row(1, 3)];
        let got: Vec<u64> = in_job_order(&jobs, rows, |r| r.0.as_str()).iter().map(|r| r.1).collect();
        assert_eq!(got, [1, 3, 0]);
    }
}
