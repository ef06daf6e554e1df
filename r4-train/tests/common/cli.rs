//! Running the `r4` binary from the CLI tests.

use std::process::Command;

/// Runs `r4 args`: (success, stdout, stderr).
pub fn r4(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_r4"))
        .args(args)
        .output()
        .expect("run r4");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
