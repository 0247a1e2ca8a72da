"""Shared test set-up: make the purpose-built test envs importable, keep torch to one thread."""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("OMP_NUM_THREADS", "1")
