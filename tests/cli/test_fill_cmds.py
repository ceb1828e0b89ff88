"""``geolevel calibrate fill`` on the bundled fill series, and its errors."""

import json
from pathlib import Path

import pytest

from geolevel import catalog
from geolevel.cli import main
from geolevel.container.spec import from_spec

DATA = Path(__file__).resolve().parents[2] / "data" / "calibration" / "beaker-250ml"


@pytest.fixture
def wrong_entry(tmp_path):
    spec = dict(catalog.load("beaker-250ml").spec)
    spec["bottom"] += 3.0
    spec["wall"] += 1.5
    path = tmp_path / "beaker-guess.json"
    path.write_text(json.dumps(spec))
    return path


def test_calibrate_fill_from_a_dataset_writes_a_better_entry(tmp_path, wrong_entry, capsys):
    out = tmp_path / "catalog"
    rc = main(["calibrate", "fill", str(wrong_entry), "--dataset", str(DATA), "--split", "val", "--out", str(out),
               "--rename", "beaker-250ml-lab2", "--json", str(tmp_path / "cal.json")])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "entry written:" in text and "held at the entry: scale" in text
    entry = from_spec(json.loads((out / "beaker-250ml-lab2.json").read_text()))
    assert entry.spec["bottom"] == pytest.approx(1.5, abs=1.0)        # the true base, not the guessed 4.5 mm
    assert entry.spec["wall"] == pytest.approx(1.3, abs=0.5)
    record = entry.spec["calibration"]
    assert record["method"] == "fill" and len(record["samples"]) == 12
    assert record["volume_rms_ml_after"] < 0.2 * record["volume_rms_ml_before"]
    figures = json.loads((tmp_path / "cal.json").read_text())
    assert figures["ok"] and figures["identifiable"]["bottom"] is True


def test_calibrate_fill_needs_exactly_one_image_source(wrong_entry, capsys):
    assert main(["calibrate", "fill", str(wrong_entry)]) == 2
    assert "either as `--samples FILE` or as `--dataset DIR`" in capsys.readouterr().err


def test_calibrate_fill_names_a_missing_samples_file(tmp_path, wrong_entry, capsys):
    assert main(["calibrate", "fill", str(wrong_entry), "--samples", str(tmp_path / "none.json")]) == 2
    assert "none.json" in capsys.readouterr().err


def test_calibrate_fill_checks_where_it_writes_before_the_fit(tmp_path, wrong_entry, capsys):
    afile = tmp_path / "afile.json"
    afile.write_text("{}")
    assert main(["calibrate", "fill", str(wrong_entry), "--dataset", str(DATA), "--split", "val", "--out", str(afile)]) == 2
    assert f"--out {afile} is a file" in capsys.readouterr().err
    assert main(["calibrate", "fill", str(wrong_entry), "--dataset", str(DATA), "--split", "val", "--rename", "../evil"]) == 2
    assert "must be a plain file name" in capsys.readouterr().err
