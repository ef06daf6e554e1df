//! Gives the shared library its ABI name: `libr4.so.0` on ELF targets (the
//! major version of the C ABI; bump it with any incompatible change to
//! `include/r4.h`), so that programs linked against it keep finding it
//! through the versioned symlinks `scripts/install.sh` makes.
//!
//! Programs linked against the build folder's `libr4.so` look for
//! `libr4.so.0` beside it at run time, so the build also leaves the symlink
//! `libr4.so.0 -> libr4.so` in the profile folder (`target/release`) and in
//! its `deps/` (where test builds leave the library): the build folder works
//! like an installed tree.

use std::path::{Path, PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if !matches!(
        os.as_str(),
        "linux" | "android" | "freebsd" | "netbsd" | "openbsd" | "dragonfly"
    ) {
        return;
    }
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libr4.so.0");
    // OUT_DIR is <profile>/build/r4-ffi-<hash>/out.
    let Some(out) = std::env::var_os("OUT_DIR").map(PathBuf::from) else {
        return;
    };
    if let Some(profile) = out.ancestors().nth(3) {
        link_soname(profile);
        link_soname(&profile.join("deps"));
    }
}

#[cfg(unix)]
fn link_soname(profile: &Path) {
    let link = profile.join("libr4.so.0");
    if std::fs::read_link(&link).is_err() {
        // A dangling link until the library is linked, right after this.
        let _ = std::os::unix::fs::symlink("libr4.so", &link);
    }
}

#[cfg(not(unix))]
fn link_soname(_: &Path) {}
