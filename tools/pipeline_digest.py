#!/usr/bin/python3
"""Digest of a pipeline run's deterministic outputs (tools/pipeline_digest.sh), or the comparison
of two runs' digests.

    pipeline_digest.py OUT            one line per output file: sha256 of its deterministic content
    pipeline_digest.py OUT_A OUT_B    the files whose content differs (exit 1 if any)

Deterministic content: HDF5 data sets as their raw bytes (attributes as values); JSON and JSON
lines with the run's own folder replaced by "OUT" and the keys that record when, where and how
fast it ran dropped (wall and learner times, rates, dates, hosts, process ids, binary revisions,
checksums over them). Progress logs and figures are left out: they follow the wall clock.
"""
import hashlib
import json
import sys
from pathlib import Path

import h5py

# Keys that record when, where and how fast a run went (wall and learner times, rates, dates,
# hosts, versions, the command line) and checksums, which cover those fields too. Named one by one:
# a pattern would also drop outputs such as update_rng or the Adam betas.
VOLATILE_KEYS = {
    "checksum", "commandLine", "createdUtc", "eigenVersion", "etaSeconds", "evaluationSeconds",
    "git", "hdf5Version", "hostname", "learnerSeconds", "learnerShare", "learner_s",
    "learner_seconds", "learner_share",
    "openfoamVersion", "perceptfoamVersion", "revision", "stepsPerSecond", "trainingSeconds",
    "validationSeconds", "version", "wallSeconds", "wallSecondsPerUnit", "wall_s", "wall_seconds",
    "windowsPerSecond",
}


def scrub(value, root):
    """The value with the run folder's path replaced and the volatile keys removed."""
    if isinstance(value, dict):
        return {k: scrub(v, root) for k, v in sorted(value.items()) if k not in VOLATILE_KEYS}
    if isinstance(value, list):
        return [scrub(v, root) for v in value]
    if isinstance(value, str):
        return value.replace(root, "OUT")
    return value


def json_digest(text, root):
    return json.dumps(scrub(json.loads(text), root), sort_keys=True)


def h5_digest(path, root):
    parts = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            parts.append(f"{name}:{obj.dtype}:{obj.shape}:".encode() + obj[()].tobytes())
        for key, value in sorted(obj.attrs.items()):
            text = value.decode() if isinstance(value, bytes) else str(value)
            try:
                text = json_digest(text, root)
            except ValueError:
                pass
            parts.append(f"{name}@{key}={text}".encode())

    with h5py.File(path, "r") as f:
        visit("/", f)
        f.visititems(visit)
    return b"\n".join(parts)


def digests(out):
    root = str(Path(out).resolve())
    result = {}
    for path in sorted(Path(root).rglob("*")):
        if not path.is_file() or path.name.startswith("."):
            continue
        rel = str(path.relative_to(root))
        if path.suffix == ".h5":
            content = h5_digest(path, root)
        elif path.suffix == ".json":
            content = json_digest(path.read_text(), root).encode()
        elif path.name == "progress.jsonl":
            continue  # how far a solver had got at each wall-clock tick
        elif path.suffix == ".jsonl":
            content = "\n".join(json_digest(line, root) for line in path.read_text().splitlines()
                                if line.strip()).encode()
        else:
            continue  # logs, figures, OpenFOAM's own files: not what the pipeline promises
        result[rel] = hashlib.sha256(content).hexdigest()
    return result


def main():
    if len(sys.argv) == 2:
        for rel, digest in digests(sys.argv[1]).items():
            print(digest, rel)
        return 0
    a, b = digests(sys.argv[1]), digests(sys.argv[2])
    differ = [rel for rel in sorted(set(a) | set(b)) if a.get(rel) != b.get(rel)]
    for rel in differ:
        print("differs:" if rel in a and rel in b else "only in one:", rel)
    print(f"{len(set(a) & set(b)) - len([r for r in differ if r in a and r in b])} files equal, "
          f"{len(differ)} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
