//! A stage that meets a message of another schema version stops with an error that says so.

use std::time::{Duration, Instant};

use graph::Process;
use graph::serve::serve;
use msgs::{GraspSet, Header, PoseBatch, SCHEMA_VERSION, SceneTask, Topic};

#[test]
fn a_message_of_another_schema_version_stops_the_stage() {
    let run = format!("version-test-{}", std::process::id());
    let stage_run = run.clone();
    let stage = std::thread::spawn(move || {
        let process = Process::standalone(&stage_run, "sampler").unwrap();
        serve::<SceneTask, GraspSet, PoseBatch>(&process, Topic::PoseBatch, |_, _, _| None)
    });

    let feeder = Process::standalone(&run, "feeder").unwrap();
    let tasks = feeder.publisher::<SceneTask>(Topic::SceneTask).unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    // With no history, a message sent before the stage has subscribed is not seen: keep sending
    // until the stage stops.
    while !stage.is_finished() {
        assert!(Instant::now() < deadline, "the stage never stopped");
        tasks
            .publish_in_place(|t| {
                t.header = Header::new(Topic::SceneTask, 1, 0, 0, 0);
                t.header.schema = SCHEMA_VERSION + 1;
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let err = stage.join().unwrap().expect_err("the stage must stop with an error");
    let text = err.to_string();
    assert!(text.contains("reorient/scene_task"), "{text}");
    assert!(text.contains(&format!("schema version {}", SCHEMA_VERSION + 1)), "{text}");
    assert!(text.contains(&format!("speaks version {SCHEMA_VERSION}")), "{text}");
}
