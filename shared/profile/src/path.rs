//! Critical paths: the chain of stages and waits that ends at an episode's last stage.
//!
//! A stage starts once its last input has arrived, so walking back from the executor, each
//! stage's predecessor on the path is the producer of the input published last (its
//! `stage_end_ns` is the latest of the stage's inputs), and the wait between them is
//! `stage_start_ns - that input's stage_end_ns` (transport plus queueing). The walk ends at the
//! camera, whose segment starts at the capture time, so the segments tile the episode's
//! end-to-end latency `outcome.stage_end_ns - capture_ns` exactly.

use std::fmt;

use msgs::Topic;

use crate::stage::{Span, Stage, ms};

/// One step of a critical path: a stage at work, or the wait before a stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Step {
    /// The stage at work, from its start to its end.
    Stage(Stage),
    /// From the end of `from`'s message to the start of `to` (transport and queueing).
    Wait {
        /// The producer of `to`'s last input.
        from: Stage,
        /// The stage that waited.
        to: Stage,
    },
}

impl fmt::Display for Step {
    /// `perception`, or `wait camera->perception`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Step::Stage(s) => write!(f, "{s}"),
            Step::Wait { from, to } => write!(f, "wait {from}->{to}"),
        }
    }
}

/// The wait before a stage: its last input, and how long after that input it started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wait {
    /// The input published last (the others were already there).
    pub topic: Topic,
    /// Its producer.
    pub from: Stage,
    /// Its `stage_end_ns`.
    pub input_end_ns: u64,
    /// `stage_start_ns - input_end_ns` (0 if the stage claims to have started earlier).
    pub ns: u64,
}

/// A step and when it happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Segment {
    /// What happened.
    pub step: Step,
    /// When.
    pub span: Span,
}

/// An episode's critical path, in time order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CriticalPath {
    /// The segments, first (the camera) to last.
    pub segments: Vec<Segment>,
    /// It ends at the executor (the episode has an outcome).
    pub reaches_outcome: bool,
    /// It starts at the camera (every wait's input was recorded).
    pub from_capture: bool,
}

impl CriticalPath {
    /// The path ending at the last stage of `spans` that ran, walking back through `waits`
    /// (both indexed by [`Stage::index`]).
    pub(crate) fn walk(spans: &[Option<Span>; 5], waits: &[Option<Wait>; 5]) -> CriticalPath {
        let Some(last) = Stage::ALL.into_iter().rev().find(|s| spans[s.index()].is_some()) else {
            return CriticalPath::default();
        };
        let mut path = CriticalPath { reaches_outcome: last == Stage::Executor, ..CriticalPath::default() };
        let (mut stage, mut end_ns) = (last, spans[last.index()].map_or(0, |s| s.end_ns));
        while let Some(span) = spans[stage.index()] {
            path.segments
                .push(Segment { step: Step::Stage(stage), span: Span { start_ns: span.start_ns, end_ns } });
            if stage == Stage::Camera {
                path.from_capture = true;
                break;
            }
            let Some(w) = waits[stage.index()] else { break };
            let start_ns = w.input_end_ns.min(span.start_ns);
            let step = Step::Wait { from: w.from, to: stage };
            path.segments.push(Segment { step, span: Span { start_ns, end_ns: span.start_ns } });
            (stage, end_ns) = (w.from, w.input_end_ns);
        }
        path.segments.reverse();
        path
    }

    /// From the first segment's start to the last one's end, ns.
    pub fn total_ns(&self) -> u64 {
        match (self.segments.first(), self.segments.last()) {
            (Some(a), Some(b)) => b.span.end_ns.saturating_sub(a.span.start_ns),
            _ => 0,
        }
    }

    /// A segment's share of the whole path, 0..=1.
    pub fn share(&self, segment: &Segment) -> f64 {
        let total = self.total_ns();
        if total == 0 { 0.0 } else { segment.span.dur_ns() as f64 / total as f64 }
    }

    /// The segments up to `end_ns`: later ones dropped, the one across it cut there.
    pub fn until(&self, end_ns: u64) -> Vec<Segment> {
        self.segments
            .iter()
            .filter(|s| s.span.start_ns < end_ns || (s.span.dur_ns() == 0 && s.span.start_ns <= end_ns))
            .map(|s| Segment {
                step: s.step,
                span: Span { start_ns: s.span.start_ns, end_ns: s.span.end_ns.min(end_ns) },
            })
            .collect()
    }

    /// `camera 2 ms (0%) > wait camera->perception 1 ms (0%) > perception 120 ms (40%) > ...`
    pub fn describe(&self) -> String {
        let parts: Vec<String> = self
            .segments
            .iter()
            .map(|s| format!("{} {:.0} ms ({:.0}%)", s.step, ms(s.span.dur_ns()), 100.0 * self.share(s)))
            .collect();
        parts.join(" > ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn span(start_ns: u64, end_ns: u64) -> Option<Span> {
        Some(Span { start_ns, end_ns })
    }

    #[test]
    fn the_path_follows_the_last_input_and_tiles_capture_to_outcome() {
        // Camera 0..10, perception 12..50, grasp 50..60, sampler 65..90; the executor's last
        // input is the sampler's batch (90), its earlier ones arrived at 10..60.
        let spans = [span(0, 10), span(12, 50), span(50, 60), span(65, 90), span(100, 200)];
        let wait = |topic, from, input_end_ns: u64, start_ns: u64| {
            Some(Wait { topic, from, input_end_ns, ns: start_ns - input_end_ns })
        };
        let waits = [
            None,
            wait(Topic::RgbdFrame, Stage::Camera, 10, 12),
            wait(Topic::SceneTask, Stage::Perception, 50, 50),
            wait(Topic::GraspSet, Stage::Grasp, 60, 65),
            wait(Topic::PoseBatch, Stage::Sampler, 90, 100),
        ];
        let path = CriticalPath::walk(&spans, &waits);
        assert!(path.reaches_outcome && path.from_capture);
        let durations: Vec<u64> = path.segments.iter().map(|s| s.span.dur_ns()).collect();
        assert_eq!(durations, [10, 2, 38, 0, 10, 5, 25, 10, 100]);
        assert_eq!(path.total_ns(), 200);
        assert_eq!(durations.iter().sum::<u64>(), path.total_ns());
        assert_eq!(path.segments[8].step, Step::Stage(Stage::Executor));
        assert_eq!(path.share(&path.segments[8]), 0.5);
        // Cut at 150: the executor's segment ends there, nothing follows.
        let cut = path.until(150);
        assert_eq!(cut.len(), 9);
        assert_eq!(cut[8].span, Span { start_ns: 100, end_ns: 150 });
        assert_eq!(
            path.until(62).last().map(|s| s.step),
            Some(Step::Wait { from: Stage::Grasp, to: Stage::Sampler })
        );
    }

    #[test]
    fn an_episode_without_outcome_ends_at_its_last_stage() {
        let spans = [span(0, 10), span(12, 50), None, None, None];
        let waits = [
            None,
            Some(Wait { topic: Topic::RgbdFrame, from: Stage::Camera, input_end_ns: 10, ns: 2 }),
            None,
            None,
            None,
        ];
        let path = CriticalPath::walk(&spans, &waits);
        assert!(!path.reaches_outcome && path.from_capture);
        assert_eq!(path.segments.len(), 3);
        assert_eq!(
            path.describe(),
            "camera 0 ms (20%) > wait camera->perception 0 ms (4%) > perception 0 ms (76%)"
        );
        assert_eq!(CriticalPath::walk(&[None; 5], &[None; 5]), CriticalPath::default());
    }
}
