#!/usr/bin/python3
"""The PyTorch twin as docs/learning.md prints it, run on every committed weights file: the code
block of its section "The PyTorch twin" is extracted and executed as a reader would run it
(`load_weights("encoder.json")` in a folder where encoder.json is the file), so the page cannot
drift from the weights the project writes. For each file, load_state_dict (strict) must take it,
and h and every head must equal `driver infer`'s (1e-5) on windows of data/reduced/test1.h5.

A perceive net's file, with the labels' standardisation (label_mean, label_std), is made here
from the twin (none is committed) through `tools/convert_weights.py to-json`: the page's twin
loads it, and `driver infer` writes its head in the labels' units (attribute units "label") as
the twin's in_label_units gives them; files without those tensors are marked "standardised".

    docs_twin_test.py DRIVER
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import torch

root = Path(__file__).resolve().parents[2]
driver = sys.argv[1]
data = root / "data/reduced/test1.h5"
failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAIL: {what}")


def twin_code():
    text = (root / "docs/learning.md").read_text()
    section = text[text.index("### The PyTorch twin"):]
    section = section[:section.index("\n### ", 1)]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, f"docs/learning.md's twin section has {len(blocks)} python blocks"
    return blocks[0]


def committed(pattern):
    listed = subprocess.run(["git", "-C", str(root), "ls-files", pattern], capture_output=True,
                            text=True, check=True).stdout.split()
    return [root / p for p in listed]


def run_doc_twin(code, weights, tmp):
    """Executes the page's block in a folder where encoder.json is `weights`: its `net`."""
    here = tmp / "doc"
    shutil.rmtree(here, ignore_errors=True)
    here.mkdir()
    shutil.copy(weights, here / "encoder.json")
    cwd = os.getcwd()
    os.chdir(here)
    try:
        namespace = {}
        exec(compile(code, "docs/learning.md (The PyTorch twin)", "exec"), namespace)
    finally:
        os.chdir(cwd)
    return namespace["net"], namespace["meta"]


def infer(weights, out):
    r = subprocess.run([driver, "infer", "--weights", str(weights), "--data", str(data),
                        "--out", str(out), "--window", "100", "--stride", "100"],
                       capture_output=True, text=True)
    check(r.returncode == 0, f"driver infer {weights}: {r.stderr}")
    return r.returncode == 0


def compare(net, meta, weights, out, label_units):
    """h and every head of the page's twin against `driver infer`'s file `out`."""
    with h5py.File(out) as f, h5py.File(data) as d:
        starts = f["window_start"][:].astype(int)
        p = torch.tensor(np.stack([d["p"][s:s + 100] for s in starts]), dtype=torch.float32)
        with torch.no_grad():
            h = net(p)
        worst = float(np.max(np.abs(f["h"][:] - h.numpy())))
        check(worst < 1e-5, f"{weights.name}: h differs from driver infer's by {worst}")
        for head in meta["architecture"]["heads"]:
            name = head["name"]
            with torch.no_grad():
                y = net.in_label_units(getattr(net, name)(h)).numpy()
            dy = float(np.max(np.abs(f["heads/" + name][:] - y)))
            worst = max(worst, dy)
            check(dy < 1e-5 * (1 + float(np.max(np.abs(y)))),
                  f"{weights}: heads/{name} differs from driver infer's by {dy}")
            units = f["heads/" + name].attrs.get("units")
            check(units == label_units, f"{weights}: heads/{name} units {units!r}, "
                                        f"expected {label_units!r}")
    return len(starts), worst


code = twin_code()
files = (committed("data/pretrained/*/encoder*.json") + committed("data/perceive/**/*_seed*.json")
         + committed("data/rl/**/policy.json"))
check(len(committed("data/pretrained/*/encoder*.json")) >= 4, "the committed encoders were found")
check(len(committed("data/rl/**/policy.json")) >= 6, "the committed policies were found")

with tempfile.TemporaryDirectory() as tmp:
    tmp = Path(tmp)
    for weights in files:
        try:
            net, meta = run_doc_twin(code, weights, tmp)
        except Exception as e:  # noqa: BLE001 (what the reader would see)
            check(False, f"{weights.relative_to(root)}: the page's twin cannot load it: "
                         f"{type(e).__name__}: {e}")
            continue
        check("input_mean" in net.state_dict(), f"{weights.name}: input_mean in the state_dict")
        if infer(weights, tmp / "out.h5"):
            n, worst = compare(net, meta, weights, tmp / "out.h5", "standardised")
            print(f"{weights.relative_to(root)}: {n} windows, max |twin - infer| {worst:.2e}")

    # A perceive net with the labels' standardisation, made from the converter's twin (the one the
    # page prints) and written by to-json.
    sys.path.insert(0, str(root / "tools"))
    import convert_weights  # noqa: E402

    base, base_meta = convert_weights.load_perceptfoam(
        root / "data/pretrained/paper-selected/encoder.json")
    arch = dict(base_meta["architecture"])
    arch["heads"] = [{"name": "perception", "sizes": [16, 1], "activation": "relu"}]
    perceive = convert_weights.PerceptionNet(arch, 1)
    state = {k: v for k, v in base.state_dict().items() if not k.startswith("head")}
    missing, _ = perceive.load_state_dict(state, strict=False)
    check(all(k.startswith("perception.") or k.startswith("label_") for k in missing),
          f"encoder and GRU taken: {missing}")
    with torch.no_grad():
        perceive.label_mean.fill_(-0.35)
        perceive.label_std.fill_(0.08)
    meta = {k: v for k, v in base_meta.items() if k != "checksum"}
    meta["architecture"] = arch
    torch.save({"state_dict": perceive.state_dict(), "meta": meta}, tmp / "perceive.pt")
    r = subprocess.run([str(root / "tools/convert_weights.py"), "to-json", str(tmp / "perceive.pt"),
                        str(tmp / "perceive_seed1.json")], capture_output=True, text=True)
    check(r.returncode == 0, f"to-json of a perceive net: {r.stderr}")
    written = json.loads((tmp / "perceive_seed1.json").read_text())
    check(written.get("label_mean", {}).get("shape") == [1], "label_mean [1] in the file")
    net, meta = run_doc_twin(code, tmp / "perceive_seed1.json", tmp)
    check(float(net.label_std) == np.float32(0.08), "the page's twin took label_std")
    if infer(tmp / "perceive_seed1.json", tmp / "perceive.h5"):
        n, worst = compare(net, meta, tmp / "perceive_seed1.json", tmp / "perceive.h5", "label")
        with h5py.File(tmp / "perceive.h5") as f:
            y = f["heads/perception"][:]
            labels = json.loads(f["heads/perception"].attrs["label_standardisation"])
        check(labels["std"] == [np.float32(0.08).item()], f"label_standardisation {labels}")
        with torch.no_grad():  # de-standardised: not the head's own output
            raw = perceive.perception(net(torch.tensor(
                np.stack([h5py.File(data)["p"][s:s + 100] for s in range(0, 100 * n, 100)]),
                dtype=torch.float32))).numpy()
        check(float(np.max(np.abs(y - raw))) > 0.1, "infer's head is not the standardised output")
        print(f"perceive net with label_mean/label_std: {n} windows, max |twin - infer| "
              f"{worst:.2e}")

print("docs_twin: " + ("ok" if not failures else f"{len(failures)} failures"))
sys.exit(1 if failures else 0)
