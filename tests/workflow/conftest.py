"""The micro chain, run once per session: test_chain checks the workflow on it, test_page the avatar page."""

import pytest

from support import MICRO, run_snakemake


@pytest.fixture(scope="session")
def chain(tmp_path_factory):
    """A results folder with a finished avatar/micro."""
    results = tmp_path_factory.mktemp("chain") / "results"
    run_snakemake(results, ["avatar/micro"], configfiles=(MICRO,))
    return results
