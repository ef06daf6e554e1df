//! Train → export → load through the `no_std` path → the same numbers through
//! the C and C++ headers, against both the static and the shared library.

use std::path::{Path, PathBuf};
use std::process::Command;

use r4_train::sim::arm;
use r4_train::train::{TrainConfig, train};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Where cargo put libr4.a and libr4.so for this build.
fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let deps = exe.parent().expect("deps dir").to_path_buf();
    assert!(
        deps.join("libr4.a").exists(),
        "libr4.a not built in {}",
        deps.display()
    );
    deps
}

fn compile(out: &Path, compiler: &str, std: &str, src: &str, shared: bool) {
    let lib = lib_dir();
    let mut cmd = Command::new(compiler);
    cmd.args([std, "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1", "-I"])
        .arg(workspace().join("include"))
        .arg(workspace().join("tests/c").join(src))
        .arg("-o")
        .arg(out);
    if shared {
        cmd.arg(format!("-L{}", lib.display()))
            .arg("-lr4")
            .arg(format!("-Wl,-rpath,{}", lib.display()));
    } else {
        cmd.arg(lib.join("libr4.a"));
    }
    cmd.args(["-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl"]);
    let o = cmd.output().expect("run the C compiler");
    assert!(
        o.status.success(),
        "{compiler} {src} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn c_and_cpp_rewards_equal_the_rust_ones_bit_for_bit() {
    let cfg = TrainConfig {
        steps: 40,
        batch: 8,
        hidden: vec![16, 16],
        ensemble: 2,
        gamma: 0.97,
        threads: 2,
        ..TrainConfig::default()
    };
    check_c_and_cpp(&cfg);
}

#[test]
fn c_and_cpp_rewards_equal_the_rust_ones_with_leaky_relu_and_tanh() {
    // White et al.'s activations (leaky ReLU, tanh output).
    let cfg = TrainConfig {
        steps: 40,
        batch: 8,
        hidden: vec![16, 16],
        activation: r4_infer::Activation::LeakyRelu,
        output_activation: r4_infer::OutputActivation::Tanh,
        ensemble: 3,
        threads: 2,
        ..TrainConfig::default()
    };
    check_c_and_cpp(&cfg);
}

#[test]
fn c_and_cpp_rewards_equal_the_rust_ones_with_a_softplus_output() {
    // A softplus output.
    let cfg = TrainConfig {
        steps: 40,
        batch: 8,
        hidden: vec![16],
        output_activation: r4_infer::OutputActivation::Softplus,
        ensemble: 2,
        threads: 2,
        ..TrainConfig::default()
    };
    check_c_and_cpp(&cfg);
}

fn check_c_and_cpp(cfg: &TrainConfig) {
    let tmp = tempfile::Builder::new()
        .prefix("r4-e2e-")
        .tempdir()
        .unwrap();
    let dir = tmp.path();
    // 1. train and export
    let (ds, _) = arm::generate(48, 4, 5);
    let trained = train(cfg, &ds, None, &|_, _, _| {}).unwrap();
    let model_path = dir.join("model.r4");
    r4_infer::save(&model_path, &trained.parts()).unwrap();
    // 2. the no_std path: decode into caller storage
    let bytes = std::fs::read(&model_path).unwrap();
    let file = r4_infer::decode(&bytes).unwrap();
    let mut storage = vec![0.0f32; file.float_count()];
    let model = file.load_into(&mut storage).unwrap();
    let rows = 60;
    let (obs, act) = (&ds.obs[..rows * 10], &ds.act[..rows * 2]);
    let mut expected = String::new();
    let mut inputs = String::new();
    for r in 0..rows {
        let (o, a) = (&obs[r * 10..(r + 1) * 10], &act[r * 2..(r + 1) * 2]);
        let (mean, std) = model.reward_ensemble(o, a).unwrap();
        assert_eq!(mean.to_bits(), model.reward(o, a).unwrap().to_bits());
        expected += &format!("{:08x} std {:08x}\n", mean.to_bits(), std.to_bits());
        let line: Vec<String> = o.iter().chain(a).map(|v| format!("{v:e}")).collect();
        inputs += &(line.join(" ") + "\n");
    }
    for r in 0..rows {
        let (o, a) = (&obs[r * 10..(r + 1) * 10], &act[r * 2..(r + 1) * 2]);
        expected += &format!("batch {:08x}\n", model.reward(o, a).unwrap().to_bits());
    }
    let hidden: Vec<String> = cfg.hidden.iter().map(|w| w.to_string()).collect();
    let act_code = match cfg.activation {
        r4_infer::Activation::Relu => 0,
        _ => 1,
    };
    let out_code = match cfg.output_activation {
        r4_infer::OutputActivation::Linear => 0,
        r4_infer::OutputActivation::Tanh => 1,
        _ => 2,
    };
    let widths = if hidden.is_empty() {
        String::new()
    } else {
        format!(" {}", hidden.join(","))
    };
    expected += &format!("layers{widths} act {act_code} out {out_code}\n");
    let ret = model.trajectory_return(obs, act, rows).unwrap();
    let inputs_path = dir.join("inputs.txt");
    std::fs::write(&inputs_path, inputs).unwrap();
    // 3. the same through C (static and shared) and C++
    for (compiler, std, src, name) in [
        ("cc", "-std=c99", "r4_test.c", "c"),
        ("c++", "-std=c++17", "r4_test.cpp", "cpp"),
    ] {
        for shared in [false, true] {
            let exe = dir.join(format!(
                "r4_test_{name}_{}",
                if shared { "shared" } else { "static" }
            ));
            compile(&exe, compiler, std, src, shared);
            let o = Command::new(&exe)
                .arg(&model_path)
                .arg(&inputs_path)
                .output()
                .unwrap();
            let stdout = String::from_utf8_lossy(&o.stdout);
            assert!(
                o.status.success(),
                "{} failed:\n{}{}",
                exe.display(),
                stdout,
                String::from_utf8_lossy(&o.stderr)
            );
            let (body, last) = stdout.trim_end().rsplit_once('\n').unwrap();
            assert_eq!(
                format!("{body}\n"),
                expected,
                "{}: rewards differ from Rust",
                exe.display()
            );
            let c_ret: f64 = last.strip_prefix("return ").unwrap().parse().unwrap();
            assert_eq!(
                c_ret.to_bits(),
                ret.to_bits(),
                "{}: return {c_ret} vs {ret}",
                exe.display()
            );
        }
    }
}
