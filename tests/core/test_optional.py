"""Optional dependencies: each missing one is one line naming the extra and the pip package that
bring it, checked against pyproject.toml and against the installed distributions."""

import ast
import importlib.metadata
import re
import sys
from pathlib import Path

import pytest

from torchiso.core.optional import install_hint, pip_package, require

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[2]
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]

# every optional module a feature or a read-back test imports, and the extra meant to bring it
OPTIONAL = [("pymap3d", "geo"), ("rasterio", "geo"), ("matplotlib", "plots"),
            ("matplotlib.pyplot", "plots"), ("cocoex", "bbob"), ("cocopp", "bbob"),
            ("pymavlink", "mission"), ("mavsdk", "mission")]


def _name(requirement: str) -> str:
    """The distribution a requirement names, normalised (PEP 503)."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement)[0]).lower()


def _extra_lists(extra: str, package: str) -> bool:
    return _name(package) in {_name(r) for r in EXTRAS[extra]}


@pytest.mark.parametrize(("module", "extra"), OPTIONAL)
def test_a_missing_module_names_its_extra_and_pip_package(monkeypatch, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # import then fails as for a missing module
    with pytest.raises(ImportError) as caught:
        require(module, "the feature", extra)
    message = str(caught.value)
    package = pip_package(module)
    assert message == (f"the feature needs the module {module.split('.')[0]}: "
                       f'pip install "torchiso[{extra}]" (or pip install {package})')
    assert _extra_lists(extra, package), f"torchiso[{extra}] does not bring {package}"


def test_the_pip_names_are_those_the_installed_distributions_give():
    provides = importlib.metadata.packages_distributions()
    checked = 0
    for module, _ in OPTIONAL:
        top = module.split(".")[0]
        if top in provides:
            assert _name(pip_package(module)) in {_name(d) for d in provides[top]}, top
            checked += 1
    if checked == 0:
        pytest.skip("none of the optional modules is installed")
    assert pip_package("cocoex") == "coco-experiment"


def test_every_require_in_the_package_names_an_extra_that_brings_the_module():
    calls = []
    for path in (ROOT / "torchiso").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "require"
                    and len(node.args) == 3):
                module, _, extra = (ast.literal_eval(a) for a in node.args)
                calls.append((path.name, module, extra))
    assert len(calls) >= 5  # geo (2), raster (2), comparison, bbob, the compare command
    for where, module, extra in calls:
        assert extra in EXTRAS, f"{where}: no extra {extra!r}"
        assert _extra_lists(extra, pip_package(module)), f"{where}: [{extra}] lacks {module}"


def test_a_module_that_fails_on_its_own_import_names_what_it_lacks(tmp_path, monkeypatch):
    (tmp_path / "halfthere").mkdir()
    (tmp_path / "halfthere" / "__init__.py").write_text("import not_installed_anywhere\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ImportError, match=r"needs the module halfthere \(halfthere could not import "
                                          r"not_installed_anywhere\): pip install halfthere$"):
        require("halfthere", "the feature")


def test_the_hint_quotes_the_extra_for_every_shell():
    assert install_hint("cocoex", "bbob") == ('pip install "torchiso[bbob]" '
                                              "(or pip install coco-experiment)")
    assert install_hint("rasterio") == "pip install rasterio"


def test_importable_says_whether_a_module_imports():
    from torchiso.core.optional import importable

    assert importable("numpy")
    assert not importable("torchiso_no_such_module")
