"""Shared test fixtures: load the numbered stage scripts as modules.

A module name cannot start with a digit, so `import 01_collect` is impossible;
`load_stage("01_collect")` imports the file by path instead.
"""
import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")

_cache = {}


def load_stage(name: str):
    """Import ROOT/<name>.py (e.g. '02_bed') as a module and return it."""
    if name not in _cache:
        spec = importlib.util.spec_from_file_location(f"stage_{name}", ROOT / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # dataclasses and pickling look modules up here
        spec.loader.exec_module(mod)
        _cache[name] = mod
    return _cache[name]


@pytest.fixture(scope="module")
def torch_one_thread():
    """Small nets: one torch thread is fastest on a shared 2-core machine."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture
def stage():
    return load_stage


@pytest.fixture
def synth_h5(tmp_path):
    """A tiny synthetic dataset (8 expert demos, 3 lay demos with one planted bad subtask each)."""
    from synthetic import write_synthetic_demos

    p = tmp_path / "demos.hdf5"
    write_synthetic_demos(p)
    return p
