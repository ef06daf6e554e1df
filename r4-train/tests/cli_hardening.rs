//! The `r4` command against careless and hostile use: every refusal exits
//! non-zero with a short message naming the problem, before any side
//! effect; nothing that exists is overwritten or lost; memory stays bounded.
#![cfg(feature = "cli")]

use std::path::Path;
use std::process::Command;

#[path = "common/cli.rs"]
mod cli_util;
mod common;
use cli_util::{r4, r4_argv, r4_code};

/// Asserts a refusal: non-zero exit and a short message holding `needle`.
fn refused(args: &[&str], needle: &str) {
    let (code, _, err) = r4_code(args);
    // A refusal is the error exit (2), never a crash, a panic (101) or a
    // signal (no code).
    assert_eq!(code, Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(err.len() < 600, "{args:?}: message of {} bytes", err.len());
}

/// Names and contents of every file in `dir`.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn setup(dir: &Path) -> (String, String) {
    let data = dir.join("data.npz").display().to_string();
    let model = dir.join("model.r4").display().to_string();
    assert!(r4(&["gen", "--n", "40", "--out", &data]).0);
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 3 --hidden 4 --ensemble 1 --quiet",
        &[&data, &model],
    );
    assert!(ok, "{err}");
    (data, model)
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_and_nothing_changes() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let (data, model) = setup(d);
    let before = snapshot(d);
    let t = d.join("T.r4").display().to_string();
    let base = [
        "--steps",
        "3",
        "--hidden",
        "4",
        "--ensemble",
        "1",
        "--quiet",
    ];
    let train = |extra: &[&str]| {
        let mut a = vec!["train", "--data", data.as_str()];
        a.extend_from_slice(extra);
        a.extend_from_slice(&base);
        a.into_iter().map(str::to_owned).collect::<Vec<_>>()
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (train(&["--out", &t, "--report", &t]), "name the same file"),
        (train(&["--out", &data]), "refusing to overwrite"),
        (
            train(&["--out", &t, "--report", &data]),
            "refusing to overwrite",
        ),
        (
            [
                "relabel", "--model", &model, "--data", &data, "--out", &model,
            ]
            .map(str::to_owned)
            .to_vec(),
            "refusing to overwrite",
        ),
        (
            [
                "relabel", "--model", &model, "--data", &data, "--out", &data,
            ]
            .map(str::to_owned)
            .to_vec(),
            "refusing to overwrite",
        ),
        (
            ["eval", "--model", &model, "--data", &data, "--plot", &model]
                .map(str::to_owned)
                .to_vec(),
            "refusing to overwrite",
        ),
    ];
    for (args, needle) in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&a, needle);
        assert_eq!(snapshot(d), before, "{a:?} changed the folder");
    }
    // The same file through a hard link is the same file.
    #[cfg(unix)]
    {
        let link = d.join("link.npz");
        std::fs::hard_link(&data, &link).unwrap();
        let before = snapshot(d);
        refused(
            &[
                "relabel",
                "--model",
                &model,
                "--data",
                &data,
                "--out",
                &link.display().to_string(),
            ],
            "refusing to overwrite",
        );
        assert_eq!(snapshot(d), before);
    }
}

#[test]
fn output_locations_are_checked_before_training() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let (data, model) = setup(d);
    let before = snapshot(d);
    let missing = d.join("nodir").join("r.json").display().to_string();
    // A long run that would only fail at the end: refused at once.
    refused(
        &[
            "train", "--data", &data, "--out", &model, "--report", &missing, "--steps", "100000",
            "--quiet",
        ],
        "does not exist",
    );
    refused(
        &[
            "relabel",
            "--model",
            &model,
            "--data",
            &data,
            "--out",
            d.to_str().unwrap(),
        ],
        "is a folder",
    );
    assert_eq!(snapshot(d), before);
    // --no-plot: metrics only, no picture.
    let (ok, out, err) = r4(&["eval", "--model", &model, "--data", &data, "--no-plot"]);
    assert!(
        ok && out.contains("pairwise accuracy") && !out.contains("picture"),
        "{err}"
    );
    assert_eq!(snapshot(d), before);
}

#[test]
fn bad_options_are_refused_before_any_side_effect() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let (data, _) = setup(d);
    let out = d.join("new.r4").display().to_string();
    let before = snapshot(d);
    for (opt, val, needle) in [
        ("--eps", "-1", "--eps is -1"),
        ("--gamma", "-0.5", "--gamma is -0.5"),
        ("--lr", "-1", "--lr is -1"),
        ("--l2", "-1", "--l2 is -1"),
        ("--val-frac", "-0.5", "--val-frac is -0.5"),
        ("--eps", "1e300", "fits in f32"),
        ("--threads", "100000", "--threads is 100000"),
        ("--patience", "3", "--patience has no effect without"),
        ("--per-class", "0", "--per-class is 0"),
    ] {
        refused(
            &[
                "train", "--data", &data, "--out", &out, opt, val, "--steps", "2", "--quiet",
            ],
            needle,
        );
    }
    refused(
        &[
            "train", "--data", &data, "--out", &out, "--linear", "--hidden", "8", "--quiet",
        ],
        "cannot be used with",
    );
    assert_eq!(snapshot(d), before);
    let demo = d.join("demo");
    refused(
        &["demo", "--steps", "0", "--out", demo.to_str().unwrap()],
        "--steps is 0",
    );
    assert!(!demo.exists(), "demo created its folder before refusing");
    // `r4 gen` writes an archive: a name with another extension is refused.
    for name in ["data.csv", "data", "data.npy"] {
        let p = d.join(name);
        refused(
            &["gen", "--n", "8", "--out", p.to_str().unwrap()],
            "r4 gen writes an .npz archive",
        );
        assert!(!p.exists(), "{name} written");
    }
    // The search's options are checked by the library, named as flags.
    refused(
        &[
            "train",
            "--data",
            &data,
            "--out",
            &out,
            "--l2-choose",
            "0,-1",
            "--quiet",
        ],
        "--l2-choose must list finite penalties",
    );
    refused(
        &[
            "train",
            "--data",
            &data,
            "--out",
            &out,
            "--l2-members",
            "0",
            "--quiet",
        ],
        "--l2-members is 0",
    );
    // Divergence is reported at the step it happens, and nothing is written.
    refused(
        &[
            "train",
            "--data",
            &data,
            "--out",
            &out,
            "--lr",
            "1e30",
            "--steps",
            "50",
            "--ensemble",
            "1",
            "--hidden",
            "8",
            "--quiet",
        ],
        "diverged at step",
    );
    assert_eq!(snapshot(d), before);
}

#[test]
fn hostile_inputs_are_refused_with_bounded_memory() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let (data, model) = setup(d);
    let p = |n: &str| d.join(n).display().to_string();
    // A model "file" that never ends, directly or through a link.
    refused(&["inspect", "/dev/zero"], "bad magic");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("/dev/zero", d.join("zero.npz")).unwrap();
        std::os::unix::fs::symlink("/dev/zero", d.join("zero.csv")).unwrap();
        refused(
            &[
                "eval",
                "--model",
                &model,
                "--data",
                &p("zero.npz"),
                "--no-plot",
            ],
            "zero.npz",
        );
        refused(
            &[
                "eval",
                "--model",
                &model,
                "--data",
                &p("zero.csv"),
                "--no-plot",
                "--max-input-bytes",
                "1000000",
            ],
            "zero.csv",
        );
    }
    // An archive whose member claims 4 GB: refused from its header alone.
    let mut m = common::rated_members(8, 4, 2, 1, false);
    m[0].1 = common::npy_bytes("<f4", false, &[1000, 1000, 1000], &[0u8; 64]);
    common::write_zip(&d.join("bomb.npz"), &m, true);
    refused(
        &[
            "train",
            "--data",
            &p("bomb.npz"),
            "--out",
            &p("b.r4"),
            "--quiet",
        ],
        "declares",
    );
    // One rating of 4294967295: refused with --strict; without it, a short
    // warning naming the unused levels, and the classes re-indexed.
    let mut m = common::rated_members(8, 4, 2, 1, false);
    let r: Vec<i64> = vec![0, 1, 2, 3, 0, 1, 2, 4_294_967_295];
    m[3].1 = common::npy_bytes("<i8", false, &[8], &common::i64_bytes(&r));
    common::write_zip(&d.join("rating.npz"), &m, true);
    refused(
        &[
            "train",
            "--data",
            &p("rating.npz"),
            "--out",
            &p("r.r4"),
            "--quiet",
            "--strict",
        ],
        "(and 4294967283 more) of the scale 0..=4294967295 have no trajectory (--strict)",
    );
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --quiet --steps 2 --ensemble 1",
        &[&p("rating.npz"), &p("reindexed.r4")],
    );
    assert!(ok, "{err}");
    assert!(
        err.contains("warning") && err.contains("4294967295→4"),
        "{err}"
    );
    assert!(err.len() < 600, "warning of {} bytes", err.len());
    // Sizes that cannot fit.
    refused(
        &["gen", "--n", "1152921504606846976", "--out", &p("g.npz")],
        "of memory",
    );
    refused(
        &[
            "train",
            "--data",
            &data,
            "--out",
            &p("t.r4"),
            "--threads",
            "100000",
            "--quiet",
        ],
        "--threads",
    );
    // A network too large for the memory the process may use (here an
    // address-space limit of 2 GB): refused with the estimate, not killed.
    #[cfg(target_os = "linux")]
    {
        let cmd = format!(
            "ulimit -v 2000000 && exec {} train --data {data} --out {} --ensemble 256 --hidden 1024,1024,1024,1024 --quiet",
            env!("CARGO_BIN_EXE_r4"),
            p("e.r4")
        );
        let o = Command::new("sh").args(["-c", &cmd]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code() == Some(2) && err.contains("of memory, but"),
            "{:?}: {err}",
            o.status
        );
    }
    for f in ["b.r4", "r.r4", "g.npz", "t.r4", "e.r4"] {
        assert!(!d.join(f).exists(), "{f} was created");
    }
    #[cfg(target_os = "linux")]
    {
        use nix::sys::resource::{UsageWho, getrusage};
        let peak_kb = getrusage(UsageWho::RUSAGE_CHILDREN).unwrap().max_rss();
        assert!(peak_kb < 300_000, "a child peaked at {peak_kb} KB");
    }
}

#[test]
fn c_and_fortran_order_give_identical_results_in_every_command() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let p = |n: &str| d.join(n).display().to_string();
    common::write_zip(
        &d.join("c.npz"),
        &common::rated_members(24, 9, 3, 2, false),
        true,
    );
    common::write_zip(
        &d.join("f.npz"),
        &common::rated_members(24, 9, 3, 2, true),
        true,
    );
    let mut outputs = Vec::new();
    for o in ["c", "f"] {
        let data = p(&format!("{o}.npz"));
        let model = p(&format!("{o}.r4"));
        let (ok, _, err) = r4_argv(
            "train --data {} --out {} --steps 5 --hidden 4 --ensemble 2 --quiet --report {}",
            &[&data, &model, &p(&format!("{o}.json"))],
        );
        assert!(ok, "{err}");
        let rel = p(&format!("{o}.npy"));
        assert!(r4(&["relabel", "--model", &model, "--data", &data, "--out", &rel]).0);
        let (_, eval, _) = r4(&["eval", "--model", &model, "--data", &data, "--no-plot"]);
        let (_, cert, _) = r4(&["certify", &data, "--json"]);
        let cert = cert.replace(&data, "DATA");
        let cert: String = cert.lines().filter(|l| !l.contains("seconds")).collect();
        outputs.push((
            std::fs::read(&model).unwrap(),
            std::fs::read(&rel).unwrap(),
            eval,
            cert,
        ));
    }
    assert!(outputs[0] == outputs[1], "C and Fortran order differ");
}

#[test]
fn data_that_cannot_fit_the_model_is_refused_from_its_headers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (data, model) = setup(d);
    // Steps of 11 observation values, or without actions, for a model of
    // 10 observation and 2 action values.
    let (mut wide, th) = r4_train::sim::arm::generate(6, 3, 1);
    wide.obs = wide
        .obs
        .chunks(10)
        .flat_map(|o| o.iter().copied().chain([0.0]))
        .collect();
    wide.obs_dim = 11;
    let wide_path = d.join("wide.npz");
    r4_train::data::write_dataset_npz(&wide_path, &wide, &th).unwrap();
    let (mut no_act, _) = r4_train::sim::arm::generate(6, 3, 1);
    no_act.act.clear();
    no_act.act_dim = 0;
    let no_act_path = d.join("no_act.npz");
    r4_train::data::write_dataset_npz(&no_act_path, &no_act, &th).unwrap();
    let out = d.join("r.npy");
    let (wide_s, no_act_s, out_s) = (
        wide_path.to_str().unwrap(),
        no_act_path.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    for cmd in ["relabel", "eval"] {
        let mut args = vec![cmd, "--model", &model, "--data", wide_s];
        if cmd == "relabel" {
            args.extend(["--out", out_s]);
        }
        refused(&args, "11 observation values; the model takes 10");
        let mut args = vec![cmd, "--model", &model, "--data", no_act_s];
        if cmd == "relabel" {
            args.extend(["--out", out_s]);
        }
        refused(&args, "0 action values; the model takes 2");
    }
    assert!(!out.exists());
    // The data the model was trained on still fits.
    let (ok, _, err) = r4(&[
        "relabel", "--model", &model, "--data", &data, "--out", out_s,
    ]);
    assert!(ok, "{err}");
}
