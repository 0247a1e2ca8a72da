"""Shared test set-up: make the purpose-built test envs importable, keep torch to one thread."""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402
from highway_env.vehicle.behavior import IDMVehicle  # noqa: E402

#: highway-env's intersection-v0 (and loading one of its states into highway-env) overwrites these
#: IDMVehicle class attributes for the whole process; they are put back after every test so that a
#: highway-env env made in one test does not depend on which tests ran before it.
_IDM_CLASS_CONSTANTS = {k: getattr(IDMVehicle, k) for k in ("DISTANCE_WANTED", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN", "TIME_WANTED", "DELTA", "DELTA_RANGE", "POLITENESS", "LANE_CHANGE_MIN_ACC_GAIN", "LANE_CHANGE_MAX_BRAKING_IMPOSED", "LANE_CHANGE_DELAY", "ACC_MAX")}


@pytest.fixture(autouse=True)
def _restore_idm_class_constants():
    yield
    for k, v in _IDM_CLASS_CONSTANTS.items():
        setattr(IDMVehicle, k, v)
