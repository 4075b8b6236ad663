//! Scene sets: the camera-replay's input, one frame, prompt and scene truth per episode.
//!
//! A scene set is a recording of kind `scene_set` holding only those three topics, grouped by
//! `header.episode`. It is written without Foxglove views: scene sets are committed to the
//! repository, and the views would more than double their size.

use std::collections::HashMap;
use std::path::Path;

use msgs::{RgbdFrame, SceneTruth, TaskPrompt, Topic};

use crate::{Error, Kind, Message, Recorder, RecorderOptions, Recording, Result, read};

/// One episode of a scene set.
#[derive(Debug)]
pub struct SceneSetEntry {
    pub frame: Box<RgbdFrame>,
    pub prompt: TaskPrompt,
    pub truth: SceneTruth,
}

impl SceneSetEntry {
    /// The episode id (the frame's).
    pub fn episode(&self) -> u64 {
        self.frame.header.episode
    }
}

/// Writes `entries` as a scene set, in order. Each entry's three messages must share an episode
/// id and no two entries may share one; `metadata` adds key/values to the `reorient` record.
pub fn write_scene_set(
    path: impl AsRef<Path>,
    entries: &[SceneSetEntry],
    metadata: &[(String, String)],
) -> Result<()> {
    let path = path.as_ref();
    if entries.is_empty() {
        return Err(Error::EmptySceneSet { path: path.to_path_buf() });
    }
    let mut seen = HashMap::new();
    for (index, e) in entries.iter().enumerate() {
        let (frame, prompt, truth) =
            (e.frame.header.episode, e.prompt.header.episode, e.truth.header.episode);
        if frame != prompt || frame != truth {
            return Err(Error::EpisodeMismatch { path: path.to_path_buf(), index, frame, prompt, truth });
        }
        if seen.insert(frame, index).is_some() {
            return Err(Error::DuplicateEpisode {
                path: path.to_path_buf(),
                episode: frame,
                topic: Topic::RgbdFrame,
            });
        }
    }
    let options = RecorderOptions {
        kind: Kind::SceneSet,
        foxglove: false,
        queue: 4,
        metadata: metadata.to_vec(),
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::create(path, options)?;
    for e in entries {
        // Logged at capture time, so a replay "at recorded timing" paces frames as captured.
        let at = e.frame.header.capture_ns;
        recorder.record(Message::encode(&*e.frame, at))?;
        recorder.record(Message::encode(&e.prompt, at))?;
        recorder.record(Message::encode(&e.truth, at))?;
    }
    recorder.finish().map(|_| ())
}

/// The episodes of a scene set, in the order of their frames in the file.
pub fn read_scene_set(path: impl AsRef<Path>) -> Result<Vec<SceneSetEntry>> {
    entries_of(&open_scene_set(path)?)
}

/// A scene set read whole, checked to be one and complete: its metadata, and its episodes
/// through [`entries_of`].
pub fn open_scene_set(path: impl AsRef<Path>) -> Result<Recording> {
    let path = path.as_ref();
    let not_scene_set = |found: String| Error::NotSceneSet { path: path.to_path_buf(), found };
    let recording = match read(path) {
        Err(Error::NotReorient { .. }) => return Err(not_scene_set("no \"reorient\" metadata".into())),
        other => other?,
    };
    match recording.kind {
        Kind::SceneSet => {}
        Kind::Run => {
            return Err(not_scene_set(
                "a recorded run: `reorient replay` re-runs it, `reorient play` feeds it to a graph".into(),
            ));
        }
    }
    if recording.truncated {
        return Err(Error::TruncatedSceneSet { path: path.to_path_buf() });
    }
    Ok(recording)
}

/// The camera inputs of a scene set or of a recorded run (what `reorient play` and `reorient
/// replay` feed back into a graph): one entry per episode, in the order of their frames. Every
/// episode must have its frame, prompt and truth.
pub fn entries_of(recording: &Recording) -> Result<Vec<SceneSetEntry>> {
    let path = recording.path.as_path();
    // Episode id -> its three parts, in order of first appearance.
    type Parts = (Option<Box<RgbdFrame>>, Option<Box<TaskPrompt>>, Option<Box<SceneTruth>>);
    let mut order: Vec<u64> = Vec::new();
    let mut parts: HashMap<u64, Parts> = HashMap::new();
    let duplicate = |episode, topic| Error::DuplicateEpisode { path: path.to_path_buf(), episode, topic };
    for (episode, frame) in recording.of::<RgbdFrame>()?.into_iter().map(|f| (f.header.episode, f)) {
        if parts.insert(episode, (Some(frame), None, None)).is_some() {
            return Err(duplicate(episode, Topic::RgbdFrame));
        }
        order.push(episode);
    }
    for prompt in recording.of::<TaskPrompt>()? {
        let episode = prompt.header.episode;
        if parts.entry(episode).or_default().1.replace(prompt).is_some() {
            return Err(duplicate(episode, Topic::TaskPrompt));
        }
    }
    for truth in recording.of::<SceneTruth>()? {
        let episode = truth.header.episode;
        if parts.entry(episode).or_default().2.replace(truth).is_some() {
            return Err(duplicate(episode, Topic::SceneTruth));
        }
    }
    if parts.is_empty() {
        return Err(Error::EmptySceneSet { path: path.to_path_buf() });
    }
    // A prompt or truth whose episode has no frame (the lowest such episode is named).
    if let Some(episode) = parts.iter().filter(|(_, p)| p.0.is_none()).map(|(e, _)| *e).min() {
        return Err(Error::MissingInEpisode { path: path.to_path_buf(), episode, topic: Topic::RgbdFrame });
    }
    order
        .into_iter()
        .map(|episode| {
            let missing = |topic| Error::MissingInEpisode { path: path.to_path_buf(), episode, topic };
            match parts.remove(&episode) {
                Some((Some(frame), Some(prompt), Some(truth))) => {
                    Ok(SceneSetEntry { frame, prompt: *prompt, truth: *truth })
                }
                Some((_, None, _)) => Err(missing(Topic::TaskPrompt)),
                Some((_, _, None)) => Err(missing(Topic::SceneTruth)),
                _ => Err(missing(Topic::RgbdFrame)),
            }
        })
        .collect()
}
