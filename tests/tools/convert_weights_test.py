#!/usr/bin/python3
"""tools/convert_weights.py as a PyTorch user meets it (Debian's python3-torch), run as the
documented command (its shebang):

- the shebang is Debian's /usr/bin/python3 (the Python with torch), not the first python3 on PATH;
- to-json --like takes input_mean / input_std from the state_dict when it has them (an edit of
  the mean reaches the file), notes where it takes the --like file's instead, and fails naming
  the tensor when neither has them;
- a whole module saved with torch.save(net) is refused with the way out (save its state_dict),
  whether its class can be imported or not;
- a tensor of another name or shape than the --like file's is refused naming the tensor.

    convert_weights_test.py
"""
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import torch
import torch.nn as nn

root = Path(__file__).resolve().parents[2]
tool = root / "tools/convert_weights.py"
sys.path.insert(0, str(root / "tools"))
import convert_weights  # noqa: E402

weights = root / "data/pretrained/paper-selected/encoder.json"  # with input_mean / input_std
old_weights = root / "data/pretrained/reduced-h10/encoder.json"  # standardisation in meta only
failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAIL: {what}")


fake_bin = tempfile.TemporaryDirectory()  # a second python3, first on PATH, without torch
(Path(fake_bin.name) / "python3").write_text("#!/bin/sh\necho 'a python3 without torch' >&2\n"
                                             "exit 3\n")
os.chmod(Path(fake_bin.name) / "python3", 0o755)


def run(*args):
    # As documented: the file itself, its shebang picking the interpreter.
    env = dict(os.environ, PATH=fake_bin.name + ":" + os.environ.get("PATH", ""))
    return subprocess.run([str(tool), *map(str, args)], capture_output=True, text=True, env=env)


class Wrapped(nn.Module):  # a class of this script: not importable where the tool runs
    def __init__(self):
        super().__init__()
        self.lin = nn.Linear(2, 2)


check(tool.read_text().splitlines()[0] == "#!/usr/bin/python3", "shebang #!/usr/bin/python3")
check(os.access(tool, os.X_OK), "tools/convert_weights.py is executable")

with tempfile.TemporaryDirectory() as tmp:
    tmp = Path(tmp)
    net, meta = convert_weights.load_perceptfoam(weights)
    original = json.loads(weights.read_text())

    # The state_dict's standardisation wins over --like's.
    with torch.no_grad():
        net.input_mean.add_(0.25)
        net.input_std.mul_(2.0)
    torch.save(net.state_dict(), tmp / "edited.pt")
    r = run("to-json", tmp / "edited.pt", tmp / "edited.json", "--like", weights)
    check(r.returncode == 0, f"to-json --like: {r.stderr}")
    if r.returncode == 0:
        out = json.loads((tmp / "edited.json").read_text())
        for name, meta_key, source in (("input_mean", "mean", net.input_mean),
                                       ("input_std", "std", net.input_std)):
            want = source.tolist()
            check(max(abs(a - b) for a, b in zip(out[name]["data"], want)) < 1e-6,
                  f"{name} is the state_dict's, not --like's")
            check(out["meta"]["standardisation"][meta_key] == out[name]["data"],
                  f"meta.standardisation.{meta_key} is the tensor's copy")
            check(out[name]["data"] != original[name]["data"], f"{name}: the edit kept")
        check("checksum" not in out["meta"], "no stale checksum")

    # A state_dict without them: --like's are taken, and said so.
    state = {k: v for k, v in net.state_dict().items() if not k.startswith("input_")}
    torch.save(state, tmp / "no-input.pt")
    r = run("to-json", tmp / "no-input.pt", tmp / "no-input.json", "--like", weights)
    check(r.returncode == 0 and "has no tensor 'input_mean'" in r.stderr and str(weights) in r.stderr,
          f"without input tensors, --like's taken with a note: {r.returncode} {r.stderr}")
    if r.returncode == 0:
        out = json.loads((tmp / "no-input.json").read_text())
        check(out.get("input_mean", {}).get("data") == original["input_mean"]["data"],
              "--like's input_mean written")
    # ... and where the --like file has none either (its meta without standardisation): refused.
    bare = json.loads(weights.read_text())
    for k in ("input_mean", "input_std"):
        del bare[k]
    del bare["meta"]["standardisation"]
    (tmp / "bare-like.json").write_text(json.dumps(bare))
    r = run("to-json", tmp / "no-input.pt", tmp / "x.json", "--like", tmp / "bare-like.json")
    check(r.returncode != 0 and "no tensor 'input_mean'" in r.stderr and "bare-like.json" in r.stderr
          and "Traceback" not in r.stderr, f"no standardisation anywhere: {r.stderr}")
    check(not (tmp / "x.json").exists(), "nothing written when refused")

    # An old --like file (standardisation in meta only) with a state_dict that has the tensors.
    old_net, _ = convert_weights.load_perceptfoam(old_weights)
    with torch.no_grad():
        old_net.input_mean.add_(1.0)
    torch.save(old_net.state_dict(), tmp / "old-edited.pt")
    r = run("to-json", tmp / "old-edited.pt", tmp / "old-edited.json", "--like", old_weights)
    check(r.returncode == 0, f"to-json --like an old file: {r.stderr}")
    if r.returncode == 0:
        out = json.loads((tmp / "old-edited.json").read_text())
        old_mean = json.loads(old_weights.read_text())["meta"]["standardisation"]["mean"]
        check(abs(out["input_mean"]["data"][0] - (old_mean[0] + 1.0)) < 1e-5,
              "the edited mean, not the old file's meta")

    # torch.save(module): refused with the way out, importable class or not.
    torch.save(net, tmp / "module.pt")
    r = run("to-json", tmp / "module.pt", tmp / "m.json", "--like", weights)
    check(r.returncode != 0 and "torch.save(net)" in r.stderr and "state_dict()" in r.stderr
          and "module.pt" in r.stderr and "Traceback" not in r.stderr,
          f"a saved module (importable class): {r.stderr}")
    torch.save(Wrapped(), tmp / "wrapped.pt")
    r = run("to-json", tmp / "wrapped.pt", tmp / "w.json", "--like", weights)
    check(r.returncode != 0 and "torch.save(net)" in r.stderr and "wrapped.pt" in r.stderr
          and "Traceback" not in r.stderr, f"a saved module (class not importable): {r.stderr}")

    # Names and shapes against --like, each tensor named.
    bad = dict(net.state_dict())
    bad["head1.weight"] = torch.zeros(50, 32)
    bad["gru.weight_hh"] = bad.pop("gru.weight_hh_l0")
    torch.save(bad, tmp / "bad.pt")
    r = run("to-json", tmp / "bad.pt", tmp / "bad.json", "--like", weights)
    check(r.returncode != 0 and "Traceback" not in r.stderr
          and "tensor 'head1.weight' has shape [50, 32], --like" in r.stderr
          and "unexpected tensor 'gru.weight_hh'" in r.stderr
          and "missing tensor 'gru.weight_hh_l0' (shape [192, 64])" in r.stderr
          and "bad.pt" in r.stderr, f"bad names and shapes: {r.stderr}")
    check(not (tmp / "bad.json").exists(), "nothing written for bad tensors")
    # ... and against the meta of a to-torch file.
    r = run("to-torch", weights, tmp / "full.pt")
    check(r.returncode == 0, f"to-torch: {r.stderr}")
    full = torch.load(tmp / "full.pt") if r.returncode == 0 else {"state_dict": {}, "meta": {}}
    full["state_dict"]["encoder.0.bias"] = torch.zeros(3)
    torch.save(full, tmp / "full-bad.pt")
    r = run("to-json", tmp / "full-bad.pt", tmp / "fb.json")
    check(r.returncode != 0 and "tensor 'encoder.0.bias' has shape [3]" in r.stderr,
          f"bad shape against the file's own meta: {r.stderr}")
    r = run("to-json", tmp / "full.pt", tmp / "full.json")
    check(r.returncode == 0, f"to-json of to-torch's file: {r.stderr}")

print("convert_weights: " + ("ok" if not failures else f"{len(failures)} failures"))
sys.exit(1 if failures else 0)
