"""Setup shared by every test module."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
import yaml

# A shell that starts a job in the background without job control (`nohup cmd &`, a CI runner's
# script) sets SIGINT to "ignore", and every child inherits that: the tests that press Ctrl-C on
# a real `uavtl` process (or on this one) would then see nothing happen. Restoring Python's
# handler here gives the children the default disposition again (exec resets a handled signal).
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


# ----------------------------------------------------------------- the cache tests' tiny city


@pytest.fixture(scope="module")
def small_cfg() -> dict:
    """The tiny city of tests/cache_helpers.py, resolved (independent of the shipped urban.yaml,
    whose deployment is tuned for the validity checks of docs/model.md, section 8)."""
    from tests.cache_helpers import SMALL_YAML
    from uavtl_cli.config.scenario import resolve, with_overrides

    return with_overrides(resolve(yaml.safe_load(SMALL_YAML), "small.yaml"), {"name": "urban"})


@pytest.fixture(scope="module")
def small_city(small_cfg):
    """Both bands of the small city, built once per module (do not mutate)."""
    from uavtl_cli.maps.builder import BANDS, build_city_map

    return build_city_map(small_cfg, BANDS)


@pytest.fixture
def map_file(tmp_path, small_city) -> Path:
    from uavtl_cli.maps.cache import write_city_map

    return write_city_map(small_city, tmp_path / "maps" / "city.h5")
