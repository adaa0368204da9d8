"""What the CLI tests share: one call of the CLI's ``main`` with its exit code and stderr; a
docs page's worked plug-in module, saved as a user would and imported through ``--import``."""

import re
import sys
from contextlib import contextmanager

from experiments.run import main


def run_cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err
    return code, err


def page_module(page) -> str:
    """The page's one ``python`` block: the plug-in module, as a user would save it."""
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    assert len(blocks) == 1, "the page holds exactly one python block: the module"
    return blocks[0]


@contextmanager
def plugin_on_path(page, name, tmp_path, monkeypatch, registries):
    """``page``'s module saved as ``name.py`` on the path; each registry dict of
    ``registries`` and sys.modules as they were, after."""
    (tmp_path / f"{name}.py").write_text(page_module(page))
    monkeypatch.syspath_prepend(str(tmp_path))
    saved = [(r, dict(r)) for r in registries]
    try:
        yield name
    finally:
        for r, before in saved:
            r.clear()
            r.update(before)
        sys.modules.pop(name, None)


def env_registry_tables() -> list:
    """The env registry's tables, which a plug-in env's registration changes."""
    from metairl_jax.envs import registry

    return [registry._REGISTRY, registry._LABELS, registry._PRESET_BASE]


@contextmanager
def env_plugin_on_path(page, name, tmp_path, monkeypatch):
    """``page``'s env module saved as ``name.py`` on the path; the env registry as it was,
    after."""
    with plugin_on_path(page, name, tmp_path, monkeypatch, env_registry_tables()):
        yield name
