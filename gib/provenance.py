"""What made an artifact: the package versions and the lock (issue #49), and a fingerprint of a data set's arrays.

Every artifact carries `made_with` (gib.io's writers add it): a JSON object of the Python and package versions
that wrote it and the sha256 (first 16 hex digits) of requirements.lock, the exact pins `make venv` installs.
A table built from artifacts can then say which lock built it, and a rebuild under another lock is seen, not mixed.

The fingerprint of a demonstration HDF5 hashes its arrays (every dataset under data/, in demo order, with its name,
dtype and shape), not the file's bytes, which also hold HDF5's own metadata. tests/test_lock.py fixes the default
collection's fingerprint under the lock.
"""
from __future__ import annotations

import hashlib
import json
import platform
from functools import lru_cache
from importlib import metadata
from pathlib import Path

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"
# robosuite's venv (make robosuite-venv, issue #48) has a lock of its own: an artifact made there records that one
RS_LOCK = LOCK.with_name("requirements-robosuite.lock")
PACKAGES = ("numpy", "torch", "mujoco", "h5py", "scikit-learn", "scipy", "matplotlib", "robosuite")


def lock_digest(path=LOCK) -> str | None:
    """sha256 of the lock file's text (first 16 hex digits); None where the file is not beside the package."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    except OSError:
        return None


@lru_cache(maxsize=1)
def made_with() -> dict:
    """{python, <package>: version, lock: digest}: the versions of this process's environment (not imported)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    lock = RS_LOCK if out["robosuite"] is not None else LOCK
    out["lock_file"] = lock.name
    out["lock"] = lock_digest(lock)
    out["lock_matches"] = out["lock"] is not None and not lock_mismatches(lock)   # this environment is the lock's
    return out


def lock_mismatches(path=LOCK) -> dict:
    """{package: (installed, pinned)} for every pin of the lock that this environment does not have."""
    out = {}
    for name, pinned in lock_versions(path).items():
        try:
            have = metadata.version(name)
        except metadata.PackageNotFoundError:
            have = None
        if have is None or have.split("+")[0] != pinned.split("+")[0]:
            out[name] = (have, pinned)
    return out


def made_with_json() -> str:
    return json.dumps(made_with(), sort_keys=True)


def lock_versions(path=LOCK) -> dict:
    """{package: version} pinned by the lock file (lines 'name==version')."""
    pins = {}
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, version = line.split("==", 1)
            pins[name.strip().lower().replace("_", "-")] = version.strip()
    return pins


def array_fingerprint(path) -> str:
    """sha256 of every dataset under data/ of a robomimic HDF5 (name, dtype, shape, bytes; demos in numeric
    order, datasets by name), first 16 hex digits: equal arrays give equal fingerprints, whatever HDF5 wrote."""
    import h5py
    import numpy as np

    h = hashlib.sha256()
    with h5py.File(path, "r") as f:
        data = f["data"]
        demos = sorted((k for k in data.keys() if k.startswith("demo_")), key=lambda k: int(k.split("_")[1]))
        for demo in demos:
            items = []
            data[demo].visititems(lambda name, obj: items.append(name) if isinstance(obj, h5py.Dataset) else None)
            for name in sorted(items):
                a = np.ascontiguousarray(data[demo][name][()])
                h.update(f"{demo}/{name}|{a.dtype.str}|{a.shape}".encode())
                h.update(a.tobytes())
    return h.hexdigest()[:16]


def lock_line(made: list) -> str:
    """One sentence for a report: which lock made its inputs (`made_with` of each, None where absent)."""
    # the lock file each was made under: requirements.lock, or .rs-venv's requirements-robosuite.lock (issue #48)
    locks = sorted({f'{m.get("lock_file") or "requirements.lock"} `{m.get("lock")}`' for m in made
                    if isinstance(m, dict) and m.get("lock_matches") is True})
    missing = sum(1 for m in made if not (isinstance(m, dict) and m.get("lock_matches") is True))
    if not locks:
        return ("Its inputs record no lock they were made under (made before requirements.lock, outside this "
                "repository, or in an environment that differs from its pins).")
    return (f"Its inputs were made under {', '.join(locks)}"
            + (f"; {missing} of {len(made)} were not" if missing else "")
            + (": more than one build, mixed" if len(locks) > 1 else "") + ".")
