"""Test-wide settings: DDS stays on loopback, each run gets its own ROS domain, and
hypothesis is deterministic unless asked to fuzz.

Hypothesis profiles (``HYPOTHESIS_PROFILE`` picks one; else ``ci`` when ``CI`` is set,
else ``dev``):

* ``ci``: derandomized (the same examples on every run, so a red build means the code
  changed), no deadline, failures printed with their reproduction blob;
* ``dev``: the default, derandomized as well;
* ``fuzz``: random examples, ``HYPOTHESIS_FUZZ_EXAMPLES`` (default 2000) per test, in
  place of each test's own ``max_examples``; ``make fuzz``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from hybridnet_nodes.dds import ensure_loopback_profile

# Before any test imports rclpy: DDS stays on loopback here too (the shipped profile, unless
# the developer set their own), in-process and in every child that inherits os.environ.
ensure_loopback_profile()
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    print_blob=True,
    max_examples=50,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", derandomize=True, deadline=None, max_examples=50)
FUZZ_EXAMPLES = int(os.environ.get("HYPOTHESIS_FUZZ_EXAMPLES", "2000"))
settings.register_profile(
    "fuzz",
    derandomize=False,
    deadline=None,
    print_blob=True,
    max_examples=FUZZ_EXAMPLES,
    suppress_health_check=[HealthCheck.too_slow],
)
# Before the test modules are imported: their @settings inherit the profile's values.
settings.load_profile(
    os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev")
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under ``fuzz``, every property test runs the profile's example count, not its own."""
    if settings.get_current_profile_name() != "fuzz":
        return
    for item in items:
        fn = getattr(getattr(item, "obj", None), "__func__", getattr(item, "obj", None))
        if getattr(fn, "is_hypothesis_test", False):
            # The attribute @settings sets and @given reads when the test runs.
            own = fn._hypothesis_internal_use_settings
            fn._hypothesis_internal_use_settings = settings(own, max_examples=FUZZ_EXAMPLES)


SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The folder of real DEMs; tests that need it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real terrain data not found at {SHARED_DATA}")
    return SHARED_DATA
