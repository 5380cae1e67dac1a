"""Readers of OpenFOAM files (binary or ascii), for the plotting scripts in tools/.

read_points / read_labels / read_faces: constant/polyMesh files as written by blockMesh and
mergeMeshes; empty_patch: the (startFace, nFaces) of the empty patch; read_field: the internal
field of a volScalarField / volVectorField and the values of its boundary patches.
"""
import re

import numpy as np

def _body(path):
    raw = open(path, "rb").read()
    header_end = raw.index(b"}", raw.index(b"FoamFile")) + 1
    header = raw[:header_end].decode("latin-1")
    binary = re.search(r"format\s+binary", header) is not None
    body = raw[header_end:]
    body = re.sub(rb"//[^\n]*", b"", body) if not binary else body
    return binary, body


def _list(body, pos, binary, dtype, width):
    """Reads one list 'N ( ... )' starting at pos; returns (array, position after it)."""
    m = re.compile(rb"\s*(?:/\*.*?\*/\s*|//[^\n]*\s*)*(\d+)\s*\(", re.S).match(body, pos)
    n = int(m.group(1))
    start = m.end()
    if binary:
        size = np.dtype(dtype).itemsize * n * width
        arr = np.frombuffer(body[start:start + size], dtype=dtype).reshape(n, width) \
            if width > 1 else np.frombuffer(body[start:start + size], dtype=dtype)
        return arr, body.index(b")", start + size) + 1
    end = body.index(b")\n)", start) + 3 if width > 1 else body.index(b")", start) + 1
    text = body[start:end].decode().replace("(", " ").replace(")", " ")
    arr = np.array(text.split(), dtype=dtype)
    return (arr.reshape(n, width) if width > 1 else arr), end


def read_points(path):
    binary, body = _body(path)
    return _list(body, 0, binary, np.float64, 3)[0]


def read_labels(path):
    binary, body = _body(path)
    return _list(body, 0, binary, np.int32, 1)[0]


def read_faces(path):
    binary, body = _body(path)
    if binary:  # faceCompactList: offsets, then the point labels
        offsets, pos = _list(body, 0, True, np.int32, 1)
        labels, _ = _list(body, pos, True, np.int32, 1)
        return [labels[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]
    faces = []
    for m in re.finditer(rb"\d+\(([\d ]+)\)", body):
        faces.append(np.array(m.group(1).split(), dtype=np.int32))
    return faces


def empty_patch(path):
    text = open(path).read()
    for m in re.finditer(r"(\w+)\s*\{([^}]*)\}", text):
        if re.search(r"type\s+empty", m.group(2)):
            n = int(re.search(r"nFaces\s+(\d+)", m.group(2)).group(1))
            s = int(re.search(r"startFace\s+(\d+)", m.group(2)).group(1))
            return s, n
    raise ValueError(f"{path}: no empty patch")



def read_field(path):
    """(internal, patches): internal an (N,) or (N, 3) array; patches {name: array} for the
    patches that store a 'value' list (uniform values are broadcast only for the internal field)."""
    binary, body = _body(path)
    cls = re.search(rb"class\s+(\w+);", open(path, "rb").read(2000)).group(1).decode()
    width = 3 if "Vector" in cls else 1
    m = re.search(rb"internalField\s+(uniform|nonuniform)", body)
    if m.group(1) == b"uniform":
        value = re.match(rb"\s*\(?([^;)]*)", body[m.end():]).group(1).split()
        internal = np.array([float(v) for v in value])
    else:
        list_start = re.compile(rb"List<\w+>\s*").match(body, m.end() + 1).end()
        internal, _ = _list(body, list_start, binary, np.float64, width)
    patches = {}
    boundary = body.index(b"boundaryField")
    for pm in re.finditer(rb"(\w+)\s*\{[^{}]*?value\s+nonuniform\s+List<\w+>\s*", body[boundary:]):
        values, _ = _list(body, boundary + pm.end(), binary, np.float64, width)
        patches[pm.group(1).decode()] = values
    return internal, patches
