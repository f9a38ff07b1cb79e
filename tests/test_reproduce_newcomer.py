"""What a newcomer meets in ``robodyn reproduce`` (issue 21): without a terminal one line per
stage on stderr with its elapsed time and an estimate of what is left, the second part's bar
counting its fits only (item 1); the report opening with a summary whose numbers are
results.json's, one number format per table (item 7); the second part's figures (item 6)."""

from __future__ import annotations

import contextlib
import io
import json
import re

import numpy as np
import pytest

import robodyn.reproduction.reproduce as reproduce_module
from robodyn.reproduction.beyond import BeyondSettings
from robodyn.reproduction.reproduce import ReproductionSettings, reproduce
from robodyn.reproduction.stages import StageLog, format_duration


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_the_training_share_of_the_estimate_follows_the_seeds():
    # issue 20: with --seeds 1 the estimate after the simulations was 2-3 times the time left
    def shares(seeds):
        log, _ = reproduce_module._stage_log(ReproductionSettings(seeds=seeds, beyond=None), False)
        return dict(zip(log.keys, log.shares))

    one, five = shares(1), shares(5)
    train, figures = "paper: train NIIM and IIM", "paper: figures"
    # the shares are normalised: compare the training's with a stage that does not grow
    assert five[train] / five[figures] == pytest.approx(5 * one[train] / one[figures])
    assert one[train] < 0.7 < five[train]


def test_stage_lines_carry_elapsed_time_and_the_share_left():
    clock, stream = FakeClock(), io.StringIO()
    log = StageLog([("simulate", 1.0), ("fits", 3.0)], prefix="robodyn x", stream=stream, clock=clock)
    log.start("simulate")
    clock.now += 10.0
    log.start("fits", "fits (10)")       # a quarter done in 10 s: 30 s left
    clock.now += 10.0
    log.advance(5, 10)                  # 0.25 + 0.75/2 done in 20 s: 12 s left
    log.advance(5, 10)                  # the same count again: no line
    log.advance(6, 10)                  # the next tenth: a line
    clock.now += 100.0
    log.finish()
    assert stream.getvalue().splitlines() == [
        "robodyn x: [1/2] simulate … 0 s elapsed",
        "robodyn x: [2/2] fits (10) … 10 s elapsed, ~30 s left",
        "robodyn x: [2/2] fits: 5 of 10 fits done … 20 s elapsed, ~12 s left",
        "robodyn x: [2/2] fits: 6 of 10 fits done … 20 s elapsed, ~9 s left",
        "robodyn x: done in 2 min",
    ]


def test_a_disabled_log_prints_nothing():
    stream = io.StringIO()
    log = StageLog([("a", 1.0)], prefix="p", stream=stream, enabled=False)
    log.start("a")
    log.advance(1, 2)
    log.finish()
    assert stream.getvalue() == ""


@pytest.mark.parametrize("seconds, text", [(0.4, "0 s"), (89, "89 s"), (150, "2 min"), (3840, "64 min"),
                                           (5400, "1 h 30 min"), (7260, "2 h 01 min")])
def test_durations_read_as_people_say_them(seconds, text):
    assert format_duration(seconds) == text


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny reproduction with its second part, progress left to decide (stderr is no terminal)."""
    bars, stderr = [], io.StringIO()

    class Recorder:
        def __init__(self, *, total, desc, **kwargs):
            self.total, self.n = total, 0
            bars.append({"desc": desc, "total": total, "lines_before": stderr.getvalue().count("\n"),
                         "counts": [], "disabled": kwargs.get("disable")})

        def update(self, step):
            self.n += step
            bars[-1]["counts"].append(self.n)

        def close(self):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.close()

    beyond = BeyondSettings(seeds=1, epochs=3, period=4.0, train_periods=2, starts=1, time_budget=5.0,
                            test_duration=1.5, controllers=("smc-sat",), kinds=("IIM", "RigidBody"))
    out = tmp_path_factory.mktemp("stages") / "results"
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stderr(stderr):
        patch.setattr(reproduce_module, "progress_bar", Recorder)
        reproduce(ReproductionSettings(seeds=1, epochs=2, beyond=beyond), out, progress=None)
    print(f"tiny reproduction written to {out}")
    return out, stderr.getvalue(), bars


def test_without_a_terminal_every_stage_is_a_line_with_elapsed_time_and_time_left(tiny_run):
    _, text, _ = tiny_run
    lines = text.splitlines()
    stages = [line for line in lines if re.match(r"robodyn reproduce: \[\d/8\] ", line) and " of " not in line]
    assert [int(re.search(r"\[(\d)/8\]", line).group(1)) for line in stages] == list(range(1, 9))
    assert "second part: fit and evaluate 4 models" in stages[6]
    for line in stages:
        assert re.search(r" … (\d+ h )?\d+ (s|min) elapsed", line), line
    for line in stages[1:]:  # an estimate once a stage has finished
        assert re.search(r", ~(\d+ h )?\d+ (s|min) left$", line), line
    assert re.fullmatch(r"robodyn reproduce: done in (\d+ h )?\d+ (s|min)", lines[-1])


def test_the_second_parts_bar_counts_its_fits_only(tiny_run):
    _, text, bars = tiny_run
    second = [bar for bar in bars if bar["desc"] == "beyond the paper"]
    assert len(second) == 1
    bar = second[0]
    assert bar["total"] == 4  # IIM paper/zoh, RigidBody paper/zoh: its fits, nothing else
    assert bar["counts"] and bar["counts"][-1] == 4 and all(c <= 4 for c in bar["counts"])
    # made when the fits begin, after the stage line that announces them
    announced = text.splitlines().index(next(line for line in text.splitlines() if "[7/8]" in line))
    assert bar["lines_before"] == announced + 1
    assert all(b["disabled"] for b in bars)  # the lines instead of the bars


# ------------------------------------------------------------------ the summary and the tables

def _mean(values) -> float:
    return float(np.mean(np.asarray(values, dtype=float)))


def _bullet_numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[+-]\d+)?", line.split("):", 1)[-1])]


def test_the_report_opens_with_a_summary_of_both_parts_whose_numbers_are_the_results(tiny_run):
    out, _, _ = tiny_run
    results = json.loads((out / "results.json").read_text())
    report = (out / "report.md").read_text()
    headings = re.findall(r"^## .+$", report, flags=re.MULTILINE)
    assert headings[0] == "## Summary"
    summary = report[report.index("## Summary"):report.index(headings[1])]
    bullets = [line for line in summary.splitlines() if line.startswith("- ")]

    def check(start: str, expected: list[float]) -> None:
        (line,) = [b for b in bullets if b.startswith(start)]
        got = _bullet_numbers(line)
        np.testing.assert_allclose(got, expected, rtol=6e-3)  # three significant digits shown

    floors = results["floors"]
    for kind in ("NIIM", "IIM"):
        check(f"- {kind} Qav on paper-test", [
            _mean(results["robodyn"][kind]["test"]["Qav_deg"]), _mean(results["paper"][kind]["test"]["Qav_deg"]),
            _mean(floors["naive"]["test"]["Qav_deg"]), _mean(floors["oracle"]["test"]["Qav_deg"])])
    part = results["beyond"]
    floor = part["floors"]["smc-sat"]["held-out excitation"]
    rigid = part["models"]["smc-sat"]["zoh"]["RigidBody"][0]["held-out excitation"]
    oracle = np.asarray(floor["oracle_zoh"]) / np.asarray(floor["naive"])
    check("- RigidBody, zoh: one-step skill", [_mean(rigid["skill"]), 1.0, _mean(oracle)])
    check("- RigidBody, zoh: closed loop", [max(rigid["closed_loop_max_deg"]), max(floor["closed_loop_true_deg"])])


NUMBER = re.compile(r"-?\d+\.\d+e[+-]\d+|-?\d+\.\d+|-?\d+")


def _kind(token: str) -> str:
    if "e" in token:
        return "exponent, 3 digits" if re.fullmatch(r"-?\d\.\d{2}e[+-]\d+", token) else f"exponent {token}"
    return f"fixed, {len(token.split('.')[1]) if '.' in token else 0} decimals"


def test_every_table_of_the_report_has_one_number_format(tiny_run):
    out, _, _ = tiny_run
    report = (out / "report.md").read_text()
    tables = re.findall(r"(?:^\|.*\|\n)+", report, flags=re.MULTILINE)
    assert len(tables) >= 4 + 1 + 3 * 2  # Table 2's four, the excitation, three per test set
    for table in tables:
        rows = [line.strip("|").split("|") for line in table.splitlines()[2:]]
        kinds = {_kind(token) for row in rows for cell in row[1:]
                 if not re.search(r"[a-df-zA-Z]", cell) for token in NUMBER.findall(cell)}
        assert len(kinds) == 1, (kinds, table)


# ------------------------------------------------------------------ the second part's figures

def test_the_second_part_draws_its_skill_and_its_closed_loop_against_time(tiny_run):
    out, _, _ = tiny_run
    results = json.loads((out / "results.json").read_text())
    files = {entry["file"] for entry in results["figures"]}
    assert {"beyond_skill.png", "beyond_closed_loop.png"} <= files
    report = (out / "report.md").read_text()
    for name in ("beyond_skill.png", "beyond_closed_loop.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"- `{name}`: " in report
    # the curve drawn keeps the peaks: its largest value is the table's worst joint
    for d in ("paper", "zoh"):
        run = results["beyond"]["models"]["smc-sat"][d]["RigidBody"][0]["held-out excitation"]
        curve = run["closed_loop_worst_series"]
        assert len(curve["t_s"]) == len(curve["deg"]) <= 200
        assert np.isclose(max(curve["deg"]), max(run["closed_loop_max_deg"]), rtol=1e-12)
