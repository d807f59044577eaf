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
