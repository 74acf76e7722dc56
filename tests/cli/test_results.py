"""The result files of an evaluation: CSV rows, statistics, atomic JSON, run records, traces."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from ortho_gym.envs.metrics import METRIC_KEYS
from ortho_gym.evaluation.results import (
    CSV_COLUMNS,
    EPISODES_FILE,
    RUN_FILE,
    TABLE_NOTE,
    EpisodeWriter,
    RunConfigMismatchError,
    Trace,
    check_run_record,
    format_table,
    read_episodes,
    read_trace,
    statistic,
    summarize,
    summary_json,
    update_run_record,
    write_trace,
)
from ortho_gym.files import read_json, write_json_atomic


def make_row(env: str, controller: str, episode: int, **metrics: object) -> dict[str, object]:
    row: dict[str, object] = {
        "env_id": env,
        "controller": controller,
        "episode": episode,
        "seed": 10 + episode,
        "trial": 0,
        "plant": "{}",
        "wall_time_s": 0.5,
    }
    row.update({k: 1.0 + episode for k in METRIC_KEYS if k != "failure"})
    row["failure"] = None
    row.update(metrics)
    return row


# ---------------------------------------------------------------------------- statistics
def test_statistic_matches_student_t_interval() -> None:
    values = [1.0, 2.0, 4.0, 7.0]
    s = statistic(values)
    mean, std = np.mean(values), np.std(values, ddof=1)
    low, high = stats.t.interval(0.95, len(values) - 1, loc=mean, scale=std / 2.0)
    assert s.n == 4
    assert s.mean == pytest.approx(mean)
    assert s.std == pytest.approx(std)
    assert (s.ci95_low, s.ci95_high) == (pytest.approx(low), pytest.approx(high))


def test_statistic_of_one_value_has_no_spread_and_json_has_no_nan() -> None:
    s = statistic([3.0, math.nan])
    assert s.n == 1 and s.mean == 3.0 and math.isnan(s.std)
    assert s.as_json() == {"mean": 3.0, "std": None, "ci95": [None, None], "n": 1}
    json.dumps(s.as_json(), allow_nan=False)


def test_summary_counts_failures_and_orders_controllers() -> None:
    rows = [
        make_row("E", "b", 0, failure="contact_lost"),
        make_row("E", "b", 1),
        make_row("E", "a", 0),
        make_row("E", "a", 1),
    ]
    groups = summarize(rows, order=("a", "b"))
    assert [(g.controller, g.n, g.failures) for g in groups] == [("a", 2, 0), ("b", 2, 1)]
    assert groups[1].failure_reasons == {"contact_lost": 1}
    data = summary_json(groups, {"seed": 0})
    entry = data["envs"]["E"]["b"]
    assert {"n", "failures", "metrics"} <= set(entry)
    assert entry["metrics"]["rms_tangential_error_mm"]["mean"] == pytest.approx(1.5)
    assert set(entry["metrics"]["rms_force_error_N"]) == {"mean", "std", "ci95", "n"}
    assert "failure" not in entry["metrics"]


def test_table_is_aligned() -> None:
    rows = [make_row("E", "hybrid", 0), make_row("E", "computed_torque", 0, failure="unstable")]
    text = format_table(summarize(rows))
    assert text.rstrip().endswith(TABLE_NOTE)  # what the ± is
    lines = text.rstrip().removesuffix(TABLE_NOTE).rstrip().splitlines()
    assert lines[0] == "E"
    header, rule, *body = lines[1:]
    assert "rms e_t (mm)" in header and "failures" in header
    assert set(rule.strip()) <= {"-", " "}
    # Every column of the rule starts where the header's column starts.
    starts = [i for i in range(1, len(rule)) if rule[i] == "-" and rule[i - 1] == " "]
    for line in body:
        assert all(line[i - 1] == " " for i in starts)
    assert "unstable" in body[1]


# ---------------------------------------------------------------------------- episodes.csv
def test_writer_appends_and_flushes_every_row(tmp_path) -> None:
    path = tmp_path / EPISODES_FILE
    with EpisodeWriter(path) as writer:
        writer.write(make_row("E", "a", 0))
        assert len(read_episodes(path)) == 1  # on disk before the writer closes
    with EpisodeWriter(path) as writer:
        writer.write(make_row("E", "a", 1, failure="force_limit"))
    text = path.read_text()
    assert text.count("env_id") == 1  # one header
    rows = read_episodes(path)
    assert [r["episode"] for r in rows] == [0, 1]
    assert rows[0]["failure"] is None and rows[1]["failure"] == "force_limit"
    assert isinstance(rows[0]["seed"], int) and isinstance(rows[0]["max_force_N"], float)
    assert list(rows[0]) == list(CSV_COLUMNS)


def test_a_row_cut_short_by_a_crash_is_dropped(tmp_path) -> None:
    path = tmp_path / EPISODES_FILE
    with EpisodeWriter(path) as writer:
        writer.write(make_row("E", "a", 0))
    with open(path, "a") as handle:
        handle.write("E,a,1,11,0,0.5")  # no newline: the process died mid-row
    assert [r["episode"] for r in read_episodes(path)] == [0]
    with EpisodeWriter(path) as writer:
        writer.write(make_row("E", "a", 1))
    assert [r["episode"] for r in read_episodes(path)] == [0, 1]


def _write_raw(path, lines: list[str]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as handle:
        handle.write(",".join(CSV_COLUMNS) + "\n")
        for line in lines:
            handle.write(line + "\n")


def _raw_line(row: dict[str, object], **cells: str) -> str:
    values = {k: ("" if v is None else str(v)) for k, v in row.items()}
    values.update(cells)
    return ",".join(values[c] for c in CSV_COLUMNS)


def test_rows_read_back_with_their_values_and_types(tmp_path) -> None:
    path = tmp_path / EPISODES_FILE
    written = [make_row("E", "a", 0, rms_force_error_N=0.125), make_row("E", "b", 3)]
    with EpisodeWriter(path) as writer:
        for row in written:
            writer.write(row)
    rows = read_episodes(path)
    assert rows == written
    assert rows[0]["rms_force_error_N"] == 0.125 and rows[1]["episode"] == 3


def test_empty_cells_are_nan_numbers_and_no_failure(tmp_path) -> None:
    path = tmp_path / EPISODES_FILE
    _write_raw(path, [_raw_line(make_row("E", "a", 0), max_force_N="", failure="")])
    (row,) = read_episodes(path)
    assert math.isnan(row["max_force_N"]) and row["failure"] is None
    assert row["rms_force_error_N"] == 1.0


@pytest.mark.parametrize(
    "cells",
    [
        {"env_id": ""},
        {"controller": ""},
        {"max_force_N": "abc"},
        {"episode": "1.5"},
        {"seed": ""},
    ],
)
def test_a_malformed_row_is_dropped_and_the_rows_after_it_are_read(tmp_path, cells) -> None:
    path = tmp_path / EPISODES_FILE
    good = [make_row("E", "a", 0), make_row("E", "a", 2)]
    _write_raw(
        path,
        [_raw_line(good[0]), _raw_line(make_row("E", "a", 1), **cells), _raw_line(good[1])],
    )
    assert read_episodes(path) == good


def test_a_duplicate_row_keeps_the_first_and_the_rows_after_it_are_read(tmp_path) -> None:
    path = tmp_path / EPISODES_FILE
    first, later = make_row("E", "a", 0), make_row("E", "a", 1)
    again = make_row("E", "a", 0, rms_force_error_N=9.0)
    _write_raw(path, [_raw_line(first), _raw_line(again), _raw_line(later)])
    assert read_episodes(path) == [first, later]
    # The same episode of another env or controller is another row.
    _write_raw(
        path, [_raw_line(first), _raw_line(make_row("F", "a", 0)), _raw_line(make_row("E", "b", 0))]
    )
    assert len(read_episodes(path)) == 3


def test_writer_rejects_an_incomplete_row(tmp_path) -> None:
    with EpisodeWriter(tmp_path / EPISODES_FILE) as writer, pytest.raises(ValueError):
        writer.write({"env_id": "E"})


# ---------------------------------------------------------------------------- JSON, run.json
def test_atomic_json_leaves_no_temp_file_and_keeps_old_content_on_error(tmp_path) -> None:
    path = tmp_path / "x.json"
    write_json_atomic(path, {"a": 1})
    with pytest.raises(ValueError):
        write_json_atomic(path, {"a": math.nan})
    assert read_json(path) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]


def test_run_record_allows_resume_only_with_the_same_identity(tmp_path) -> None:
    identity = {"seed": 0, "env_kwargs": {"duration": 1.0}, "controller_params": {}}
    assert check_run_record(tmp_path, identity, overwrite=False) is False
    with EpisodeWriter(tmp_path / EPISODES_FILE) as writer:
        writer.write(make_row("E", "a", 0))
    run = {"env_ids": ["E"], "controllers": ["a"], "episodes": 1, "trials": 1}
    update_run_record(tmp_path, identity, run)
    assert check_run_record(tmp_path, identity, overwrite=False) is True
    other = {**identity, "seed": 1}
    with pytest.raises(RunConfigMismatchError, match="different configuration"):
        check_run_record(tmp_path, other, overwrite=False)
    assert check_run_record(tmp_path, other, overwrite=True) is False
    assert not (tmp_path / EPISODES_FILE).exists() and not (tmp_path / RUN_FILE).exists()


def test_rows_without_a_run_record_are_not_resumed(tmp_path) -> None:
    with EpisodeWriter(tmp_path / EPISODES_FILE) as writer:
        writer.write(make_row("E", "a", 0))
    with pytest.raises(RunConfigMismatchError, match="--overwrite"):
        check_run_record(tmp_path, {"seed": 0}, overwrite=False)


def test_run_record_keeps_the_union_of_what_ran(tmp_path) -> None:
    identity = {"seed": 0}
    update_run_record(
        tmp_path, identity, {"env_ids": ["E"], "controllers": ["a"], "episodes": 2, "trials": 2}
    )
    update_run_record(
        tmp_path, identity, {"env_ids": ["E"], "controllers": ["b"], "episodes": 1, "trials": 5}
    )
    record = read_json(tmp_path / RUN_FILE)
    assert record["controllers"] == ["a", "b"]
    assert (record["episodes"], record["trials"]) == (2, 5)


# ---------------------------------------------------------------------------- traces
def test_trace_round_trip(tmp_path) -> None:
    t = np.linspace(0.0, 1.0, 5)
    trace = Trace(
        env_id="OrthoGym/X-v0",
        controller="a",
        episode=3,
        trial=2,
        settle_time=0.5,
        time=t,
        tangential_error_mm=t,
        normal_offset_mm=-t,
        force_N=10 * t,
        force_desired_N=10 * t,
        force_error_N=0 * t,
        in_contact=np.ones(5),
        tip=np.ones((5, 3)),
        tip_desired=np.zeros((5, 3)),
    )
    path = write_trace(tmp_path, trace)
    assert path.parent.name == "X-v0" and path.name == "a_ep0003.npz"
    back = read_trace(path)
    assert (back.env_id, back.controller, back.episode, back.trial) == ("OrthoGym/X-v0", "a", 3, 2)
    np.testing.assert_array_equal(back.tip, trace.tip)
    np.testing.assert_array_equal(back.force_N, trace.force_N)
