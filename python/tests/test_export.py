"""`r4 export`: the ONNX graph against ONNX Runtime, the C array compiled into
a C program, the numpy weights against the model."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import r4
from conftest import ROOT, run, synthetic


@pytest.fixture(scope="module")
def models(tmp_path_factory, arm_model, arm_npz):
    """An ensemble with actions, a single-member state-only model, and an
    ensemble with White et al.'s activations (leaky ReLU, tanh output), each
    with the steps of its training data."""
    tmp = tmp_path_factory.mktemp("export")
    obs, act, ratings, lengths, _ = synthetic(n=40, d=6, seed=11)
    ds = r4.Dataset(obs, act, ratings, lengths)
    so = tmp / "state_only.r4"
    r4.train(ds, steps=20, hidden=[12, 7], ensemble=1, state_only=True, progress=False).save(so)
    leaky = tmp / "leaky_tanh.r4"
    r4.train(
        ds,
        steps=20,
        hidden=[12, 7],
        ensemble=2,
        loss="rbrl",
        activation="leaky-relu",
        output_activation="tanh",
        progress=False,
    ).save(leaky)
    soft = tmp / "softplus.r4"
    r4.train(ds, steps=20, hidden=[9], ensemble=2, output_activation="softplus", progress=False).save(soft)
    return {
        "ensemble": (arm_model, steps(r4.Dataset.load(arm_npz))),
        "state_only": (so, steps(ds)),
        "leaky_tanh": (leaky, steps(ds)),
        "softplus": (soft, steps(ds)),
    }


def steps(ds):
    """Every valid step of a dataset as rows (obs, act)."""
    a = ds.to_arrays()
    mask = np.arange(a["obs"].shape[1])[None, :] < a["lengths"][:, None]
    return a["obs"][mask], a["act"][mask]


@pytest.mark.parametrize("which", ["ensemble", "state_only", "leaky_tanh", "softplus"])
def test_onnx_matches_onnx_runtime(models, which, r4_bin, tmp_path):
    ort = pytest.importorskip("onnxruntime")  # installed by python/requirements-test.txt
    path, (obs, act) = models[which]
    out = tmp_path / "m.onnx"
    run([r4_bin, "export", "--model", path, "--format", "onnx", "--out", out])
    model = r4.Model.load(path)
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    feed = {"obs": obs} if model.info["state_only"] else {"obs": obs, "act": act}
    assert names == list(feed)
    assert sess.get_inputs()[0].shape[0] == "N"  # one dynamic batch dimension
    got = sess.run(["reward"], feed)[0]
    want = model.reward(obs, act if not model.info["state_only"] else None)
    assert got.shape == want.shape == (len(obs),)
    # The runtime sums products in its own order (and fuses multiply-adds):
    # within 1e-6 of r4, relative to max(1, |r|), on the training data's steps.
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert err.max() <= 1e-6, err.max()
    # One row works too (the batch dimension is dynamic).
    one = sess.run(["reward"], {k: v[:1] for k, v in feed.items()})[0]
    assert abs(one[0] - want[0]) <= 1e-6 * max(1.0, abs(want[0]))


@pytest.mark.parametrize("which", ["ensemble", "leaky_tanh", "softplus"])
def test_npz_weights_rebuild_the_model(models, which, r4_bin, tmp_path):
    path, (obs, act) = models[which]
    obs, act = obs[:300], act[:300]
    out = tmp_path / "w.npz"
    run([r4_bin, "export", "--model", path, "--format", "npz", "--out", out])
    w = np.load(out)
    model = r4.Model.load(path)
    z = (np.concatenate([obs, act], 1).astype(np.float64) - w["mean"]) * w["inv_std"]
    members = model.info["members"]
    layers = len(model.info["hidden"]) + 1
    total = 0.0
    for k in range(members):
        h = z
        for l in range(layers):
            h = h @ w[f"m{k}_w{l}"] + w[f"m{k}_b{l}"]
            if l + 1 < layers:
                h = np.maximum(h, 0) + w["negative_slope"] * np.minimum(h, 0)
        if w["tanh_output"] == 1:
            h = np.tanh(h)
        if w["softplus_output"] == 1:
            h = np.logaddexp(0.0, h)
        total = total + w["output_scale"] * h[:, 0]
    rebuilt = total / members + w["output_shift"]
    np.testing.assert_allclose(rebuilt, model.reward(obs, act), rtol=1e-5, atol=1e-5)
    assert float(w["gamma"]) == model.info["gamma"]


def test_c_array_compiles_and_loads(models, r4_bin, r4_lib, tmp_path):
    path, (obs, act) = models["ensemble"]
    obs, act = obs[5:6], act[5:6]
    header = tmp_path / "model_data.h"
    run([r4_bin, "export", "--model", path, "--format", "c-array", "--out", header, "--name", "reward_model"])
    text = header.read_text()
    assert "reward_model_len" in text
    model = r4.Model.load(path)
    prog = tmp_path / "main.c"
    fmt = lambda v: ", ".join(f"{x:.9g}f" for x in v)
    prog.write_text(f"""
#include <stdio.h>
#include "r4.h"
#include "model_data.h"
int main(void) {{
  struct r4_model *m = NULL;
  const float obs[] = {{{fmt(obs[0])}}};
  const float act[] = {{{fmt(act[0])}}};
  float r = 0.0f;
  if ((((size_t)reward_model) % 16) != 0) return 3;
  if (r4_model_from_bytes(reward_model, reward_model_len, &m) != R4_OK) return 1;
  if (r4_reward(m, obs, {obs.shape[1]}, act, {act.shape[1]}, &r) != R4_OK) return 2;
  printf("%.9g\\n", (double)r);
  r4_model_free(m);
  return 0;
}}
""")
    exe = tmp_path / "main"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{ROOT / 'include'}",
                    f"-I{tmp_path}", str(prog), f"-L{r4_lib.parent}", "-lr4", f"-Wl,-rpath,{r4_lib.parent}",
                    "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert np.float32(float(out)) == model.reward(obs[0], act[0])


def test_export_errors(models, r4_bin, tmp_path):
    p = subprocess.run([str(r4_bin), "export", "--model", str(models["ensemble"][0]), "--format", "c-array",
                        "--out", str(tmp_path / "x.h"), "--name", "9bad"], capture_output=True, text=True)
    assert p.returncode != 0 and "C identifier" in p.stderr
    assert not (tmp_path / "x.h").exists()
    bad = tmp_path / "bad.r4"
    bad.write_bytes(b"nope")
    p = subprocess.run([str(r4_bin), "export", "--model", str(bad), "--format", "onnx",
                        "--out", str(tmp_path / "x.onnx")], capture_output=True, text=True)
    assert p.returncode != 0 and not (tmp_path / "x.onnx").exists()
