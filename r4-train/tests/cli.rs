//! The `r4` command end to end: gen, train, inspect, eval, relabel, demo.
#![cfg(feature = "cli")]

#[path = "common/cli.rs"]
mod cli_util;
mod common;
use cli_util::{r4, r4_argv, r4_code};

/// A temporary folder holding `data.npz`: 40 rollouts of the built-in
/// reacher, seed 3, from `r4 gen`.
fn reacher_40() -> tempfile::TempDir {
    let tmp = common::tempdir();
    let (ok, out, err) = r4_argv(
        "gen --env reacher --n 40 --seed 3 --out {}",
        &[&tmp.path().join("data.npz").to_string_lossy()],
    );
    assert!(ok, "{out}{err}");
    tmp
}

#[test]
fn gen_train_inspect_eval_relabel() {
    let tmp = reacher_40();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    let (ok, out, err) = r4_argv(
        "train --data {} --test {} --out {} --steps 20 --batch 4 --hidden 8,8 --ensemble 2 --threads 2 --quiet",
        &[&s("data.npz"), &s("data.npz"), &s("m.r4")],
    );
    assert!(ok, "{out}{err}");
    assert!(out.contains("test:") && out.contains("wrote"), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("m.r4.report.json")).unwrap()).unwrap();
    assert_eq!(report["train"]["config"]["steps"], 20);
    assert!(report["final"]["test"]["pairwise_accuracy"].is_number());

    let (ok, out, _) = r4(&["inspect", &s("m.r4")]);
    assert!(
        ok && out.contains("12-8-8-1") && out.contains("2 member(s)"),
        "{out}"
    );
    let (ok, out, _) = r4(&["inspect", &s("m.r4"), "--json"]);
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(ok);
    assert_eq!(j["members"], 2);
    assert_eq!(j["train"]["steps"], 20);

    let (ok, out, err) = r4_argv(
        "eval --model {} --data {} --json --plot {}",
        &[&s("m.r4"), &s("data.npz"), &s("p.svg")],
    );
    assert!(ok, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["trajectories"], 40);
    assert!(
        std::fs::read_to_string(s("p.svg"))
            .unwrap()
            .contains("<svg")
    );

    let (ok, _, err) = r4_argv(
        "relabel --model {} --data {} --out {}",
        &[&s("m.r4"), &s("data.npz"), &s("r.npy")],
    );
    assert!(ok, "{err}");
    let bytes = std::fs::read(s("r.npy")).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[40, 50]);
    let v: Vec<f32> = npy.into_vec().unwrap();
    assert!(v.iter().all(|x| x.is_finite()) && v.iter().any(|&x| x != 0.0));

    // Clear errors for bad input.
    let (ok, _, err) = r4(&["train", "--data", &s("missing.npz"), "--out", &s("x.r4")]);
    assert!(!ok && err.contains("missing.npz"), "{err}");
    let (ok, _, err) = r4(&["inspect", &s("data.npz")]);
    assert!(!ok && err.contains("bad magic"), "{err}");
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --gamma 2 --quiet",
        &[&s("data.npz"), &s("x.r4")],
    );
    assert!(!ok && err.contains("gamma"), "{err}");
    // White et al.'s activations in a file with training notes (a version 4
    // file) that inspect, eval and relabel read like any other.
    let (ok, out, err) = r4_argv(
        "train --data {} --out {} --steps 10 --hidden 8 --activation leaky-relu --output-activation tanh --loss rbrl --ensemble 1 --quiet",
        &[&s("data.npz"), &s("leaky.r4")],
    );
    assert!(ok, "{out}{err}");
    let (ok, out, _) = r4(&["inspect", &s("leaky.r4")]);
    assert!(
        ok && out.contains("format version 4")
            && out.contains("(leaky-relu, tanh output)")
            && out.contains("loss        rbrl"),
        "{out}"
    );
    let (ok, out, err) = r4(&["eval", "--model", &s("leaky.r4"), "--data", &s("data.npz")]);
    assert!(ok && out.contains("tau"), "{out}{err}");
    // A softplus output, read the same way, with the reward's statistics
    // on the training data (every step of a softplus reward is positive).
    let (ok, out, err) = r4_argv(
        "train --data {} --out {} --steps 10 --hidden 8 --output-activation softplus --ensemble 1 --l2 0 --quiet",
        &[&s("data.npz"), &s("soft.r4")],
    );
    assert!(ok, "{out}{err}");
    let (ok, out, _) = r4(&["inspect", &s("soft.r4")]);
    assert!(
        ok && out.contains("format version 4")
            && out.contains("(relu, softplus output)")
            && out.contains("loss        rmse-bt")
            && out.contains("100.0% positive"),
        "{out}"
    );
    let (ok, out, err) = r4(&["eval", "--model", &s("soft.r4"), "--data", &s("data.npz")]);
    assert!(ok && out.contains("tau"), "{out}{err}");
    // A setting that means nothing is refused by its flag's name.
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --within-class predicted --quiet",
        &[&s("data.npz"), &s("x.r4")],
    );
    assert!(
        !ok && err.contains("--within-class") && err.contains("--per-class"),
        "{err}"
    );
}

#[test]
fn relabel_pads_with_zeros_past_each_length() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    let csv = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/example.csv");
    let (ok, out, err) = r4_argv(
        "train --data {} --out {} --steps 5 --batch 2 --hidden 4 --ensemble 1 --quiet",
        &[csv, &s("m.r4")],
    );
    assert!(ok, "{out}{err}");
    let (ok, _, err) = r4_argv(
        "relabel --model {} --data {} --out {}",
        &[&s("m.r4"), csv, &s("r.npy")],
    );
    assert!(ok, "{err}");
    let bytes = std::fs::read(s("r.npy")).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[3, 3]);
    let v: Vec<f32> = npy.into_vec().unwrap();
    // lengths 2, 3, 1
    assert_eq!(v[2], 0.0);
    assert!(v[..2].iter().all(|&x| x != 0.0));
    assert_eq!(&v[7..9], &[0.0, 0.0]);
}

#[test]
fn demo_runs_end_to_end() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let (ok, out, err) = r4_argv("demo --out {} --steps 20 --quiet", &[&d.to_string_lossy()]);
    assert!(ok, "{out}{err}");
    assert!(out.contains("agree bit for bit"), "{out}");
    for f in [
        "train.npz",
        "test.npz",
        "model.r4",
        "eval.svg",
        "report.json",
    ] {
        assert!(d.join(f).exists(), "{f} missing");
    }
}

#[test]
fn certify_text_json_and_model_membership() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    // Built-in arm data: the arm's reward is not linear in [s, a].
    let (ok, out, err) = r4(&["gen", "--n", "60", "--seed", "2", "--out", &s("arm.npz")]);
    assert!(ok, "{out}{err}");
    // Exit status: 0 FEASIBLE, 1 INFEASIBLE, 2 error; `--data` and the
    // positional form read the same file.
    let (code, out, err) = r4_code(&["certify", "--data", &s("arm.npz"), "--json"]);
    let j: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|_| panic!("{out}{err}"));
    for key in ["feasible", "margin", "w", "thresholds", "conflicts"] {
        assert!(j.get(key).is_some(), "missing {key}: {out}");
    }
    let feasible = j["feasible"].as_bool().unwrap();
    assert!(
        !feasible,
        "the arm's ratings are not linear in [s, a]: {out}"
    );
    assert_eq!(code, Some(1), "{err}");
    // Ratings that a linear reward gives (the class, plus a little, on
    // obs_0 at every step) are certified FEASIBLE, exit 0, with a margin.
    let mut csv = String::from("trajectory,rating,obs_0,obs_1,act_0\n");
    for i in 0..12 {
        for t in 0..3 {
            let (c, u) = (i % 3, ((i * 7 + t * 3) % 10) as f64 / 100.0);
            csv += &format!(
                "t{i},{c},{},{},{}\n",
                c as f64 + u,
                0.3 * t as f64,
                u - 0.05
            );
        }
    }
    std::fs::write(d.join("linear.csv"), csv).unwrap();
    let (lc, lout, lerr) = r4_code(&["certify", &s("linear.csv"), "--json"]);
    let lj: serde_json::Value =
        serde_json::from_str(&lout).unwrap_or_else(|_| panic!("{lout}{lerr}"));
    assert_eq!(
        (lc, lj["feasible"].as_bool()),
        (Some(0), Some(true)),
        "{lout}{lerr}"
    );
    assert!(lj["margin"].as_f64().unwrap() > 0.0, "{lout}");
    let (lc, lout, _) = r4_code(&["certify", &s("linear.csv")]);
    assert!(
        lc == Some(0) && lout.contains("FEASIBLE") && !lout.contains("INFEASIBLE"),
        "{lout}"
    );
    let (code2, out2, _) = r4_code(&["certify", &s("arm.npz"), "--json"]);
    assert_eq!(code2, code);
    let j2: serde_json::Value = serde_json::from_str(&out2).unwrap();
    assert_eq!(j2["feasible"], j["feasible"]);
    assert_eq!(r4_code(&["certify", "--data", "/no/such.npz"]).0, Some(2));
    let (code, _, _) = r4_code(&["certify", "--data", &s("arm.npz"), &s("arm.npz")]);
    assert_eq!(code, Some(2), "both forms at once is a usage error");
    // INFEASIBLE: no margin, and the conflicting ratings named.
    assert_eq!(j["margin"].as_f64().unwrap(), 0.0);
    let c = j["conflicts"].as_array().unwrap();
    assert!(!c.is_empty());
    for k in c {
        assert!(k["trajectory"].as_u64().unwrap() < 60);
        assert!(k["class"].is_u64() && k["weight"].is_f64());
    }
    assert!(j["soft"]["rest_feasible"].as_bool().unwrap());
    // A linear model trained on the same data, checked for membership.
    let (ok, out, err) = r4_argv(
        "train --data {} --out {} --linear --steps 30 --batch 8 --ensemble 1 --quiet",
        &[&s("arm.npz"), &s("lin.r4")],
    );
    assert!(ok, "{out}{err}");
    let (code, out, err) = r4_code(&["certify", &s("arm.npz"), "--model", &s("lin.r4"), "--json"]);
    assert!(matches!(code, Some(0 | 1)), "{out}{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let m = &j["membership"];
    assert!(m["violating_pairs"].as_u64().unwrap() <= m["total_pairs"].as_u64().unwrap());
    assert_eq!(
        m["w"].as_array().unwrap().len(),
        j["w"].as_array().unwrap().len()
    );
    // Text output names the verdict the JSON gives, and the exit status
    // follows it.
    let (code, out, err) = r4_code(&["certify", &s("arm.npz"), "--state-only", "--constant"]);
    let (_, json_out, _) = r4_code(&[
        "certify",
        &s("arm.npz"),
        "--state-only",
        "--constant",
        "--json",
    ]);
    let feasible = serde_json::from_str::<serde_json::Value>(&json_out).unwrap()["feasible"]
        .as_bool()
        .unwrap();
    assert_eq!(code, Some(if feasible { 0 } else { 1 }), "{out}{err}");
    assert!(!feasible, "{json_out}");
    assert!(out.contains("INFEASIBLE"), "{out}");
    assert!(out.contains("const"), "{out}");
    // An MLP model is refused with a clear message.
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 2 --batch 8 --hidden 4 --ensemble 1 --quiet",
        &[&s("arm.npz"), &s("mlp.r4")],
    );
    assert!(ok, "{err}");
    let (ok, _, err) = r4(&["certify", &s("arm.npz"), "--model", &s("mlp.r4")]);
    assert!(!ok && err.contains("hidden layer"), "{err}");
    // So is a linear model whose output passes through tanh.
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 2 --batch 8 --linear --output-activation tanh --ensemble 1 --quiet",
        &[&s("arm.npz"), &s("tanh.r4")],
    );
    assert!(ok, "{err}");
    let (ok, _, err) = r4(&["certify", &s("arm.npz"), "--model", &s("tanh.r4")]);
    assert!(!ok && err.contains("tanh"), "{err}");
    // Bad input: one class, bad gamma.
    let one = d.join("one.csv");
    std::fs::write(&one, "trajectory,rating,obs_0\na,0,0.5\nb,0,0.7\n").unwrap();
    let (ok, _, err) = r4(&["certify", &one.to_string_lossy()]);
    assert!(!ok && err.contains("at least 2 classes"), "{err}");
    let (ok, _, err) = r4(&["certify", &s("arm.npz"), "--gamma", "0"]);
    assert!(!ok && err.contains("gamma"), "{err}");
}

#[test]
fn baseline_losses_and_experiment_command() {
    let tmp = common::tempdir();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    let (ok, out, err) = r4(&["gen", "--n", "40", "--seed", "4", "--out", &s("arm.npz")]);
    assert!(ok, "{out}{err}");
    for loss in ["rbrl", "bt"] {
        let (ok, out, err) = r4_argv(
            "train --data {} --out {} --loss {} --steps 5 --batch 4 --hidden 8 --ensemble 1 --quiet",
            &[&s("arm.npz"), &s("m.r4"), loss],
        );
        assert!(ok, "{loss}: {out}{err}");
    }
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --loss hinge",
        &[&s("arm.npz"), &s("m.r4")],
    );
    assert!(!ok && err.contains("hinge"), "{err}");
    let (ok, out, err) = r4_argv(
        "experiment noise --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --values 0,0.5 --out {} --quiet",
        &[&s("exp")],
    );
    assert!(ok, "{out}{err}");
    assert!(out.contains("r4-pav") && out.contains("rbrl"), "{out}");
    for f in ["noise.csv", "noise_summary.csv", "noise.svg"] {
        assert!(d.join("exp").join(f).exists(), "{f} missing");
    }
    // Every baseline, as ensembles of two, and the move noise model.
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --ensemble 2 --out {} --quiet",
        &[&s("exp2")],
    );
    assert!(ok, "{out}{err}");
    for m in [
        "r4-pav",
        "r4-mini",
        "r4-sinkhorn",
        "r4-ot",
        "r4-logistic",
        "r4-bt",
        "r4-predicted",
        "r4-decay",
        "rbrl",
        "rbrl-fixed",
        "bt",
    ] {
        assert!(out.contains(m), "{m} missing: {out}");
    }
    // Only named: White et al.'s own network (30 times the cost of a run).
    assert!(!out.contains("rbrl-net"), "{out}");
    // Each run was kept on disk as it finished; the complete CSV replaced it.
    assert!(d.join("exp2").join("baselines.csv").exists());
    assert!(!d.join("exp2").join("baselines.partial.csv").exists());
    // A chosen subset, one of them with ε tuned on a validation split.
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --methods r4-ot-tuned,bt,rbrl-net,bt-l2-tuned --out {} --quiet",
        &[&s("exp4")],
    );
    assert!(ok, "{out}{err}");
    assert!(
        out.contains("r4-ot-tuned") && out.contains("bt") && out.contains("rbrl-net"),
        "{out}"
    );
    assert!(!out.contains("rbrl-fixed"), "{out}");
    let runs = std::fs::read_to_string(d.join("exp4").join("baselines.csv")).unwrap();
    let tuned = runs.lines().find(|l| l.contains("r4-ot-tuned")).unwrap();
    let eps: f64 = tuned.split(',').nth(6).unwrap().parse().unwrap();
    assert!([0.03, 0.1, 0.3, 1.0].contains(&eps), "{tuned}");
    assert_eq!(tuned.split(',').nth(7), Some(""), "{tuned}");
    let l2_tuned = runs.lines().find(|l| l.contains("bt-l2-tuned")).unwrap();
    let l2: f64 = l2_tuned.split(',').nth(7).unwrap().parse().unwrap();
    assert!([0.0, 1e-3, 1e-2, 1e-1].contains(&l2), "{l2_tuned}");
    // A run's own search is in the search CSV too: every candidate of it.
    let search = std::fs::read_to_string(d.join("exp4").join("baselines_search.csv")).unwrap();
    for (method, setting) in [("r4-ot-tuned", "eps"), ("bt-l2-tuned", "l2")] {
        let lines: Vec<&str> = search
            .lines()
            .filter(|l| l.contains(&format!(",{method},0,0,{setting},")))
            .collect();
        assert_eq!(lines.len(), 4, "{method}: {search}");
    }
    // --l2-grid replaces the default grid: with one candidate, it is the choice.
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --methods r4-pav-l2-tuned,bt-l2-pooled --l2-grid 0.7 --out {}",
        &[&s("exp6")],
    );
    assert!(ok, "{out}{err}");
    // The pooled search reports each validation training and its choice
    // before the runs.
    let search = err.find("r4: search [1/1] arm bt-l2-pooled x=0 seed 0: λ = 0.7");
    let chose = err.find("r4: arm bt-l2-pooled x=0: chose λ = 0.7");
    let first_run = err.find("[1/2] arm");
    assert!(
        search < chose && chose < first_run && search.is_some(),
        "{err}"
    );
    let runs = std::fs::read_to_string(d.join("exp6").join("baselines.csv")).unwrap();
    for method in ["r4-pav-l2-tuned", "bt-l2-pooled"] {
        let row = runs.lines().find(|l| l.contains(method)).unwrap();
        assert_eq!(row.split(',').nth(7), Some("0.7"), "{row}");
    }
    // Every validation score of a pooled search is kept in the search CSV,
    // and the choice in the runs CSV is the candidate with the best mean.
    assert!(!d.join("exp2").join("baselines_search.csv").exists());
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 2 --methods bt-l2-pooled --l2-grid 0.01,0.7 --out {} --quiet",
        &[&s("exp7")],
    );
    assert!(ok && out.contains("baselines_search.csv"), "{out}{err}");
    let search = std::fs::read_to_string(d.join("exp7").join("baselines_search.csv")).unwrap();
    let mut lines = search.lines();
    assert_eq!(
        lines.next(),
        Some("experiment,task,method,x,seed,setting,value,accuracy,output")
    );
    let scores: Vec<(u64, f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(&f[..4], ["baselines", "arm", "bt-l2-pooled", "0"], "{l}");
            assert_eq!((f[5], f[8]), ("l2", ""), "{l}");
            (
                f[4].parse().unwrap(),
                f[6].parse().unwrap(),
                f[7].parse().unwrap(),
            )
        })
        .collect();
    let mut seen: Vec<(u64, f64)> = scores.iter().map(|&(s, v, _)| (s, v)).collect();
    seen.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(seen, [(0, 0.01), (0, 0.7), (1, 0.01), (1, 0.7)], "{search}");
    let total = |v: f64| -> f64 { scores.iter().filter(|s| s.1 == v).map(|s| s.2).sum() };
    let best = if total(0.7) > total(0.01) {
        "0.7"
    } else {
        "0.01"
    };
    let runs = std::fs::read_to_string(d.join("exp7").join("baselines.csv")).unwrap();
    for row in runs.lines().skip(1) {
        assert_eq!(row.split(',').nth(7), Some(best), "{row}\n{search}");
    }
    // A -joint method chooses the output with λ per task, from every seed's
    // split: the search CSV names each candidate's output, and every run
    // trains with the pair of the best mean.
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 2 --methods bt-joint --l2-grid 0.01,0.7 --out {}",
        &[&s("exp12")],
    );
    assert!(ok, "{out}{err}");
    assert!(
        err.contains("8 trainings on validation splits") && err.contains("output, λ = "),
        "{err}"
    );
    let search = std::fs::read_to_string(d.join("exp12").join("baselines_search.csv")).unwrap();
    let mut total: Vec<((String, String), f64)> = Vec::new();
    for l in search.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(&f[..3], ["baselines", "arm", "bt-joint"], "{l}");
        let key = (f[8].to_string(), f[6].to_string());
        let acc: f64 = f[7].parse().unwrap();
        match total.iter_mut().find(|(k, _)| *k == key) {
            Some((_, t)) => *t += acc,
            None => total.push((key, acc)),
        }
    }
    let keys: Vec<(&str, &str)> = total
        .iter()
        .map(|((o, l), _)| (o.as_str(), l.as_str()))
        .collect();
    assert_eq!(
        keys,
        [
            ("linear", "0.01"),
            ("linear", "0.7"),
            ("softplus", "0.01"),
            ("softplus", "0.7")
        ],
        "{search}"
    );
    let mut best = &total[0];
    for t in &total[1..] {
        if t.1 > best.1 {
            best = t;
        }
    }
    let runs = std::fs::read_to_string(d.join("exp12").join("baselines.csv")).unwrap();
    let rows: Vec<&str> = runs.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{runs}");
    for row in rows {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(
            (f[10], f[7]),
            (best.0.0.as_str(), best.0.1.as_str()),
            "{row}\n{search}"
        );
    }
    assert!(
        err.contains(&format!(
            "r4: arm bt-joint x=0: chose {} output, λ = {}",
            best.0.0, best.0.1
        )),
        "{err}"
    );
    // Each finished run names the pair it trained with.
    assert!(
        err.contains(&format!("at {} output, λ = {} (", best.0.0, best.0.1)),
        "{err}"
    );
    // A fixed --l2 trains every method with it, under a name of its own.
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --methods bt --l2 0.01 --out {} --quiet",
        &[&s("exp8")],
    );
    assert!(ok, "{out}{err}");
    let runs = std::fs::read_to_string(d.join("exp8").join("baselines.csv")).unwrap();
    assert!(
        runs.lines().nth(1).unwrap().contains(",bt-l2=0.01,"),
        "{runs}"
    );
    // --output-activation renames the methods it changes, not RbRL's own
    // network (tanh).
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --methods bt,rbrl-net --output-activation softplus --out {} --quiet",
        &[&s("exp9")],
    );
    assert!(ok, "{out}{err}");
    let soft = std::fs::read_to_string(d.join("exp9").join("baselines.csv")).unwrap();
    let methods: Vec<&str> = soft
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(2))
        .collect();
    assert_eq!(methods, ["bt-softplus", "rbrl-net"], "{soft}");
    // --first-seed 1 --seeds 1 makes the seed-1 row of a two-seed run.
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 2 --methods bt,r4-bt --out {} --quiet",
        &[&s("exp10")],
    );
    assert!(ok, "{out}{err}");
    let (ok, out, err) = r4_argv(
        "experiment baselines --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --first-seed 1 --methods bt,r4-bt --out {} --quiet",
        &[&s("exp11")],
    );
    assert!(ok, "{out}{err}");
    // Every column but the times (wall and CPU) and the output, the last
    // three.
    let rows = |dir: &str| -> Vec<String> {
        std::fs::read_to_string(d.join(dir).join("baselines.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.rsplitn(4, ',').nth(3).unwrap().to_string())
            .collect()
    };
    let (whole, part) = (rows("exp10"), rows("exp11"));
    assert_eq!(part.len(), 2, "{part:?}");
    for row in &part {
        assert_eq!(row.split(',').nth(4), Some("1"), "{row}");
        assert!(whole.contains(row), "{row} not in {whole:?}");
    }
    for (args, says) in [
        (&["--l2", "-1"][..], "--l2 must"),
        (&["--seeds", "0"][..], "--seeds must"),
        (
            &["--first-seed", "18446744073709551615", "--seeds", "2"][..],
            "runs past",
        ),
        (
            &["--l2", "0.1", "--methods", "r4-pav-l2-tuned"][..],
            "drop --l2",
        ),
        // It would change nothing: no method searches.
        (
            &["--search-members", "1", "--methods", "bt,r4-pav"][..],
            "none of the methods is tuned",
        ),
        (
            &["--search-members", "0", "--methods", "bt-l2-pooled"][..],
            "--search-members must",
        ),
        (&["--l2", "0.1", "--methods", "bt-joint"][..], "drop --l2"),
        (
            &["--methods", "bt-joint", "--output-activation", "softplus"][..],
            "chooses its own output activation",
        ),
        (
            &["--methods", "rbrl-net-joint"][..],
            "its own output activation (tanh)",
        ),
        (
            &["--methods", "bt-l2-pooled", "--output-choose", "linear"][..],
            "none is named",
        ),
        (
            &[
                "--methods",
                "bt-joint",
                "--output-choose",
                "softplus,softplus",
            ][..],
            "lists an output twice",
        ),
    ] {
        let out_dir = s("exp9");
        let mut all = vec!["experiment", "baselines", "--out", &out_dir];
        all.extend_from_slice(args);
        let (ok, _, err) = r4(&all);
        assert!(!ok && err.contains(says), "{args:?}: {err}");
    }
    for bad in ["-1", "nan", "inf", "0,-0.1"] {
        let (ok, _, err) = r4_argv(
            "experiment baselines --l2-grid {} --out {}",
            &[bad, &s("exp7")],
        );
        assert!(!ok && err.contains("--l2-grid"), "{bad}: {err}");
    }
    for (bad, says) in [
        ("bt-tuned", "no soft-rank"),
        ("hinge", "unknown method"),
        ("hinge-l2-tuned", "unknown method"),
    ] {
        let (ok, _, err) = r4_argv(
            "experiment baselines --methods {} --out {}",
            &[bad, &s("exp5")],
        );
        assert!(!ok && err.contains(says), "{bad}: {err}");
    }
    let (ok, out, err) = r4_argv(
        "experiment noise --arm-trajectories 40 --steps 5 --batch 4 --seeds 1 --values 0.5 --noise-model move --out {} --quiet",
        &[&s("exp3")],
    );
    assert!(ok, "{out}{err}");
    let (ok, _, err) = r4(&["experiment", "noise", "--values", "1.5", "--out", &s("exp")]);
    assert!(!ok && err.contains("[0, 1]"), "{err}");
    let (ok, _, err) = r4(&["experiment", "baselines", "--no-arm", "--out", &s("exp")]);
    assert!(!ok && err.contains("no tasks"), "{err}");
}

#[test]
fn progress_off_a_terminal_is_plain_lines() {
    let tmp = common::tempdir();
    let s = |p: &str| tmp.path().join(p).to_string_lossy().into_owned();
    let (ok, _, err) = r4(&["gen", "--n", "24", "--out", &s("d.npz")]);
    assert!(ok, "{err}");
    // stderr is a pipe here: lines every 5%, with elapsed time and ETA.
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 40 --hidden 4 --ensemble 3 --eval-every 10 --threads 2",
        &[&s("d.npz"), &s("m.r4")],
    );
    assert!(ok, "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("r4: training"))
        .collect();
    assert_eq!(lines.len(), 20, "{err}");
    assert!(
        lines[19].contains("100% (120/120 steps; members: 3 done"),
        "{err}"
    );
    assert!(lines.iter().all(|l| l.contains("elapsed, ETA")), "{err}");
    // The default search before it (λ alone, with a linear output: the
    // arm's rollouts all have one length, as a line says): one count of its
    // 4 single-member trainings' steps (half of --steps each, no halving
    // with two candidates), beside its 4 scores.
    assert!(
        err.contains("r4: output not chosen: every trajectory has 50 steps"),
        "{err}"
    );
    let search: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("r4: choosing λ ") && l.contains("% ("))
        .collect();
    assert_eq!(search.len(), 20, "{err}");
    assert!(search[19].contains("100% (80/80 steps)"), "{err}");
    assert_eq!(
        err.matches("validation pairwise accuracy").count(),
        4,
        "{err}"
    );
    assert!(!err.contains('\r') && !err.contains('\x1b'), "{err:?}");
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 5 --hidden 4 --quiet",
        &[&s("d.npz"), &s("q.r4")],
    );
    assert!(ok && err.is_empty(), "{err}");
}

#[test]
fn eval_pictures_have_a_legend_and_the_metrics_as_svg_or_png() {
    let tmp = common::tempdir();
    let s = |p: &str| tmp.path().join(p).to_string_lossy().into_owned();
    assert!(r4(&["gen", "--n", "30", "--classes", "3", "--out", &s("d.npz")]).0);
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 10 --hidden 4 --quiet",
        &[&s("d.npz"), &s("m.r4")],
    );
    assert!(ok, "{err}");
    let (ok, out, err) = r4(&["eval", "--model", &s("m.r4"), "--data", &s("d.npz")]);
    assert!(ok, "{err}");
    assert!(out.contains("m.r4.eval.svg"), "{out}");
    let svg = std::fs::read_to_string(s("m.r4.eval.svg")).unwrap();
    for needle in ["class 0 (", "class 2 (", "pairwise accuracy", "TAC (tau-b)"] {
        assert!(svg.contains(needle), "{needle} missing from the SVG");
    }
    // PNG by flag (default name) or by the --plot extension.
    let (ok, out, err) = r4_argv(
        "eval --model {} --data {} --format png",
        &[&s("m.r4"), &s("d.npz")],
    );
    assert!(ok && out.contains("m.r4.eval.png"), "{out}{err}");
    let (ok, _, err) = r4_argv(
        "eval --model {} --data {} --plot {}",
        &[&s("m.r4"), &s("d.npz"), &s("p.png")],
    );
    assert!(ok, "{err}");
    for p in ["m.r4.eval.png", "p.png"] {
        let bytes = std::fs::read(s(p)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{p}");
        // Width and height from the IHDR chunk: two panels side by side.
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((w, h), (1120, 440), "{p}");
    }
}

#[test]
fn relabel_fast_stays_within_its_bound_and_reports_its_times() {
    let tmp = common::tempdir();
    let s = |p: &str| tmp.path().join(p).to_string_lossy().into_owned();
    assert!(r4(&["gen", "--n", "30", "--out", &s("d.npz")]).0);
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 10 --hidden 16,16 --quiet",
        &[&s("d.npz"), &s("m.r4")],
    );
    assert!(ok, "{err}");
    let read = |p: &str| -> Vec<f32> {
        let bytes = std::fs::read(s(p)).unwrap();
        npyz::NpyFile::new(&bytes[..]).unwrap().into_vec().unwrap()
    };
    let (ok, out, err) = r4_argv(
        "relabel --model {} --data {} --out {}",
        &[&s("m.r4"), &s("d.npz"), &s("e.npy")],
    );
    assert!(ok, "{err}");
    assert!(out.contains("times: load") && out.contains("save"), "{out}");
    let (ok, out, err) = r4_argv(
        "relabel --model {} --data {} --out {} --fast --threads 1",
        &[&s("m.r4"), &s("d.npz"), &s("f.npy")],
    );
    assert!(ok && out.contains("fast"), "{out}{err}");
    let (e, f) = (read("e.npy"), read("f.npy"));
    assert_eq!(e.len(), f.len());
    let worst = e
        .iter()
        .zip(&f)
        .map(|(a, b)| (a - b).abs() / a.abs().max(1.0))
        .fold(0.0f32, f32::max);
    assert!(worst <= 1e-5, "{worst}");
}

#[test]
fn train_chooses_l2_on_a_validation_split() {
    let tmp = reacher_40();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    let train_members = |members: &str, extra: &[&str], model: &str| {
        let mut args = vec![
            "train",
            "--data",
            &s("data.npz"),
            "--steps",
            "10",
            "--batch",
            "4",
            "--hidden",
            "8",
            "--ensemble",
            members,
            "--quiet",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        args.extend(["--out".into(), s(model)]);
        args.extend(extra.iter().map(|a| a.to_string()));
        // Every candidate scored at the full validation budget (no halving;
        // tests/halving.rs checks what halving keeps).
        if !extra.contains(&"--l2") {
            args.extend(["--l2-keep".into(), "0".into()]);
        }
        r4(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let train = |extra: &[&str], model: &str| train_members("1", extra, model);
    // The grid below on one split, with this many members a validation training.
    let one_split = |members: &'static str| {
        [
            "--l2-choose",
            "0,0.5,2",
            "--l2-splits",
            "1",
            "--l2-members",
            members,
        ]
    };
    let (ok, out, err) = train(&["--l2-choose", "0,0.5,2", "--l2-splits", "1"], "m.r4");
    assert!(ok && out.contains("chose λ = "), "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("m.r4.report.json")).unwrap()).unwrap();
    let c = &report["l2_choice"];
    assert_eq!(c["grid"], serde_json::json!([0.0, 0.5, 2.0]));
    let acc: Vec<f64> = c["validation_accuracy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(acc.len(), 3);
    // The first of the best scores wins, and the model trains with it.
    let best = acc.iter().cloned().fold(f64::MIN, f64::max);
    let first = acc.iter().position(|&a| a == best).unwrap();
    let chosen = c["chosen"].as_f64().unwrap();
    assert_eq!(chosen, [0.0, 0.5, 2.0][first], "{c}");
    assert_eq!(report["train"]["config"]["l2"].as_f64(), Some(chosen));
    // The same model bit for bit as training with that λ by hand: the search
    // leaves the final training untouched.
    let (ok, out, err) = train(&["--l2", &chosen.to_string()], "by_hand.r4");
    assert!(ok, "{out}{err}");
    assert_eq!(
        std::fs::read(s("m.r4")).unwrap(),
        std::fs::read(s("by_hand.r4")).unwrap()
    );
    // Several splits: the choice is on the mean over them, the report says
    // how many, and the model is again the one `--l2 <chosen>` trains.
    let (ok, out, err) = train(&["--l2-choose", "0,0.5,2", "--l2-splits", "2"], "k2.r4");
    assert!(
        ok && out.contains("mean validation pairwise accuracy"),
        "{out}{err}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("k2.r4.report.json")).unwrap()).unwrap();
    let c2 = &report["l2_choice"];
    assert_eq!(
        (c2["splits"].as_u64(), c["splits"].as_u64()),
        (Some(2), Some(1))
    );
    let acc2: Vec<f64> = c2["validation_accuracy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let best2 = acc2.iter().cloned().fold(f64::MIN, f64::max);
    let chosen2 = [0.0, 0.5, 2.0][acc2.iter().position(|&a| a == best2).unwrap()];
    assert_eq!(c2["chosen"].as_f64(), Some(chosen2), "{c2}");
    let (ok, out, err) = train(&["--l2", &chosen2.to_string()], "by_hand2.r4");
    assert!(ok, "{out}{err}");
    assert_eq!(
        std::fs::read(s("k2.r4")).unwrap(),
        std::fs::read(s("by_hand2.r4")).unwrap()
    );
    // A 2-member model whose λ is chosen on single models: the search is the
    // 1-member search above, score for score, and the model is the one
    // `--ensemble 2 --l2 <chosen>` trains.
    let (ok, out, err) = train_members("2", &one_split("1"), "m2.r4");
    assert!(ok, "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("m2.r4.report.json")).unwrap()).unwrap();
    let c1 = &report["l2_choice"];
    assert_eq!(c1["validation_accuracy"], c["validation_accuracy"]);
    assert_eq!(
        (c1["members"].as_u64(), c["members"].as_u64()),
        (Some(1), Some(1))
    );
    assert_eq!(report["train"]["config"]["ensemble"].as_u64(), Some(2));
    let (ok, out, err) = train_members("2", &["--l2", &chosen.to_string()], "by_hand_m2.r4");
    assert!(ok, "{out}{err}");
    assert_eq!(
        std::fs::read(s("m2.r4")).unwrap(),
        std::fs::read(s("by_hand_m2.r4")).unwrap()
    );
    // Without --l2-members or --l2-splits the search trains single members
    // on two splits; --l2-members 2 trains as many members as the model.
    let (ok, out, err) = train_members("2", &["--l2-choose", "0,0.5,2"], "m2one.r4");
    assert!(ok, "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("m2one.r4.report.json")).unwrap()).unwrap();
    let c5 = &report["l2_choice"];
    assert_eq!(
        (c5["members"].as_u64(), c5["splits"].as_u64()),
        (Some(1), Some(2))
    );
    let (ok, out, err) = train_members("2", &one_split("2"), "m2all.r4");
    assert!(ok, "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("m2all.r4.report.json")).unwrap()).unwrap();
    assert_eq!(report["l2_choice"]["members"].as_u64(), Some(2));
    for (extra, says) in [
        (
            &["--l2-choose", "0,1", "--l2-splits", "0"][..],
            "--l2-splits",
        ),
        (
            &["--l2-members", "1", "--l2", "0"][..],
            "cannot be used with",
        ),
        (
            &["--l2-choose", "0,1", "--l2-members", "0"][..],
            "--l2-members",
        ),
        (
            &["--l2-choose", "0,1", "--l2-members", "257"][..],
            "--l2-members",
        ),
        (
            &["--l2-splits", "2", "--l2", "0.1"][..],
            "cannot be used with",
        ),
        (&["--l2-choose", "0,-1"][..], "--l2-choose"),
        (&["--l2-choose", "nan"][..], "--l2-choose"),
        (
            &["--l2-choose", "0", "--l2", "0.1"][..],
            "cannot be used with",
        ),
    ] {
        let (ok, _, err) = train(extra, "bad.r4");
        assert!(!ok && err.contains(says), "{extra:?}: {err}");
    }
    assert!(!d.join("bad.r4").exists());
    // Too few ratings per class to hold any out: refused, no model.
    let (ok, out, err) = r4_argv(
        "gen --env reacher --n 5 --seed 3 --out {}",
        &[&s("tiny.npz")],
    );
    assert!(ok, "{out}{err}");
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 5 --batch 4 --l2-choose 0,0.5 --quiet",
        &[&s("tiny.npz"), &s("tiny.r4")],
    );
    assert!(!ok && err.contains("too few ratings"), "{err}");
    assert!(!d.join("tiny.r4").exists());
    // The default search, on the same data, trains with its fallback λ and
    // says so, on stderr and in the report.
    let (ok, out, err) = r4_argv(
        "train --data {} --out {} --steps 5 --batch 4 --quiet",
        &[&s("tiny.npz"), &s("tiny.r4")],
    );
    assert!(
        ok && err.contains("λ not chosen") && err.contains("λ = 0.01"),
        "{out}{err}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("tiny.r4.report.json")).unwrap()).unwrap();
    assert_eq!(report["l2_choice"]["chosen"].as_f64(), Some(0.01));
    assert!(
        report["l2_choice"]["skipped"]
            .as_str()
            .unwrap()
            .contains("too few ratings")
    );
    // λ is one f64 from the flag to the report (the optimiser narrows it).
    assert_eq!(report["train"]["config"]["l2"].as_f64(), Some(0.01));
}

#[test]
fn train_defaults_to_r4_plus_bt_with_a_chosen_l2() {
    let tmp = reacher_40();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    let base = "--steps 10 --batch 4 --hidden 8 --ensemble 2 --quiet";
    let (ok, out, err) = r4_argv(
        &format!("train --data {{}} --out {{}} {base}"),
        &[&s("data.npz"), &s("d.r4")],
    );
    assert!(ok && out.contains("chose λ = "), "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("d.r4.report.json")).unwrap()).unwrap();
    let c = &report["l2_choice"];
    assert_eq!(c["grid"], serde_json::json!([0.01, 0.1]), "{c}");
    assert_eq!(
        (c["splits"].as_u64(), c["members"].as_u64()),
        (Some(2), Some(1))
    );
    assert_eq!(c["validation_accuracy"].as_array().unwrap().len(), 2);
    // The arm's rollouts all have one length: the output stays linear, and
    // the report and stderr say why.
    assert_eq!(c["outputs"], serde_json::json!(["linear"]), "{c}");
    assert_eq!(
        c["outputs_dropped"]["outputs"],
        serde_json::json!(["softplus"])
    );
    assert_eq!(c["outputs_dropped"]["trajectory_length"].as_u64(), Some(50));
    assert!(!err.contains("output not chosen"), "--quiet: {err}");
    assert_eq!(report["train"]["config"]["loss"], "rmse-bt");
    let output = c["chosen_output"].as_str().unwrap();
    assert_eq!(report["train"]["config"]["output_activation"], output);
    // The same search spelled out, and the chosen pair by hand, give this model.
    let chosen = c["chosen"].as_f64().unwrap();
    for (extra, name) in [
        (
            "--loss rmse-bt --l2-choose 0.01,0.1 --l2-splits 5 --l2-members 1 --output-choose linear".to_string(),
            "spelled.r4",
        ),
        (
            format!("--loss rmse-bt --l2 {chosen} --output-activation {output}"),
            "by_hand.r4",
        ),
    ] {
        let (ok, out, err) = r4_argv(
            &format!("train --data {{}} --out {{}} {base} {extra}"),
            &[&s("data.npz"), &s(name)],
        );
        assert!(ok, "{extra}: {out}{err}");
        assert_eq!(
            std::fs::read(s("d.r4")).unwrap(),
            std::fs::read(s(name)).unwrap(),
            "{extra}"
        );
    }
    // The summary says how decisive the search was, how long it took, and
    // the flags that train the same model without it.
    let lead = c["runner_up"]["lead"].as_f64().unwrap();
    assert!(lead >= 0.0, "{c}");
    assert!(out.contains(&format!("{lead:.4} ahead of ")), "{out}");
    assert!(report["search_seconds"].as_f64().unwrap() > 0.0);
    let flags = out
        .split("without it: ")
        .nth(1)
        .and_then(|t| t.split(')').next())
        .unwrap_or_else(|| panic!("no flags in {out}"));
    assert_eq!(flags, format!("--l2 {chosen} --output-activation {output}"));
    // Outputs listed with --output-choose are scored on any data.
    let (ok, out, err) = r4_argv(
        &format!("train --data {{}} --out {{}} {base} --output-choose linear,softplus"),
        &[&s("data.npz"), &s("both.r4")],
    );
    assert!(ok, "{out}{err}");
    let both: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("both.r4.report.json")).unwrap()).unwrap();
    let cb = &both["l2_choice"];
    assert_eq!(
        cb["outputs"],
        serde_json::json!(["linear", "softplus"]),
        "{cb}"
    );
    assert!(cb["outputs_dropped"].is_null(), "{cb}");
    assert_eq!(
        cb["validation_accuracy_by_output"]
            .as_object()
            .map(|o| o.len()),
        Some(2)
    );
    // --l2-splits and --l2-members alone change the default search only.
    let (ok, out, err) = r4_argv(
        &format!("train --data {{}} --out {{}} {base} --l2-splits 1 --l2-members 2"),
        &[&s("data.npz"), &s("one.r4")],
    );
    assert!(ok, "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("one.r4.report.json")).unwrap()).unwrap();
    let c1 = &report["l2_choice"];
    assert_eq!(c1["grid"], serde_json::json!([0.01, 0.1]), "{c1}");
    assert_eq!(
        (c1["splits"].as_u64(), c1["members"].as_u64()),
        (Some(1), Some(2))
    );
    // `--l2 0 --loss rmse` is the paper's rMSE with no search.
    let (ok, out, err) = r4_argv(
        &format!("train --data {{}} --out {{}} {base} --loss rmse --l2 0"),
        &[&s("data.npz"), &s("paper.r4")],
    );
    assert!(ok && !out.contains("chose λ"), "{out}{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("paper.r4.report.json")).unwrap()).unwrap();
    assert!(report.get("l2_choice").is_none());
    assert_eq!(report["train"]["config"]["loss"], "rmse");
    assert_eq!(report["train"]["config"]["output_activation"], "linear");
    // A given output, or a linear reward, leaves the output out of the
    // default search: λ alone, linear for --linear (the certificate's class).
    for (extra, output) in [
        ("--hidden 8 --output-activation softplus", "softplus"),
        ("--linear", "linear"),
    ] {
        let (ok, out, err) = r4_argv(
            &format!(
                "train --data {{}} --out {{}} --steps 10 --batch 4 --ensemble 2 --quiet --l2-splits 1 {extra}"
            ),
            &[&s("data.npz"), &s("fixed.r4")],
        );
        assert!(ok, "{extra}: {out}{err}");
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(s("fixed.r4.report.json")).unwrap())
                .unwrap();
        let c = &report["l2_choice"];
        assert!(c.get("outputs").is_none(), "{extra}: {c}");
        assert_eq!(
            report["train"]["config"]["output_activation"], output,
            "{extra}"
        );
    }
}

#[test]
fn train_chooses_the_output_with_l2_when_asked() {
    let tmp = reacher_40();
    let d = tmp.path();
    let s = |p: &str| d.join(p).to_string_lossy().into_owned();
    let base = "--steps 10 --batch 4 --hidden 8 --ensemble 1 --l2-splits 2";
    let (ok, out, err) = r4_argv(
        &format!("train --data {{}} --out {{}} {base} --output-choose linear,softplus"),
        &[&s("data.npz"), &s("j.r4")],
    );
    assert!(
        ok && out.contains("chose λ = ") && out.contains(" output ("),
        "{out}{err}"
    );
    // Every (output, λ) pair on every split, each line naming its output.
    assert!(
        err.contains("linear output, λ = 0.01") && err.contains("softplus output, λ = 0.1"),
        "{err}"
    );
    assert!(err.contains("8 trainings"), "{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s("j.r4.report.json")).unwrap()).unwrap();
    let c = &report["l2_choice"];
    assert_eq!(
        c["outputs"],
        serde_json::json!(["linear", "softplus"]),
        "{c}"
    );
    let by = c["validation_accuracy_by_output"].as_object().unwrap();
    let rows: Vec<Vec<f64>> = ["linear", "softplus"]
        .iter()
        .map(|o| {
            by[*o]
                .as_array()
                .unwrap()
                .iter()
                // null: dropped by the search's first rung (halving).
                .map(|v| v.as_f64().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert!(rows.iter().all(|r| r.len() == 2), "{c}");
    let scored = rows.iter().flatten().filter(|a| !a.is_nan()).count();
    assert_eq!(scored, 2, "the two candidates halving keeps: {c}");
    // The best pair, linear first and then the smaller λ of equals.
    let mut best = (0, 0, f64::MIN);
    for (o, row) in rows.iter().enumerate() {
        for (l, &a) in row.iter().enumerate() {
            if !a.is_nan() && a > best.2 {
                best = (o, l, a);
            }
        }
    }
    let (output, l2) = (["linear", "softplus"][best.0], [0.01, 0.1][best.1]);
    assert_eq!(
        (c["chosen_output"].as_str(), c["chosen"].as_f64()),
        (Some(output), Some(l2)),
        "{c}"
    );
    assert_eq!(c["validation_accuracy"], serde_json::json!(rows[best.0]));
    assert_eq!(report["train"]["config"]["output_activation"], output);
    // The model is the one the chosen pair trains by hand.
    let (ok, out, err) = r4_argv(
        &format!(
            "train --data {{}} --out {{}} --steps 10 --batch 4 --hidden 8 --ensemble 1 --l2 {l2} --output-activation {output} --quiet"
        ),
        &[&s("data.npz"), &s("by_hand.r4")],
    );
    assert!(ok, "{out}{err}");
    assert_eq!(
        std::fs::read(s("j.r4")).unwrap(),
        std::fs::read(s("by_hand.r4")).unwrap()
    );
    for (extra, says) in [
        ("--output-choose linear,linear", "twice"),
        (
            "--output-choose softplus --output-activation linear",
            "cannot be used with",
        ),
        ("--output-choose softplus --l2 0", "cannot be used with"),
        ("--output-choose cubic", "invalid value"),
    ] {
        let (ok, _, err) = r4_argv(
            &format!("train --data {{}} --out {{}} {base} {extra} --quiet"),
            &[&s("data.npz"), &s("bad.r4")],
        );
        assert!(!ok && err.contains(says), "{extra}: {err}");
    }
    assert!(!d.join("bad.r4").exists());
}
