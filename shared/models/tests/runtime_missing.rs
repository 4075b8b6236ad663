//! Without the ONNX Runtime library the error names the command that installs it.
//! (Its own test binary: the runtime is loaded once per process.)

#[test]
fn missing_runtime_names_the_setup_command() {
    // SAFETY: the only test in this binary, set before any thread reads the environment.
    unsafe { std::env::set_var("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so.1.31.1") };
    let dir = models::env_models_dir();
    let err = models::Models::open(&dir, 1).err().expect("no runtime").to_string();
    assert!(
        err.contains("/nonexistent/libonnxruntime.so.1.31.1") && err.contains("scripts/setup-ort"),
        "{err}"
    );
}
