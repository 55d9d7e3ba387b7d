"""One Anny body per test session (its build is cached under PFAVATAR_CACHE or results/cache)."""

import pytest


@pytest.fixture(scope="session")
def body():
    from pfavatar.body.anny_model import AnnyModel

    return AnnyModel().build()
