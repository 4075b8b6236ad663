//! Reorientation planners behind one trait: which intermediate poses to try, in which order.
//!
//! - [`RandomPlanner`]: ReorientBot grid candidates in random order; executes the first whose
//!   motion plan succeeds (the paper's "Random" row).
//! - [`SearchPlanner`]: an oracle. Candidates in a seeded order, each first checked with IK for
//!   both the carry and the regrasp-and-place; it executes and, on failure, resets the world and
//!   tries the next, until one succeeds or the budget is spent. It tells whether a task is
//!   solvable at all; a real robot cannot reset the world.
//!
//! The learned planners (ReorientDiff, ReorientBot's feasibility ranking) implement the same
//! trait.

use grasp::Grasp;
use math::Pose;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use world::{Catalogue, ObjectClass, RgbdFrame};

use crate::belief::Belief;
use crate::candidates::candidates_clear_of;
use crate::run::Observer;

/// What a planner may look at.
pub struct PlanContext<'a> {
    /// Object models.
    pub catalogue: &'a Catalogue,
    /// What the robot believes: the target, its pose, grasps, placement and obstacles.
    pub belief: &'a Belief,
    /// The task's sentence.
    pub prompt: &'a str,
    /// The camera's frame of the scene: the observation planning starts from.
    pub frame: &'a RgbdFrame,
    /// The task's true target class: the oracle regime only (the world side gives it).
    pub oracle_target: Option<ObjectClass>,
}

/// Where a learned planner's proposal time went, ms.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Heightmap, text encoder, scene-task network, pose estimate.
    pub perception_ms: f64,
    /// Pick and place grasps.
    pub grasps_ms: f64,
    /// Diffusion sampling or grid scoring.
    pub sampling_ms: f64,
}

/// A source of reorientation poses.
pub trait Planner {
    /// The name used on the command line and in tables.
    fn name(&self) -> &'static str;
    /// Candidate object poses on the table, in the order to try them.
    fn propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Vec<Pose>;
    /// How many candidates to consider at most.
    fn budget(&self) -> usize;
    /// The pick grasp (object frame) to try each proposed pose with, in the order of the
    /// proposal, where the planner pairs them (ReorientBot's stage 2); None: every pick grasp.
    fn paired_picks(&self) -> Option<Vec<Grasp>> {
        None
    }
    /// Whether candidates are checked with IK (carry and regrasp) before motion planning.
    fn prefilter(&self) -> bool {
        false
    }
    /// Whether a failed execution resets the world and moves on to the next candidate.
    fn resets(&self) -> bool {
        false
    }
    /// Time split of the last `propose` (learned planners).
    fn stages(&self) -> Option<StageTimes> {
        None
    }
    /// Why the last `propose` returned nothing, or other news worth reporting.
    fn note(&self) -> Option<String> {
        None
    }
    /// The planner's own perception, if it has one: it forms the belief in the belief regime.
    fn observer(&mut self) -> Option<&mut dyn Observer> {
        None
    }
}

/// Random candidates from the grid: `random`, or with `ik_check` (`random-ik`) each checked
/// with IK and the foreseen settle first, as the learned planners' are, so that planners
/// compare on equal terms.
#[derive(Clone, Copy, Debug, Default)]
pub struct RandomPlanner {
    /// Check each candidate with IK (carry and regrasp) and the foreseen settle first.
    pub ik_check: bool,
}

impl Planner for RandomPlanner {
    fn name(&self) -> &'static str {
        if self.ik_check { "random-ik" } else { "random" }
    }

    fn propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Vec<Pose> {
        let others: Vec<_> = ctx.belief.obstacles.iter().map(|o| o.aabb).collect();
        let mut c = candidates_clear_of(ctx.belief.model(ctx.catalogue), &others);
        c.shuffle(rng);
        c
    }

    /// Motion planning is attempted on at most this many random candidates.
    fn budget(&self) -> usize {
        20
    }

    fn prefilter(&self) -> bool {
        self.ik_check
    }
}

/// The IK-checked oracle search.
#[derive(Clone, Copy, Debug, Default)]
pub struct SearchPlanner;

impl Planner for SearchPlanner {
    fn name(&self) -> &'static str {
        "search"
    }

    fn propose(&mut self, ctx: &PlanContext<'_>, rng: &mut ChaCha8Rng) -> Vec<Pose> {
        RandomPlanner::default().propose(ctx, rng)
    }

    fn budget(&self) -> usize {
        600
    }

    fn prefilter(&self) -> bool {
        true
    }

    fn resets(&self) -> bool {
        true
    }
}

/// Poses chosen elsewhere (the sampler process of the graph), tried in the given order.
#[derive(Clone, Debug)]
pub struct GivenPlanner {
    /// The planner that chose them.
    pub name: &'static str,
    /// Candidates, best first.
    pub poses: Vec<Pose>,
    /// How many to try at most.
    pub budget: usize,
    /// How long the upstream stages took.
    pub stages: Option<StageTimes>,
    /// Why upstream proposed nothing, if it said.
    pub note: Option<String>,
    /// Whether candidates are checked with IK first ([`Planner::prefilter`]), as the planner
    /// that chose them would have them.
    pub prefilter: bool,
}

impl Planner for GivenPlanner {
    fn name(&self) -> &'static str {
        self.name
    }

    fn propose(&mut self, _ctx: &PlanContext<'_>, _rng: &mut ChaCha8Rng) -> Vec<Pose> {
        std::mem::take(&mut self.poses)
    }

    fn budget(&self) -> usize {
        self.budget
    }

    fn prefilter(&self) -> bool {
        self.prefilter
    }

    fn stages(&self) -> Option<StageTimes> {
        self.stages
    }

    fn note(&self) -> Option<String> {
        self.note.clone()
    }
}

/// The planners by name.
pub const PLANNERS: [&str; 3] = ["random", "random-ik", "search"];

/// The planner called `name`.
pub fn planner_by_name(name: &str) -> Result<Box<dyn Planner>, UnknownPlanner> {
    match name {
        "random" => Ok(Box::new(RandomPlanner { ik_check: false })),
        "random-ik" => Ok(Box::new(RandomPlanner { ik_check: true })),
        "search" => Ok(Box::new(SearchPlanner)),
        _ => Err(UnknownPlanner(name.to_string())),
    }
}

/// A planner name that is not one of [`PLANNERS`].
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("unknown planner {0:?}; planners: random, random-ik, search")]
pub struct UnknownPlanner(pub String);
