"""The built site shows no raw reStructuredText, no retired env id and no internal wording.

The site is built once per module (``mkdocs build --strict`` from a copy of ``docs/``, as
``tests/site/test_site.py`` does); every HTML page's visible text (tags, scripts and styles
removed) is searched for the patterns of :data:`PROBLEMS`.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")

ROOT = Path(__file__).resolve().parents[2]

#: What must not appear in the visible text of a built page, by kind.
PROBLEMS: dict[str, re.Pattern[str]] = {
    "sphinx role": re.compile(r":(?:func|class|mod|data|attr|meth):"),
    "rst table rule": re.compile(r"^[ \t]*=+(?:[ \t]+=+)+[ \t]*$", re.MULTILINE),
    "retired env id": re.compile(r"[A-Za-z]-v[01]\b"),
    "internal wording": re.compile(r"shared/design|NOTATION\.md|last session|the round's|KVM"),
}


def visible_text(page: str) -> str:
    """An HTML page's text as a reader sees it: no tags, scripts or styles; entities decoded."""
    page = re.sub(r"<(script|style)\b.*?</\1>", "", page, flags=re.DOTALL)
    return html.unescape(re.sub(r"<[^>]+>", "", page))


def problems(site: Path) -> dict[str, list[str]]:
    """``{"<page> · <kind>": [excerpt, ...]}`` for every match of :data:`PROBLEMS` in ``site``."""
    found: dict[str, list[str]] = {}
    for page in sorted(site.rglob("*.html")):
        text = visible_text(page.read_text(encoding="utf-8"))
        for kind, pattern in PROBLEMS.items():
            for match in pattern.finditer(text):
                excerpt = text[max(0, match.start() - 40) : match.end() + 40].replace("\n", " ")
                found.setdefault(f"{page.relative_to(site)} · {kind}", []).append(excerpt)
    return found


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site built from a copy of ``docs/`` with its generated pages (no pictures)."""
    from ortho_gym.site import source_tree, write_site_pages

    tmp = tmp_path_factory.mktemp("site")
    docs = tmp / "docs"
    shutil.copytree(ROOT / "docs", docs, ignore=shutil.ignore_patterns("envs", "controllers.md"))
    write_site_pages(docs, pictures=False)
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    config["docs_dir"] = str(docs)
    config["site_dir"] = str(tmp / "site")
    for plugin in config["plugins"]:
        if isinstance(plugin, dict) and "mkdocstrings" in plugin:
            plugin["mkdocstrings"]["handlers"]["python"]["paths"] = [
                str(source_tree(ROOT, tmp / "src"))
            ]
    (tmp / "mkdocs.yml").write_text(yaml.safe_dump(config), encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(tmp / "mkdocs.yml")],
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        timeout=300,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return tmp / "site"


def test_the_patterns_catch_what_they_name() -> None:
    text = visible_text("<p>see :func:`f` and</p>\n<p>====  ===\n  a   b\n====  ===</p>")
    assert PROBLEMS["sphinx role"].search(text) and PROBLEMS["rst table rule"].search(text)
    assert PROBLEMS["retired env id"].search("OrthoGym/PolishSphere-v0")
    assert not PROBLEMS["retired env id"].search("OrthoGym/PolishSphere-v2, the ids' -v0")
    assert not PROBLEMS["rst table rule"].search("x = y == z")


def test_no_page_shows_raw_rst_a_retired_id_or_internal_wording(site: Path) -> None:
    found = problems(site)
    counts = {key: len(excerpts) for key, excerpts in found.items()}
    assert not found, (counts, {key: excerpts[:2] for key, excerpts in found.items()})


def test_a_role_becomes_an_optional_cross_reference_named_in_full() -> None:
    from ortho_gym.site import in_module, rewrite_roles

    text = rewrite_roles(
        "see :func:`~ortho_gym.a.f` and :class:`Env`, :meth:`~Env\n    .step`.",
        in_module("ortho_gym.m"),
    )
    assert text == (
        'see <autoref identifier="ortho_gym.a.f" optional><code>f</code></autoref> and '
        '<autoref identifier="ortho_gym.m.Env" optional><code>Env</code></autoref>, '
        '<autoref identifier="ortho_gym.m.Env.step" optional><code>step</code></autoref>.'
    )


def test_the_env_manual_is_markdown_a_table_and_a_list_of_arguments() -> None:
    from ortho_gym.site import _manual

    manual = _manual()
    assert "| index | size | observation" in manual and "\n- robot, surface, path, force:" in manual
    assert not PROBLEMS["sphinx role"].search(manual)
    assert not PROBLEMS["rst table rule"].search(manual)


def test_every_env_page_opens_with_its_own_description() -> None:
    import ortho_gym
    from ortho_gym.envs.registration import DESCRIPTIONS
    from ortho_gym.site import env_page

    assert set(DESCRIPTIONS) == set(ortho_gym.ENV_IDS)
    pages = {env_id: env_page(env_id, "x.png") for env_id in ortho_gym.ENV_IDS}
    for env_id, page in pages.items():
        description = page.index(DESCRIPTIONS[env_id])
        assert description < page.index("![") < page.index("## Manual"), env_id
    assert "helical" in pages["OrthoGym/GrindCylinder-v2"]
    assert "*ortho*" in pages["OrthoGym/WriteBoard-v2"] and "8 N" in pages["OrthoGym/WriteBoard-v2"]
    assert len(set(DESCRIPTIONS.values())) == len(DESCRIPTIONS)
