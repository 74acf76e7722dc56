"""The documentation site builds with ``mkdocs build --strict`` (no warning) from a copy."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")

from ortho_gym.site import controllers_page, env_page, source_tree, write_site_pages

ROOT = Path(__file__).resolve().parents[2]


def test_every_env_page_carries_its_manual_and_the_controllers_page_every_name() -> None:
    import ortho_gym
    from ortho_gym.baselines.registry import controller_names

    for env_id in ortho_gym.ENV_IDS:
        page = env_page(env_id, None)
        assert f"# {env_id}" in page and "### Action space" in page and "### Rewards" in page
    page = controllers_page()
    assert all(f"## `{name}`" in page for name in controller_names())


def test_the_site_builds_strictly(tmp_path: Path) -> None:
    docs = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", docs, ignore=shutil.ignore_patterns("envs", "controllers.md"))
    written = write_site_pages(docs, pictures=True)
    assert (docs / "envs" / "PolishSphere-v2.png").read_bytes()[:4] == b"\x89PNG"
    assert len([p for p in written if p.suffix == ".md"]) == 9  # 7 envs, index, controllers
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    config["docs_dir"] = str(docs)
    config["site_dir"] = str(tmp_path / "site")
    source = source_tree(ROOT, tmp_path / "src")
    handler = config["plugins"][1]["mkdocstrings"]["handlers"]["python"]
    handler["paths"] = [str(source)]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config), encoding="utf-8")
    mkdocs = [sys.executable, "-m", "mkdocs", "build", "--strict", "-q"]
    result = subprocess.run(
        [*mkdocs, "-f", str(tmp_path / "mkdocs.yml")],
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    for page in ("index.html", "envs/WriteBoard-v2/index.html", "api/index.html"):
        assert (tmp_path / "site" / page).exists(), page
    api = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    assert "ContactEnv" in api and "run_episode" in api
