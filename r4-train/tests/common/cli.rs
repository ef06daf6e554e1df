//! Running the `r4` binary from the CLI tests.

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
