"""The hypothesis profile of tests/conftest.py reaches the property tests' own settings."""

import os

from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=3)
@given(st.integers())
def _property(x: int) -> None:
    pass


def test_property_tests_are_derandomized_unless_fuzzing() -> None:
    own = _property._hypothesis_internal_use_settings  # what @given will run with
    profile = os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev")
    assert settings.get_current_profile_name() == profile
    assert own.max_examples == 3 and own.deadline is None
    assert own.derandomize is (profile != "fuzz")
    if os.environ.get("CI") and profile == "ci":
        assert own.print_blob
