"""Fixtures of the campaign tests."""

import pytest

from campaign_helpers import fake_spec


@pytest.fixture
def spec_factory(tmp_path):
    def make(name="store", **kwargs):
        return fake_spec(tmp_path / name, **kwargs)
    return make
