#!/usr/bin/env python3
"""Convert PerceptFoam weights files (JSON state_dict) to and from PyTorch.

    convert_weights.py to-torch  weights.json  weights.pt   # torch.save({"state_dict", "meta"})
    convert_weights.py to-json   weights.pt    weights.json [--like original.json]

to-json takes what to-torch wrote, or a plain torch.save(net.state_dict()) with --like naming a
PerceptFoam weights file of the same architecture (its meta is taken; the tensors are yours). The
input standardisation travels as the tensors input_mean / input_std (persistent buffers of the
twin). The JSON written has no meta.checksum: the C++ loader checks one only where it exists
(`driver restamp-weights FILE` adds a fresh one).

Needs PyTorch (not needed by CI or by the C++ code). As a module it gives the PyTorch twin of
learning::PerceptionNet:

    from convert_weights import load_perceptfoam
    net, meta = load_perceptfoam("encoder.json")  # a PerceptionNet (torch.nn.Module), the meta
    h = net(p)                                   # p: (batch, w, 200) raw pressures -> (batch, 64)
    z = net.encode(p[:, -1])                     # (batch, 200) -> (batch, 50)
    zhat1 = net.head1(h)
"""
import json
import sys

import torch
import torch.nn as nn


def make_head(hidden, sizes, activation):
    """A lone Linear is an nn.Linear ("name.weight"); deeper heads an nn.Sequential ("name.0.weight")."""
    layers, n_in = [], hidden
    for i, n_out in enumerate(sizes):
        layers.append(nn.Linear(n_in, n_out))
        if i + 1 < len(sizes):
            layers.append(nn.ReLU() if activation == "relu" else nn.Tanh())
        n_in = n_out
    return layers[0] if len(layers) == 1 else nn.Sequential(*layers)


class PerceptionNet(nn.Module):
    """Twin of learning::PerceptionNet: standardisation, circular Conv1d encoder, GRU, heads."""

    def __init__(self, arch):
        super().__init__()
        layers, c_in, convs = [], 1, arch["convs"]
        for i, c in enumerate(convs):
            layers.append(nn.Conv1d(c_in, c["out_channels"], c["kernel"], c["stride"], c["padding"],
                                    padding_mode="circular"))
            if i + 1 < len(convs):
                layers.append(nn.ReLU())
            c_in = c["out_channels"]
        self.encoder = nn.Sequential(*layers)
        self.gru = nn.GRU(arch["latent"], arch["hidden"], batch_first=True)
        self.head_names = [h["name"] for h in arch["heads"]]
        for h in arch["heads"]:
            setattr(self, h["name"], make_head(arch["hidden"], h["sizes"], h["activation"]))
        # The input standardisation: persistent buffers, so a state_dict saved alone keeps it.
        self.register_buffer("input_mean", torch.zeros(arch["taps"]))
        self.register_buffer("input_std", torch.ones(arch["taps"]))

    def encode(self, p):
        """p: (N, taps) raw pressures -> z: (N, latent)."""
        x = ((p - self.input_mean) / self.input_std).unsqueeze(1)
        return self.encoder(x).flatten(1)

    def forward(self, p):
        """p: (B, w, taps) raw pressure windows -> h_t: (B, hidden), GRU from a zero state."""
        b, w, taps = p.shape
        z = self.encode(p.reshape(b * w, taps)).view(b, w, -1)
        _, h = self.gru(z)
        return h[-1]


def load_perceptfoam(path):
    with open(path) as f:
        d = json.load(f)
    meta = d.pop("meta")
    net = PerceptionNet(meta["architecture"])
    state = {k: torch.tensor(v["data"], dtype=torch.float32).view(v["shape"]) for k, v in d.items()}
    if "input_mean" not in state:  # files of before 2026-12-19: the standardisation in meta only
        state["input_mean"] = torch.tensor(meta["standardisation"]["mean"], dtype=torch.float32)
        state["input_std"] = torch.tensor(meta["standardisation"]["std"], dtype=torch.float32)
    net.load_state_dict(state)
    return net, meta


def to_torch(src, dst):
    net, meta = load_perceptfoam(src)
    torch.save({"state_dict": net.state_dict(), "meta": meta}, dst)


def to_json(src, dst, like=None):
    saved = torch.load(src)
    if isinstance(saved, dict) and "state_dict" in saved and "meta" in saved:
        state, meta = saved["state_dict"], saved["meta"]
    elif like is not None:  # a plain state_dict: the architecture comes from --like
        state = saved
        with open(like) as f:
            meta = json.load(f)["meta"]
    else:
        sys.exit(f"convert_weights: {src} is a plain state_dict; name a PerceptFoam weights file "
                 "of the same architecture with --like FILE.json (its meta is taken)")
    # meta.checksum belongs to the tensors of the file it came from, not to these.
    out = {"meta": {k: v for k, v in meta.items() if k != "checksum"}}
    for k, t in state.items():
        out[k] = {"shape": list(t.shape), "data": t.detach().float().reshape(-1).tolist()}
    if "input_mean" in out:  # the copy older readers take
        out["meta"]["standardisation"] = {"mean": out["input_mean"]["data"],
                                          "std": out["input_std"]["data"]}
    with open(dst, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    args = sys.argv[1:]
    like = None
    if "--like" in args:
        i = args.index("--like")
        like = args[i + 1]
        del args[i:i + 2]
    if len(args) != 3 or args[0] not in ("to-torch", "to-json"):
        sys.exit(__doc__)
    if args[0] == "to-torch":
        to_torch(args[1], args[2])
    else:
        to_json(args[1], args[2], like)
