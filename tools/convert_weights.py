#!/usr/bin/env python3
"""Convert PerceptFoam weights files (JSON state_dict) to and from PyTorch.

    convert_weights.py to-torch  weights.json  weights.pt   # torch.save({"state_dict", "meta"})
    convert_weights.py to-json   weights.pt    weights.json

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
        # Standardisation lives in the file's meta, not in the state_dict (non-persistent buffers).
        self.register_buffer("input_mean", torch.zeros(arch["taps"]), persistent=False)
        self.register_buffer("input_std", torch.ones(arch["taps"]), persistent=False)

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
    net.load_state_dict({k: torch.tensor(v["data"], dtype=torch.float32).view(v["shape"])
                         for k, v in d.items()})
    net.input_mean.copy_(torch.tensor(meta["standardisation"]["mean"]))
    net.input_std.copy_(torch.tensor(meta["standardisation"]["std"]))
    return net, meta


def to_torch(src, dst):
    net, meta = load_perceptfoam(src)
    torch.save({"state_dict": net.state_dict(), "meta": meta}, dst)


def to_json(src, dst):
    saved = torch.load(src)
    # meta.checksum belongs to the tensors of the file it came from, not to these.
    out = {"meta": {k: v for k, v in saved["meta"].items() if k != "checksum"}}
    for k, t in saved["state_dict"].items():
        out[k] = {"shape": list(t.shape), "data": t.detach().float().reshape(-1).tolist()}
    with open(dst, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] not in ("to-torch", "to-json"):
        sys.exit(__doc__)
    (to_torch if sys.argv[1] == "to-torch" else to_json)(sys.argv[2], sys.argv[3])
