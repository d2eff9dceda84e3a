"""`gpr eval`'s per-pair CSV: written as each pair is scored, read back as written, resumed after a stop."""

import csv

import pytest
from typer.testing import CliRunner

import gprcli.evaluate
from gprcli.cli import app
from gprcli.errors import InputError
from gprcli.evaluate import CSV_FIELDS, CsvLog, read_csv, write_csv
from gprcli.metrics import PairResult

runner = CliRunner()

RESULTS = [
    PairResult("000/floor_01/pano_2--pano_4", False, 0.25, 1.5, 0.125, 0.2, 0.75, 0.7, 0.9, 0.6, 0.55, 0.5, None,
               0.99, True),
    PairResult("000/floor_01/pano_2--pano_8", True, seconds=0.75,
               reason='the images share too little evidence: "2, of 48", and\na new line', same_partial_room=False),
    PairResult("tour/pano_1--pano_2", False, 1e-17, 179.99999999999997, seconds=3.0, confidence=1.0),
]


def test_the_csv_reads_back_as_it_was_written(tmp_path):
    path = tmp_path / "pairs.csv"
    write_csv(RESULTS, path)
    assert read_csv(path) == RESULTS
    with CsvLog(tmp_path / "log.csv", RESULTS[:1]) as log:
        for result in RESULTS[1:]:
            log.add(result)
    assert (tmp_path / "log.csv").read_bytes() == path.read_bytes()


def test_each_row_is_on_the_disk_as_soon_as_it_is_added(tmp_path):
    path = tmp_path / "sub" / "log.csv"  # its folder is made
    with CsvLog(path) as log:
        assert read_csv(path) == []
        for n, result in enumerate(RESULTS):
            log.add(result)
            assert read_csv(path) == RESULTS[: n + 1]
            assert log.count == n + 1


def test_a_file_that_is_not_an_eval_csv_is_an_input_error(tmp_path):
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="not a gpr eval CSV"):
        read_csv(other)
    bad = tmp_path / "bad.csv"
    with open(bad, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerow({**{k: "" for k in CSV_FIELDS}, "key": "x", "failed": "maybe"})
    with pytest.raises(InputError, match="line 2: failed must be True or False"):
        read_csv(bad)


def test_an_interrupted_eval_keeps_its_pairs_and_resume_goes_on_from_them(zind_sample, tmp_path, monkeypatch):
    csv_path = tmp_path / "pairs.csv"
    args = ["eval", "--zind", str(zind_sample), "--method", "oracle", "--limit", "6", "--csv", str(csv_path)]
    full = runner.invoke(app, args + ["--report", str(tmp_path / "full.json")], catch_exceptions=False)
    assert full.exit_code == 0, full.output
    expected = read_csv(csv_path)
    assert len(expected) == 6

    score_pair = gprcli.evaluate.score_pair
    scored = []

    def stop_at_the_fourth(pair, estimate, seconds):
        if len(scored) == 3:
            raise KeyboardInterrupt
        scored.append(pair.key)
        return score_pair(pair, estimate, seconds)

    monkeypatch.setattr(gprcli.evaluate, "score_pair", stop_at_the_fourth)
    stopped = runner.invoke(app, args, catch_exceptions=False)
    assert stopped.exit_code == 130, stopped.output
    assert "3 of 6 pairs" in stopped.output and "--resume" in stopped.output
    first = read_csv(csv_path)
    assert [r.key for r in first] == [r.key for r in expected[:3]]

    monkeypatch.setattr(gprcli.evaluate, "score_pair", lambda *a: scored.append(a[0].key) or score_pair(*a))
    resumed = runner.invoke(app, args + ["--resume", "--report", str(tmp_path / "resumed.json")],
                            catch_exceptions=False)
    assert resumed.exit_code == 0, resumed.output
    assert "3 already in" in resumed.output
    assert scored == [r.key for r in expected]  # the three kept pairs were not scored again
    rows = read_csv(csv_path)
    assert rows[:3] == first  # kept as they were, their seconds included
    assert [r.key for r in rows] == [r.key for r in expected]
    assert [(r.rot_err_deg, r.iou2d_visible) for r in rows] == [(r.rot_err_deg, r.iou2d_visible) for r in expected]
    import json

    full_summary, resumed_summary = (json.loads((tmp_path / n).read_text()) for n in ("full.json", "resumed.json"))
    for key in ("pairs", "failed", "R_mAA@10", "T_mAA@10", "iou2d_visible"):
        assert resumed_summary[key] == full_summary[key], key


def test_resume_needs_the_csv(zind_sample):
    result = runner.invoke(app, ["eval", "--zind", str(zind_sample), "--method", "oracle", "--resume"])
    assert result.exit_code == 2 and "--resume needs --csv" in result.output
