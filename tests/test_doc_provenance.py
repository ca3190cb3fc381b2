"""Numbers in the docs name the agent they were measured with: every `<!-- measured: ... -->`
marker's config still resolves to the agent whose hash it records (sopta._config.provenance)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sopta import SoptaError
from sopta._config.provenance import (
    check_markers,
    documents,
    main,
    markers,
    resolved_agent_sha256,
)

ROOT = Path(__file__).resolve().parents[1]


def test_every_measured_number_still_names_the_agent_it_was_measured_with() -> None:
    problems = check_markers(ROOT, documents(ROOT))
    assert not problems, "\n".join(problems)


def test_the_docs_carry_markers_beside_their_measured_tables() -> None:
    found = {
        m.where.split(":")[0]
        for d in documents(ROOT)
        for m in markers(d.read_text(), str(d.relative_to(ROOT)))
    }
    assert {"README.md", "docs/causal_map.md", "docs/places.md", "docs/envs.md"} <= found, found


def _project(tmp_path: Path, learner_alpha: float) -> Path:
    (tmp_path / "docs").mkdir()
    (tmp_path / "exp.yaml").write_text(
        f"extends: {ROOT / 'configs' / 'paper.yaml'}\nname: x\n"
        f"agent:\n  learner: {{alpha: {learner_alpha}}}\n"
    )
    return tmp_path


def test_a_config_that_resolves_to_another_agent_is_caught(tmp_path: Path) -> None:
    root = _project(tmp_path, 0.3)
    sha = resolved_agent_sha256(root / "exp.yaml", "options")
    (root / "README.md").write_text(
        f"| a | table |\n<!-- measured: config=exp.yaml condition=options\n"
        f"  resolved_sha256={sha} commit=abc -->\n"
    )
    assert check_markers(root, documents(root)) == []
    # a change outside the agent (its description) still matches
    (root / "exp.yaml").write_text((root / "exp.yaml").read_text() + "description: same agent\n")
    assert check_markers(root, documents(root)) == []
    (root / "exp.yaml").write_text(
        (root / "exp.yaml").read_text().replace("alpha: 0.3", "alpha: 0.2")
    )
    (problem,) = check_markers(root, documents(root))
    assert problem.startswith("README.md:2: measured at commit abc with exp.yaml condition options")
    assert "python -m sopta._config.provenance exp.yaml options" in problem
    # an override in the marker is part of what was measured
    (root / "README.md").write_text(
        f"<!-- measured: config=exp.yaml condition=options override=agent.learner.alpha=0.3 "
        f"resolved_sha256={sha} commit=abc -->\n"
    )
    assert check_markers(root, documents(root)) == []


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<!-- measured: config=x.yaml condition=o commit=c -->", "missing resolved_sha256"),
        (
            "<!-- measured: config=x.yaml condition=o resolved_sha256=1 commit=c by=me -->",
            "unknown by",
        ),
        ("<!-- measured: config=x.yaml x.yaml -->", "'x.yaml' is not key=value"),
    ],
)
def test_a_malformed_marker_says_where_and_what(text: str, message: str) -> None:
    with pytest.raises(SoptaError, match=f"doc.md:1: measured marker: .*{message}"):
        markers(text, "doc.md")


def test_a_marker_in_a_code_block_is_an_example() -> None:
    text = (
        "```text\n<!-- measured: config=x -->\n```\n\n"
        "<!-- measured: config=a.yaml condition=o resolved_sha256=1 commit=c -->\n"
    )
    (marker,) = markers(text, "doc.md")
    assert (marker.where, marker.config) == ("doc.md:5", "a.yaml")


def test_the_command_prints_the_marker_to_record(capsys: pytest.CaptureFixture[str]) -> None:
    config = str(ROOT / "configs" / "ablations" / "no_privileges.yaml")
    assert main([config, "options"]) == 0
    printed = capsys.readouterr().out
    assert f"resolved_sha256={resolved_agent_sha256(config, 'options')}" in printed
    assert main([config, "no_such_condition"]) == 2
    assert "no condition 'no_such_condition'" in capsys.readouterr().err
