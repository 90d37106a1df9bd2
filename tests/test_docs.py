"""The documentation site: its reference pages cover every public module, every public name has a
docstring, and ``mkdocs build --strict`` passes (a broken link, a missing reference or a docstring
naming a parameter the signature lacks fails it)."""

import importlib
import inspect
import re
import shutil
import subprocess
import sys
from pathlib import Path


import quantgraph

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "docs"))
import gen_reference  # noqa: E402


def test_reference_pages_are_the_generated_ones():
    """A module added without regenerating the pages (``python docs/gen_reference.py``) fails here."""
    for name in gen_reference.public_modules():
        importlib.import_module(name)
    for page, text in gen_reference.pages().items():
        path = ROOT / "docs" / "reference" / page
        assert path.is_file() and path.read_text() == text, f"docs/reference/{page} is stale: run docs/gen_reference.py"


def test_every_public_name_has_a_docstring():
    missing = [name for name in quantgraph.__all__ if not (getattr(quantgraph, name).__doc__ or "").strip()]
    for module_name in gen_reference.public_modules():
        module = importlib.import_module(module_name)
        if not (module.__doc__ or "").strip():
            missing.append(module_name)
        for attr, obj in vars(module).items():
            if attr.startswith("_") or not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            if obj.__module__ == module_name and not (obj.__doc__ or "").strip():
                missing.append(f"{module_name}.{attr}")
    assert not missing, f"public names without a docstring: {missing}"


def test_every_top_level_name_is_in_the_reference():
    index = (ROOT / "docs" / "reference" / "index.md").read_text()
    assert all(f"[`{name}`]" in index for name in quantgraph.__all__)


def test_the_site_builds_strictly(tmp_path):
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent))
    assert mkdocs, "mkdocs is not installed: pip install -e '.[docs]' (make test installs it)"
    done = subprocess.run([mkdocs, "build", "--strict", "--quiet", "-d", str(tmp_path / "site")], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, env={"NO_MKDOCS_2_WARNING": "1",
                                                                              "PATH": "/usr/bin:/bin",
                                                                              "HOME": str(tmp_path)})
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    broken = broken_tutorial_links(tmp_path / "site")
    assert not broken, broken


def broken_tutorial_links(site: Path) -> list[str]:
    """The relative links of the tutorials (notebooks) that lead nowhere in the built ``site``: a
    page that is not there, or an anchor that is not an id on it.  mkdocs checks the Markdown pages'
    links; the notebooks' cells reach the site through nbconvert, unchecked."""
    from urllib.parse import urljoin, urlparse

    broken = []
    for page in sorted((site / "tutorials").glob("*/index.html")):
        html = page.read_text()
        cells = "".join(re.findall(r'<div class="jp-RenderedHTMLCommon jp-RenderedMarkdown[^"]*"[^>]*>(.*?)</div>',
                                   html, re.S))
        assert cells, f"{page}: no Markdown cells found (has mkdocs-jupyter's HTML changed?)"
        for href in sorted(set(re.findall(r'href="([^"]+)"', cells))):
            if href.startswith(("http://", "https://", "mailto:", "#")):
                continue
            url = urlparse(urljoin(f"/tutorials/{page.parent.name}/", href))
            target = site / url.path.lstrip("/")
            target = target / "index.html" if url.path.endswith("/") else target
            if not target.is_file() or (url.fragment and f'id="{url.fragment}"' not in target.read_text()):
                broken.append(f"{page.parent.name}: {href}")
    return broken
