"""Where the real karate recordings are, for tests that read them.

``karate_dir()`` returns the folder (``$AVERAGE_ACTIONS_DATA`` or ``../shared/data/karate``
beside the repository). When it is missing the calling test is skipped with the reason, or
fails when ``AVERAGE_ACTIONS_REQUIRE_DATA=1`` (CI sets it where the data must be there).
"""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def karate_dir() -> Path:
    """The karate data folder, or pytest.skip / pytest.fail when it is absent."""
    path = Path(os.environ.get("AVERAGE_ACTIONS_DATA", REPO.parent / "shared" / "data" / "karate"))
    if not (path / "ShoriunRiu_1").is_dir():
        reason = f"real karate data not found at {path} (set AVERAGE_ACTIONS_DATA)"
        if os.environ.get("AVERAGE_ACTIONS_REQUIRE_DATA") == "1":
            pytest.fail(reason + "; AVERAGE_ACTIONS_REQUIRE_DATA=1")
        pytest.skip(reason)
    return path


def require(name: str, available: bool, reason: str) -> None:
    """Skip the calling test when ``available`` is False, or fail it when
    ``AVERAGE_ACTIONS_REQUIRE_<NAME>=1`` (one scheme for every optional need: DATA, BROWSER,
    CHROOT, TSLEARN, BPY, HYPOTHESIS, WHEELS, NUMBA; ``.ci/run`` sets them all)."""
    if available:
        return
    switch = f"AVERAGE_ACTIONS_REQUIRE_{name.upper()}"
    if os.environ.get(switch) == "1":
        pytest.fail(f"{reason} ({switch}=1)")
    pytest.skip(f"{reason} (set {switch}=1 to make this a failure)", allow_module_level=True)


def import_or_require(module: str, name: str):
    """``module`` imported, or :func:`require` (``name``) with the import error as the reason:
    ``pytest.importorskip`` that fails when ``AVERAGE_ACTIONS_REQUIRE_<NAME>=1``."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        require(name, False, f"{module} cannot be imported ({exc})")


def karate_takes(group: str = "ShoriunRiu_1/mae_geri_right", n_takes=None):
    """The first ``n_takes`` takes of a karate group (all by default) as ``(K, L, B, 4)``
    sign-continuous quaternions resampled (nearest neighbour) to the longest, and their
    original lengths; skips (or fails) like :func:`karate_dir` without the data."""
    import warnings

    import numpy as np

    from addon.core.bvh import read_bvh
    from addon.core.resample import resample_nearest
    from addon.core.rotations import make_continuous
    from addon.core.takes import take_from_bvh

    files = sorted((karate_dir() / group).glob("*.bvh"))[:n_takes]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # every karate file says "Frame Time: 0.0"
        takes = [make_continuous(take_from_bvh(read_bvh(p)).quats, axis=0) for p in files]
    n = max(len(t) for t in takes)
    return np.stack([resample_nearest(t, n) for t in takes]), [len(t) for t in takes]
