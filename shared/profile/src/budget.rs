//! The planning budget and the episodes over it, each with the step to blame.
//!
//! An episode is held to the budget from its capture to its first executable plan
//! (`outcome.planning_ms`), or, when it found none, to the outcome that says so. Its critical
//! path up to that moment is what the time went into. Each step's *allowance* is its share of
//! the budget in proportion to the run's medians: with `m_k` the median time of step `k` over
//! the measured episodes, step `k` may take `budget * m_k / sum_j m_j`. The step to blame is
//! the one furthest over its allowance; with a single episode that is simply the longest step.

use std::collections::BTreeMap;

use record::Recording;

use crate::ProfileError;
use crate::episode::{EpisodeProfile, Measure};
use crate::path::Step;
use crate::stage::ms;
use crate::stats::median;

/// The budget when neither the caller nor the run's metadata gives one, ms (`launch.toml`'s).
pub const DEFAULT_BUDGET_MS: f64 = 1000.0;

/// The planning budget, ms: `given`, else the run's `budget_ms` metadata, else
/// [`DEFAULT_BUDGET_MS`]. Either must be a positive number.
pub fn budget_ms(rec: &Recording, given: Option<f64>) -> Result<f64, ProfileError> {
    if let Some(budget_ms) = given {
        return checked(budget_ms);
    }
    match rec.metadata.get("budget_ms") {
        None => Ok(DEFAULT_BUDGET_MS),
        Some(value) => value
            .trim()
            .parse::<f64>()
            .ok()
            .and_then(|b| checked(b).ok())
            .ok_or_else(|| ProfileError::BudgetMetadata { path: rec.path.clone(), value: value.clone() }),
    }
}

pub(crate) fn checked(budget_ms: f64) -> Result<f64, ProfileError> {
    if budget_ms.is_finite() && budget_ms > 0.0 {
        Ok(budget_ms)
    } else {
        Err(ProfileError::Budget { budget_ms })
    }
}

/// A step of an episode's critical path against its allowance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blame {
    /// The step.
    pub step: Step,
    /// Its time in this episode (up to the plan), ms.
    pub ms: f64,
    /// Its share of the budget, ms.
    pub allowance_ms: f64,
}

impl Blame {
    /// How far over its allowance it went, ms (negative: under).
    pub fn over_ms(&self) -> f64 {
        self.ms - self.allowance_ms
    }
}

/// An episode over the budget.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    /// The episode id.
    pub episode: u64,
    /// What was measured.
    pub measure: Measure,
    /// The latency held to the budget, ms.
    pub latency_ms: f64,
    /// `latency_ms - budget_ms`.
    pub over_ms: f64,
    /// The step furthest over its allowance.
    pub blame: Option<Blame>,
    /// The longest step.
    pub longest: Option<Blame>,
}

/// Each step's share of the budget (0..=1), from the medians over the measured episodes.
pub(crate) fn shares(episodes: &[EpisodeProfile]) -> BTreeMap<Step, f64> {
    let mut times: BTreeMap<Step, Vec<f64>> = BTreeMap::new();
    for e in episodes {
        for s in e.budget_path() {
            times.entry(s.step).or_default().push(ms(s.span.dur_ns()));
        }
    }
    let medians: BTreeMap<Step, f64> =
        times.into_iter().filter_map(|(step, t)| Some((step, median(&t)?))).collect();
    let total: f64 = medians.values().sum();
    medians.into_iter().map(|(step, m)| (step, if total > 0.0 { m / total } else { 0.0 })).collect()
}

/// The episodes over `budget_ms`, in episode order.
pub(crate) fn violations(episodes: &[EpisodeProfile], budget_ms: f64) -> Vec<Violation> {
    let shares = shares(episodes);
    episodes
        .iter()
        .filter_map(|e| {
            let (measure, latency_ms) = e.latency()?;
            if latency_ms <= budget_ms {
                return None;
            }
            let steps: Vec<Blame> = e
                .budget_path()
                .iter()
                .map(|s| Blame {
                    step: s.step,
                    ms: ms(s.span.dur_ns()),
                    allowance_ms: budget_ms * shares.get(&s.step).copied().unwrap_or(0.0),
                })
                .collect();
            let blame = steps.iter().copied().max_by(|a, b| a.over_ms().total_cmp(&b.over_ms()));
            let longest = steps.iter().copied().max_by(|a, b| a.ms.total_cmp(&b.ms));
            Some(Violation {
                episode: e.episode,
                measure,
                latency_ms,
                over_ms: latency_ms - budget_ms,
                blame,
                longest,
            })
        })
        .collect()
}
