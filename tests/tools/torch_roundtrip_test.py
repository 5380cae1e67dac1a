#!/usr/bin/env python3
"""Weights a PyTorch user can round-trip (Debian's python3-torch): a committed weights file ->
the twin (tools/convert_weights.py) -> edited in torch, the standardisation included -> a plain
torch.save(state_dict) -> JSON (--like) -> the C++ network (`driver infer`), whose h and head
outputs equal torch's to 1e-6; a JSON edited by hand with its old checksum is refused with the way
out, and loads after `driver restamp-weights`.

    torch_roundtrip_test.py DRIVER
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import torch

root = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(root / "tools"))
import convert_weights  # noqa: E402

driver = sys.argv[1]
weights = root / "data/pretrained/reduced-h10/encoder.json"  # a file of before the tensors
data = root / "data/reduced/test1.h5"
failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAIL: {what}")


def infer(weights_file, out):
    return subprocess.run([driver, "infer", "--weights", str(weights_file), "--data", str(data),
                           "--out", str(out), "--window", "100", "--stride", "100"],
                          capture_output=True, text=True)


with tempfile.TemporaryDirectory() as tmp:
    tmp = Path(tmp)
    net, meta = convert_weights.load_perceptfoam(weights)
    with torch.no_grad():
        net.gru.weight_hh_l0.mul_(0.9)
        net.head1.weight.mul_(1.1)
        net.input_mean.add_(0.01)  # the standardisation is part of the state_dict
    check("input_mean" in net.state_dict(), "input_mean is a persistent buffer")
    torch.save(net.state_dict(), tmp / "plain.pt")
    r = subprocess.run([sys.executable, str(root / "tools/convert_weights.py"), "to-json",
                        str(tmp / "plain.pt"), str(tmp / "bare.json")], capture_output=True,
                       text=True)
    check(r.returncode != 0 and "--like" in r.stderr, f"plain state_dict without --like: {r.stderr}")
    r = subprocess.run([sys.executable, str(root / "tools/convert_weights.py"), "to-json",
                        str(tmp / "plain.pt"), str(tmp / "edited.json"), "--like", str(weights)],
                       capture_output=True, text=True)
    check(r.returncode == 0, f"to-json --like: {r.stderr}")

    r = infer(tmp / "edited.json", tmp / "edited.h5")
    check(r.returncode == 0, f"driver infer on the edited file: {r.stderr}")
    r0 = infer(weights, tmp / "original.h5")
    check(r0.returncode == 0, f"driver infer on the original: {r0.stderr}")
    with h5py.File(tmp / "edited.h5") as f, h5py.File(tmp / "original.h5") as g, \
            h5py.File(data) as d:
        starts = f["window_start"][:].astype(int)
        p = torch.tensor(np.stack([d["p"][s:s + 100] for s in starts]), dtype=torch.float32)
        with torch.no_grad():
            h = net(p)
            y = net.head1(h)
        dh = float(np.max(np.abs(f["h"][:] - h.numpy())))
        dy = float(np.max(np.abs(f["heads/head1"][:] - y.numpy())))
        moved = float(np.max(np.abs(f["h"][:] - g["h"][:])))
    print(f"torch vs C++ on {len(starts)} windows: max |dh| {dh:.2e}, max |d head1| {dy:.2e}; "
          f"the edit moved h by {moved:.2e}")
    check(dh < 1e-6 and dy < 1e-6, f"torch and C++ agree to 1e-6 (h {dh}, head1 {dy})")
    check(moved > 1e-3, "the edit reached the C++ network")

    # Edited by hand with the old meta.checksum kept: refused, with the way out; then re-stamped.
    j = json.loads(weights.read_text())
    j["head2.bias"]["data"][0] += 0.5
    (tmp / "hand.json").write_text(json.dumps(j))
    r = infer(tmp / "hand.json", tmp / "hand.h5")
    check(r.returncode != 0 and "checksum mismatch" in r.stderr and "restamp-weights" in r.stderr,
          f"a stale checksum is refused with the way out: {r.stderr}")
    r = subprocess.run([driver, "restamp-weights", str(tmp / "hand.json")], capture_output=True,
                       text=True)
    check(r.returncode == 0, f"restamp-weights: {r.stderr}")
    check(infer(tmp / "hand.json", tmp / "hand.h5").returncode == 0, "re-stamped file loads")

print("torch_roundtrip: " + ("ok" if not failures else f"{len(failures)} failures"))
sys.exit(1 if failures else 0)
