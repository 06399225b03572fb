"""Repository-level checks: notebooks, the environment file, references, the built HTML.

Each rule is a ``*_problems`` function that returns a list of human-readable problems (empty
when the rule holds). The ``test_*`` functions apply them to the repository, and the
``test_rule_*`` functions feed each rule a bad case, so that every check is shown to fail.

The HTML checks (``test_book_html_*``) look at ``build/book/_build/html`` and skip when it is
absent; with ``WAFER_BOOK_HTML=<dir>`` set (``make check-html`` does) a missing build fails.
"""

import ast
import io
import json
import os
import re
import subprocess
import tokenize
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
DEFAULT_HTML = ROOT / "build" / "book" / "_build" / "html"
# Built from pieces so that this file does not contain the strings it looks for.
FORBIDDEN_REFERENCES = ("../" + "shared", "/work/" + "shared")
SKIP_DIRS = {".git", ".venv", "build", "__pycache__", ".pytest_cache", ".ruff_cache"}
LOCAL_MATHJAX = "_static/mathjax/tex-chtml.js"


# --- rules -----------------------------------------------------------------------------------


def notebook_problems(nb: dict) -> list[str]:
    """Problems of a source notebook: outputs, execution counts, the parameters cell."""
    problems = []
    code_cells = [c for c in nb.get("cells", []) if c.get("cell_type") == "code"]
    for i, cell in enumerate(code_cells):
        if cell.get("outputs"):
            problems.append(f"code cell {i} has outputs")
        if cell.get("execution_count") is not None:
            problems.append(f"code cell {i} has execution_count {cell['execution_count']!r}")
        if "papermill" in cell.get("metadata", {}):
            problems.append(f"code cell {i} carries papermill metadata (an executed copy?)")
    if not code_cells:
        return problems + ["no code cell"]
    first = code_cells[0]
    if "parameters" not in first.get("metadata", {}).get("tags", []):
        problems.append("first code cell is not tagged 'parameters'")
    return problems + parameters_cell_problems(_source(first))


def parameters_cell_problems(source: str) -> list[str]:
    """Problems of a parameters cell: each statement ``name: type = value  # comment``."""
    try:
        tree = ast.parse(source)
    except SyntaxError as exc:
        return [f"parameters cell does not parse: {exc}"]
    if not tree.body:
        return ["parameters cell is empty"]
    commented = {
        tok.start[0]
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.COMMENT
    }
    problems = []
    for stmt in tree.body:
        line = source.splitlines()[stmt.lineno - 1].strip()
        if not (isinstance(stmt, ast.AnnAssign) and stmt.value is not None):
            problems.append(f"line {stmt.lineno} is not an annotated assignment: {line!r}")
        elif not commented & set(range(stmt.lineno, stmt.end_lineno + 1)):
            problems.append(f"line {stmt.lineno} has no comment: {line!r}")
    return problems


def environment_problems(text: str) -> list[str]:
    """Problems of environment.txt: every requirement must be an exact ``name==version`` pin."""
    pin = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*(\[[A-Za-z0-9,._-]+\])?==[A-Za-z0-9.+!_-]+$")
    problems = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line and not pin.match(line):
            problems.append(f"environment.txt line {n} is not an exact pin: {raw.strip()!r}")
    return problems


def reference_problems(files: dict[str, bytes]) -> list[str]:
    """Files (path -> content) that refer to the papers' shared folder outside the repo."""
    return [
        f"{path} refers to {needle!r}"
        for path, content in sorted(files.items())
        for needle in FORBIDDEN_REFERENCES
        if needle.encode() in content
    ]


def html_problems(name: str, html: str) -> list[str]:
    """Remote scripts, stylesheets, fonts or media in one HTML page; MathJax not local."""
    parser = _AssetParser()
    parser.feed(html)
    problems = [f"{name}: <{tag}> loads remote {url}" for tag, url in parser.assets if _remote(url)]
    for tag, url in parser.assets:
        path = url.split("?", 1)[0].split("#", 1)[0]
        if tag == "script" and "mathjax" in url.lower() and not path.endswith(LOCAL_MATHJAX):
            problems.append(f"{name}: MathJax not loaded from {LOCAL_MATHJAX}: {url}")
    for css in parser.styles:
        problems += css_problems(name, css)
    return problems


def css_problems(name: str, css: str) -> list[str]:
    """Remote ``url(...)`` or ``@import`` in a stylesheet."""
    urls = re.findall(r"""url\(\s*['"]?([^'")\s]+)""", css)
    urls += re.findall(r"""@import\s+['"]([^'"]+)""", css)
    return [f"{name}: stylesheet loads remote {url}" for url in urls if _remote(url)]


def mathjax_problems(html_dir: Path) -> list[str]:
    """The local MathJax copy must exist and be loaded by the pages that typeset math."""
    problems = []
    if not (html_dir / LOCAL_MATHJAX).is_file():
        problems.append(f"{LOCAL_MATHJAX} missing from {html_dir}")
    if not list((html_dir / "_static/mathjax/output/chtml/fonts").glob("woff-v2/*.woff")):
        problems.append("MathJax CHTML fonts missing")
    loaders = [
        p.name for p in html_dir.rglob("*.html") if LOCAL_MATHJAX in p.read_text(encoding="utf-8")
    ]
    if not loaders:
        problems.append("no page loads the local MathJax")
    return problems


# --- the repository --------------------------------------------------------------------------


def test_notebooks_exist():
    assert NOTEBOOKS, "no notebooks/*.ipynb"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_source_notebook_is_clean_and_parametrised(path):
    problems = notebook_problems(json.loads(path.read_text(encoding="utf-8")))
    assert not problems, f"{path.name}: " + "; ".join(problems)


def test_environment_has_only_exact_pins():
    text = (ROOT / "environment.txt").read_text(encoding="utf-8")
    assert re.search(r"^numpy==", text, flags=re.MULTILINE), "environment.txt does not pin numpy"
    assert not environment_problems(text)


def test_no_file_refers_to_the_shared_folder():
    files = {str(p.relative_to(ROOT)): p.read_bytes() for p in _repository_files()}
    assert "Makefile" in files and "tests/test_repository.py" in files
    assert not reference_problems(files)


def test_pytest_does_not_collect_build_copies():
    # Executed notebooks and staging copies live in build/; pytest must never recurse there.
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    norecurse = re.search(r"^norecursedirs\s*=\s*\[(.*)\]", pyproject, flags=re.MULTILINE)
    assert norecurse and '"build"' in norecurse.group(1)


def test_book_html_has_no_remote_assets():
    html_dir = _html_dir()
    pages = sorted(html_dir.rglob("*.html"))
    assert pages, f"no HTML pages in {html_dir}"
    problems = []
    for page in pages:
        problems += html_problems(str(page.relative_to(html_dir)), page.read_text("utf-8"))
    for css in sorted(html_dir.rglob("*.css")):
        problems += css_problems(str(css.relative_to(html_dir)), css.read_text("utf-8"))
    assert not problems, "\n".join(problems)


def test_book_html_loads_local_mathjax():
    html_dir = _html_dir()
    assert not mathjax_problems(html_dir)
    # Paper B's page typesets the paper's controller equations.
    assert LOCAL_MATHJAX in (html_dir / "paper_b.html").read_text(encoding="utf-8")


# --- each rule fails on a bad case ------------------------------------------------------------


def _notebook(source: str, tags=("parameters",), outputs=(), count=None) -> dict:
    cell = {
        "cell_type": "code",
        "metadata": {"tags": list(tags)},
        "source": source,
        "outputs": list(outputs),
        "execution_count": count,
    }
    return {"cells": [{"cell_type": "markdown", "metadata": {}, "source": "# t"}, cell]}


def test_rule_notebook_accepts_a_good_notebook():
    good = 'seed: int = 0  # random seed\noutput_dir: str = "."  # results folder\n'
    assert notebook_problems(_notebook(good)) == []


@pytest.mark.parametrize(
    ("source", "kwargs", "expected"),
    [
        ("seed = 0  # random seed\n", {}, "not an annotated assignment"),
        ("seed: int = 0\n", {}, "no comment"),
        ("seed: int  # declared only\n", {}, "not an annotated assignment"),
        ("seed: int = 0  # seed\n", {"tags": ()}, "not tagged 'parameters'"),
        ("seed: int = 0  # seed\n", {"count": 3}, "execution_count"),
        ("seed: int = 0  # seed\n", {"outputs": [{"output_type": "stream"}]}, "has outputs"),
        ("seed: int = (\n", {}, "does not parse"),
        ("", {}, "empty"),
    ],
)
def test_rule_notebook_rejects_a_bad_notebook(source, kwargs, expected):
    problems = notebook_problems(_notebook(source, **kwargs))
    assert any(expected in p for p in problems), problems


@pytest.mark.parametrize("line", ["numpy>=2", "numpy", "numpy~=2.4", "-e .", "numpy==2.4,<3"])
def test_rule_environment_rejects_loose_pins(line):
    assert environment_problems(f"# comment\nscipy==1.17.1\n{line}\n")


def test_rule_environment_accepts_exact_pins():
    assert environment_problems("# pins\npip==26.3\njupyter-book==1.0.4.post1\n") == []


def test_rule_references_reject_the_shared_folder():
    bad = {"a.py": b"open('" + FORBIDDEN_REFERENCES[0].encode() + b"/x.txt')", "b.md": b"fine"}
    assert reference_problems(bad) == [f"a.py refers to {FORBIDDEN_REFERENCES[0]!r}"]


@pytest.mark.parametrize(
    "snippet",
    [
        '<script src="https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js"></script>',
        '<link rel="stylesheet" href="http://example.org/a.css">',
        '<link rel="preload" as="font" href="//fonts.example.org/f.woff2">',
        '<img src="https://example.org/fig.png">',
        "<style>@import 'https://fonts.example.org/css';</style>",
        '<style>body { font: url("https://fonts.example.org/f.woff") }</style>',
        '<script src="_static/other/mathjax.js"></script>',
        '<script src="_static/mathjax/core.js?v=6f2070ac"></script>',
    ],
)
def test_rule_html_rejects_remote_assets(snippet):
    assert html_problems("page.html", f"<html><head>{snippet}</head><body></body></html>")


def test_rule_html_accepts_local_assets_and_remote_links():
    page = (
        f'<script src="{LOCAL_MATHJAX}?v=20daa33d"></script>'
        '<link rel="stylesheet" href="_static/a.css">'
        '<a href="https://example.org">a link is not an asset</a>'
    )
    assert html_problems("page.html", page) == []


def test_rule_mathjax_rejects_a_book_without_it(tmp_path):
    (tmp_path / "index.html").write_text('<script src="_static/x.js"></script>')
    assert len(mathjax_problems(tmp_path)) == 3


# --- helpers ---------------------------------------------------------------------------------


class _AssetParser(HTMLParser):
    """Collect (tag, url) of loaded assets and the text of inline <style> elements."""

    def __init__(self):
        super().__init__()
        self.assets: list[tuple[str, str]] = []
        self.styles: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "link" and attrs.get("href"):
            self.assets.append((tag, attrs["href"]))
        elif tag in {"script", "img", "iframe", "source", "audio", "video", "embed"}:
            if attrs.get("src"):
                self.assets.append((tag, attrs["src"]))
        if attrs.get("style"):
            self.styles.append(attrs["style"])
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.styles.append(data)


def _remote(url: str) -> bool:
    return bool(re.match(r"^\s*(https?:)?//", url, flags=re.IGNORECASE))


def _source(cell: dict) -> str:
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else source


def _html_dir() -> Path:
    required = os.environ.get("WAFER_BOOK_HTML")
    html_dir = Path(required) if required else DEFAULT_HTML
    if not html_dir.is_absolute():
        html_dir = ROOT / html_dir
    if not (html_dir / "index.html").is_file():
        if required:
            pytest.fail(f"WAFER_BOOK_HTML={required} but {html_dir}/index.html does not exist")
        pytest.skip(f"book not built ({html_dir} missing); `make check-html` builds and checks it")
    return html_dir


def _repository_files() -> list[Path]:
    """Files git would commit (tracked or untracked, not ignored); a tree walk without git."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
            cwd=ROOT,
            capture_output=True,
            check=True,
        ).stdout
        names = [n for n in out.decode().split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        names = [
            str(p.relative_to(ROOT))
            for p in ROOT.rglob("*")
            if p.is_file() and not SKIP_DIRS & set(p.relative_to(ROOT).parts)
        ]
    return [ROOT / n for n in names if (ROOT / n).is_file()]
