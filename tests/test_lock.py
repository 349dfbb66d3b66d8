"""The lock (requirements.lock, issue #49): under its pins the default collection has fixed arrays, and every
artifact records the versions and the lock that made it (gib/provenance.py)."""
import json

import numpy as np
import pytest

from conftest import ROOT, load_stage
from gib import provenance

# The default collection's arrays (python 01_collect.py) under requirements.lock: gib.provenance.array_fingerprint.
# If a new lock moves it, `make lock` changed the data: rebuild detection and say whether the policy rows hold.
DEFAULT_COLLECTION_FINGERPRINT = "10cdfd15b11582d1"
ARRAY_PACKAGES = ("numpy", "mujoco", "h5py")   # the packages 01's arrays depend on


def installed_is_locked():
    from importlib import metadata

    pins = provenance.lock_versions()
    return {p: (metadata.version(p), pins.get(p)) for p in ARRAY_PACKAGES
            if metadata.version(p).split("+")[0] != pins.get(p)}


def test_lock_pins_every_direct_dependency_exactly():
    pins = provenance.lock_versions()
    direct = [line.split("#")[0].strip() for line in (ROOT / "requirements.txt").read_text().splitlines()]
    direct = [d for d in direct if d]
    assert direct and all("==" in d for d in direct), "requirements.txt pins every direct dependency exactly"
    for d in direct:
        name, version = d.split("==")
        assert pins[name.lower()] == version, f"the lock pins {name} at {pins.get(name.lower())}, not {version}"


def test_default_collection_fingerprint(tmp_path):
    """python 01_collect.py, the default crowd collection, rebuilt: its arrays' fingerprint is the lock's."""
    moved = installed_is_locked()
    if moved:
        pytest.skip(f"not the lock's environment ({moved}): make venv installs requirements.lock")
    c = load_stage("01_collect")
    out = tmp_path / "demos.hdf5"
    c.main(c.build_parser().parse_args(["--out", str(out), "--figures", ""]))
    assert provenance.array_fingerprint(out) == DEFAULT_COLLECTION_FINGERPRINT


def test_fingerprint_sees_one_changed_number_not_the_file_bytes(tmp_path):
    import h5py

    a, b = tmp_path / "a.hdf5", tmp_path / "b.hdf5"
    for p, track in ((a, False), (b, True)):   # the same arrays, other HDF5 bytes (creation order tracked)
        with h5py.File(p, "w", track_order=track) as f:
            f.create_dataset("data/demo_1/actions", data=np.arange(6.0).reshape(3, 2))
            f.create_dataset("data/demo_0/actions", data=np.ones((2, 2)))
            f["data"].attrs["note"] = str(p)
    assert a.read_bytes() != b.read_bytes() and provenance.array_fingerprint(a) == provenance.array_fingerprint(b)
    with h5py.File(b, "r+") as f:
        f["data/demo_1/actions"][2, 1] = 5.000001
    assert provenance.array_fingerprint(a) != provenance.array_fingerprint(b)


def test_every_artifact_records_what_made_it(tmp_path):
    from gib.io import save_json, save_npz, save_torch

    save_npz(tmp_path / "a.npz", x=np.zeros(2))
    save_json(tmp_path / "a.json", {"x": 1})
    save_torch(tmp_path / "a.pt", {"x": 1})
    import torch

    for made in (json.loads(str(np.load(tmp_path / "a.npz")["made_with"])),
                 json.loads((tmp_path / "a.json").read_text())["made_with"],
                 torch.load(tmp_path / "a.pt", weights_only=True)["made_with"]):
        assert made["numpy"] == np.__version__ and made["lock"] == provenance.lock_digest()
        assert made["lock"] is not None and len(made["lock"]) == 16
        assert made["lock_matches"] == (not provenance.lock_mismatches())


def test_lock_line_names_only_environments_that_match_the_lock():
    good = {"lock": "a" * 16, "lock_matches": True}
    assert provenance.lock_line([good, good]) == f"Its inputs were made under requirements.lock `{'a' * 16}`."
    assert "1 of 2 were not" in provenance.lock_line([good, {"lock": "a" * 16, "lock_matches": False}])
    assert provenance.lock_line([None, {"lock": "b" * 16}]).startswith("Its inputs record no lock")
    rs = {"lock": "c" * 16, "lock_matches": True, "lock_file": "requirements-robosuite.lock"}
    assert provenance.lock_line([good, rs]) == (f"Its inputs were made under requirements-robosuite.lock `{'c' * 16}`, "
                                                f"requirements.lock `{'a' * 16}`: more than one build, mixed.")
