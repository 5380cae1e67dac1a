#!/usr/bin/python3
"""Convert PerceptFoam weights files (JSON state_dict) to and from PyTorch.

    convert_weights.py to-torch  weights.json  weights.pt   # torch.save({"state_dict", "meta"})
    convert_weights.py to-json   weights.pt    weights.json [--like original.json]

to-json takes what to-torch wrote, or a plain torch.save(net.state_dict()) with --like naming a
PerceptFoam weights file of the same architecture (its meta is taken; the tensors are yours, and
each must have the name and shape of one of the --like file's: a mismatch is refused naming the
tensor). The input standardisation travels as the tensors input_mean / input_std (persistent
buffers of the twin): a state_dict that has them gives them; one without them takes the --like
file's, with a note (and is refused where the --like file has none either). A perceive net that
learned standardised labels also carries label_mean / label_std (shape [outputs]). A whole module
saved with torch.save(net) is refused: save net.state_dict(). The JSON written has no
meta.checksum: the C++ loader checks one only where it exists (`driver restamp-weights FILE` adds
a fresh one).

Needs PyTorch (not needed by CI or by the C++ code; the shebang is Debian's /usr/bin/python3,
whose python3-torch is the one a second Python on PATH lacks). As a module it gives the PyTorch
twin of learning::PerceptionNet:

    from convert_weights import load_perceptfoam
    net, meta = load_perceptfoam("encoder.json")  # a PerceptionNet (torch.nn.Module), the meta
    h = net(p)                                   # p: (batch, w, 200) raw pressures -> (batch, 64)
    z = net.encode(p[:, -1])                     # (batch, 200) -> (batch, 50)
    zhat1 = net.head1(h)
    y = net.in_label_units(net.perception(h))   # a perceive net's head in the labels' units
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

    def __init__(self, arch, label_outputs=None):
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
        # A perceive head that learned standardised labels: their mean and std (shape [outputs]).
        if label_outputs is not None:
            self.register_buffer("label_mean", torch.zeros(label_outputs))
            self.register_buffer("label_std", torch.ones(label_outputs))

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

    def in_label_units(self, y):
        """A head's output y in the labels' units (what `driver infer` writes): y * label_std +
        label_mean where the net carries them, y itself otherwise."""
        if not hasattr(self, "label_mean"):
            return y
        return y * self.label_std + self.label_mean


def load_perceptfoam(path):
    with open(path) as f:
        d = json.load(f)
    meta = d.pop("meta")
    state = {k: torch.tensor(v["data"], dtype=torch.float32).view(v["shape"]) for k, v in d.items()}
    if "input_mean" not in state:  # files of before 2026-12-19: the standardisation in meta only
        state["input_mean"] = torch.tensor(meta["standardisation"]["mean"], dtype=torch.float32)
        state["input_std"] = torch.tensor(meta["standardisation"]["std"], dtype=torch.float32)
    labels = state["label_mean"].numel() if "label_mean" in state else None
    net = PerceptionNet(meta["architecture"], labels)
    net.load_state_dict(state)
    return net, meta


def to_torch(src, dst):
    net, meta = load_perceptfoam(src)
    torch.save({"state_dict": net.state_dict(), "meta": meta}, dst)


def fail(message):
    sys.exit(f"convert_weights: {message}")


def load_saved(src):
    """What torch.save wrote into src: a dict of tensors (a state_dict), or to-torch's
    {"state_dict", "meta"}. A pickled module, or anything else, is refused naming the file."""
    advice = "save the module's state_dict instead: torch.save(net.state_dict(), PATH)"
    try:
        saved = torch.load(src)
    except FileNotFoundError:
        fail(f"{src}: no such file")
    except (AttributeError, ModuleNotFoundError, ImportError) as e:  # the class is not importable
        fail(f"{src} holds a pickled object whose class cannot be loaded here ({e}): a whole "
             f"module saved with torch.save(net)? {advice}")
    except Exception as e:  # noqa: BLE001 (torch raises many kinds for a file that is not its)
        fail(f"{src}: not a file torch.save wrote ({type(e).__name__}: {e})")
    if isinstance(saved, nn.Module):
        fail(f"{src} holds a whole {type(saved).__name__} module (torch.save(net)), not a "
             f"state_dict: {advice}")
    if isinstance(saved, dict) and "state_dict" in saved and "meta" in saved:
        return saved["state_dict"], saved["meta"]
    if not isinstance(saved, dict):
        fail(f"{src} holds a {type(saved).__name__}, not a state_dict (a dict of tensors): {advice}")
    not_tensors = [k for k, v in saved.items() if not isinstance(v, torch.Tensor)]
    if not_tensors:
        fail(f"{src}: entry '{not_tensors[0]}' is a {type(saved[not_tensors[0]]).__name__}, not a "
             f"tensor: a state_dict holds tensors only ({advice})")
    return saved, None


def expected_shapes(meta, like_tensors):
    """Tensor name -> shape that the written file must hold: the --like file's tensors, else those
    of the twin of meta's architecture; input_mean / input_std ([taps]) are always allowed."""
    if like_tensors is not None:
        shapes = {k: list(v["shape"]) for k, v in like_tensors.items()}
    else:
        arch = meta["architecture"]
        heads = arch["heads"]
        labels = heads[0]["sizes"][-1] if len(heads) == 1 else None
        shapes = {k: list(t.shape) for k, t in PerceptionNet(arch, labels).state_dict().items()}
        if labels is None:
            shapes.pop("label_mean", None), shapes.pop("label_std", None)
    taps = meta["architecture"]["taps"]
    shapes.setdefault("input_mean", [taps])
    shapes.setdefault("input_std", [taps])
    return shapes


def check_tensors(state, shapes, src, against, optional):
    """Every tensor of `state` must be one of `shapes`, of its shape; every one of `shapes` but
    the `optional` ones must be there."""
    problems = []
    for k, t in state.items():
        if k not in shapes:
            problems.append(f"unexpected tensor '{k}' (shape {list(t.shape)})")
        elif list(t.shape) != shapes[k]:
            problems.append(f"tensor '{k}' has shape {list(t.shape)}, {against} has {shapes[k]}")
    for k, shape in shapes.items():
        if k not in state and k not in optional:
            problems.append(f"missing tensor '{k}' (shape {shape})")
    if problems:
        fail(f"{src} does not match {against}:\n  " + "\n  ".join(problems))


def to_json(src, dst, like=None):
    state, meta = load_saved(src)
    like_tensors = None
    if like is not None:  # the architecture (and meta) from --like
        try:
            with open(like) as f:
                like_json = json.load(f)
            like_meta = like_json.pop("meta")
            like_meta["architecture"]["taps"]
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            fail(f"--like {like}: not a PerceptFoam weights file ({type(e).__name__}: {e})")
        like_tensors = like_json
        meta = meta if meta is not None else like_meta
        against = f"--like {like}"
    elif meta is None:
        fail(f"{src} is a plain state_dict; name a PerceptFoam weights file of the same "
             "architecture with --like FILE.json (its meta is taken)")
    else:
        against = f"the architecture in {src}'s meta"
    # input_mean / input_std may come from --like or meta; without --like, the label tensors are
    # the file's to have or not (a perceive head's) where the architecture has one head.
    optional = {"input_mean", "input_std"}
    if like_tensors is None:
        optional |= {"label_mean", "label_std"}
    if ("label_mean" in state) != ("label_std" in state):
        fail(f"{src}: tensors 'label_mean' and 'label_std' go together; it has only one")
    check_tensors(state, expected_shapes(meta, like_tensors), src, against, optional)
    state = dict(state)
    for name, key in (("input_mean", "mean"), ("input_std", "std")):
        if name in state:
            continue
        if like_tensors is not None and name in like_tensors:
            taken = like_tensors[name]["data"]
        elif "standardisation" in meta:
            taken = meta["standardisation"][key]
        else:
            fail(f"{src} has no tensor '{name}' (the input standardisation) and "
                 f"{like or 'its meta'} has none either: register input_mean / input_std as "
                 "persistent buffers (the twin of tools/convert_weights.py does)")
        print(f"convert_weights: note: {src} has no tensor '{name}'; {like or src}'s is taken "
              "(an edit of a non-persistent buffer would be lost)", file=sys.stderr)
        state[name] = torch.tensor(taken, dtype=torch.float32)
    # meta.checksum belongs to the tensors of the file it came from, not to these.
    out = {"meta": {k: v for k, v in meta.items() if k != "checksum"}}
    for k, t in state.items():
        out[k] = {"shape": list(t.shape), "data": t.detach().float().reshape(-1).tolist()}
    # the copy older readers take: always the tensors written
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
