//! The pipeline's stages, the process each runs in, and the topics each reads and publishes.
//!
//! Data flow: camera (`task_prompt`, `scene_truth`, `rgbd_frame`) -> perception (`scene_task`)
//! -> grasp (`grasp_set`) -> sampler (`pose_batch`) -> executor (`outcome`). Every header
//! carries its stage's start and end on the shared monotonic clock; the camera's start is the
//! capture time, which every downstream header carries on as `capture_ns`.

use std::fmt;

use msgs::Topic;

/// One stage of the pipeline, in pipeline order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stage {
    /// camera-replay: publishes the prompt, the scene truth and the frame.
    Camera,
    /// Frame + prompt -> scene task.
    Perception,
    /// Frame + scene task -> grasp set.
    Grasp,
    /// Scene task + grasp set -> pose batch.
    Sampler,
    /// Scene task + grasps + poses -> motion plans, executed by the world, which publishes
    /// the outcome (in the oracle regime, the world does the planning too, from the truth).
    Executor,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 5] =
        [Stage::Camera, Stage::Perception, Stage::Grasp, Stage::Sampler, Stage::Executor];

    /// Short name: `camera`, `perception`, `grasp`, `sampler`, `executor`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Camera => "camera",
            Stage::Perception => "perception",
            Stage::Grasp => "grasp",
            Stage::Sampler => "sampler",
            Stage::Executor => "executor",
        }
    }

    /// The process it runs in (`launch.toml`'s name).
    pub fn process(self) -> &'static str {
        match self {
            Stage::Camera => "camera-replay",
            other => other.name(),
        }
    }

    /// Position in [`Stage::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The topics it publishes, in publishing order.
    pub fn outputs(self) -> &'static [Topic] {
        match self {
            Stage::Camera => &[Topic::TaskPrompt, Topic::SceneTruth, Topic::RgbdFrame],
            Stage::Perception => &[Topic::SceneTask],
            Stage::Grasp => &[Topic::GraspSet],
            Stage::Sampler => &[Topic::PoseBatch],
            Stage::Executor => &[Topic::MotionPlan, Topic::Execution, Topic::Observation, Topic::Outcome],
        }
    }

    /// The topics it waits for before it starts (one message of each per episode).
    pub fn inputs(self) -> &'static [Topic] {
        match self {
            Stage::Camera => &[],
            Stage::Perception => &[Topic::RgbdFrame, Topic::TaskPrompt],
            Stage::Grasp => &[Topic::RgbdFrame, Topic::SceneTask],
            Stage::Sampler => &[Topic::SceneTask, Topic::GraspSet],
            Stage::Executor => &[Topic::SceneTruth, Topic::SceneTask, Topic::GraspSet, Topic::PoseBatch],
        }
    }

    /// The stage that publishes `topic`.
    pub fn of_topic(topic: Topic) -> Stage {
        match topic {
            Topic::RgbdFrame | Topic::TaskPrompt | Topic::SceneTruth => Stage::Camera,
            Topic::SceneTask => Stage::Perception,
            Topic::GraspSet => Stage::Grasp,
            Topic::PoseBatch => Stage::Sampler,
            // The robot's exchanges with the world, and the world's judgement, end the
            // executor's stage.
            Topic::Outcome | Topic::MotionPlan | Topic::Execution | Topic::Observation => Stage::Executor,
        }
    }
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An interval on the shared monotonic clock, ns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// Start, ns.
    pub start_ns: u64,
    /// End, ns.
    pub end_ns: u64,
}

impl Span {
    /// `end - start`, ns (0 when the end precedes the start).
    pub fn dur_ns(&self) -> u64 {
        self.end_ns.saturating_sub(self.start_ns)
    }

    /// `end - start`, ms.
    pub fn ms(&self) -> f64 {
        ms(self.dur_ns())
    }
}

/// Nanoseconds as milliseconds.
pub fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}

/// The robot's exchange with the world within the executor's stage: any number of messages
/// per episode (none in the oracle regime), so neither repeated nor missing ones are remarked.
pub const EXCHANGE: [Topic; 3] = [Topic::MotionPlan, Topic::Execution, Topic::Observation];

/// Index of a topic in `Topic::ALL`, for per-topic arrays.
pub(crate) fn topic_index(topic: Topic) -> usize {
    topic.index()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_one_publisher_and_inputs_come_from_earlier_stages() {
        for topic in Topic::ALL {
            let publishers: Vec<Stage> =
                Stage::ALL.into_iter().filter(|s| s.outputs().contains(&topic)).collect();
            assert_eq!(publishers, [Stage::of_topic(topic)], "{topic:?}");
            assert_eq!(Topic::ALL[topic_index(topic)], topic);
        }
        for stage in Stage::ALL {
            assert_eq!(Stage::ALL[stage.index()], stage);
            for &input in stage.inputs() {
                assert!(Stage::of_topic(input) < stage, "{stage} reads {input:?}");
            }
        }
    }

    #[test]
    fn spans_measure_forward_only() {
        assert_eq!(Span { start_ns: 2_000_000, end_ns: 5_000_000 }.ms(), 3.0);
        assert_eq!(Span { start_ns: 5, end_ns: 2 }.dur_ns(), 0);
    }
}
