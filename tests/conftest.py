"""Shared pytest configuration: makes the repository importable as the ``addon`` package."""
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", REPO.parent / "shared" / "data" / "karate"))
