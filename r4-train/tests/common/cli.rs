//! Running the `r4` binary from the CLI tests (each test binary uses a
//! different subset).
#![allow(dead_code)]

use std::process::Command;

/// Runs `r4 args`: (success, stdout, stderr).
pub fn r4(args: &[&str]) -> (bool, String, String) {
    let (code, out, err) = r4_code(args);
    (code == Some(0), out, err)
}

/// Runs the `r4` binary: (exit code, stdout, stderr).
pub fn r4_code(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_r4"))
        .args(args)
        .output()
        .expect("run r4");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The words of `spec` with each `{}` word replaced, in order, by the next
/// of `values`: `argv("eval {} --steps 5", &[path])`. Only whole words are
/// replaced, so a value with spaces stays one argument.
pub fn argv(spec: &str, values: &[&str]) -> Vec<String> {
    let mut values = values.iter();
    let args: Vec<String> = spec
        .split_whitespace()
        .map(|w| match w {
            "{}" => values.next().expect("a value for every {}").to_string(),
            w => w.to_string(),
        })
        .collect();
    assert!(values.next().is_none(), "more values than {{}} in {spec:?}");
    args
}

/// [`r4`] with the arguments of [`argv`]`(spec, values)`.
pub fn r4_argv(spec: &str, values: &[&str]) -> (bool, String, String) {
    let args = argv(spec, values);
    r4(&args.iter().map(String::as_str).collect::<Vec<_>>())
}
