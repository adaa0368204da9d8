"""The public API: ``import metairl_jax as mj``."""

import pytest


def test_the_public_api_resolves_every_name():
    import metairl_jax as mj

    for name in mj.__all__:
        assert getattr(mj, name) is not None, name
    assert mj.get_algorithm("meta_rnn") is mj.ALGORITHMS["meta_rnn"]
    assert "point_mass" in mj.env_names()
    with pytest.raises(AttributeError):
        mj.no_such_name  # noqa: B018
