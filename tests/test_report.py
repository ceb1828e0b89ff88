"""Tests of geolevel.report: the Markdown report of an evaluation run."""

from pathlib import Path

from geolevel.dataset import Dataset
from geolevel.estimate import EstimatorOptions
from geolevel.evaluation import evaluate
from geolevel.report import markdown_report

DATA = Path(__file__).resolve().parents[1] / "data" / "fixtures"


def test_a_run_with_no_estimate_reports_no_medians_rather_than_nan():
    # A window below every level: each container is refused, nothing is answered.
    run = evaluate(Dataset(DATA), "val", EstimatorOptions(height_range=(0.0, 2e-3)), limit=1)
    assert run.metrics["estimated"] == 0
    text = markdown_report({"instances": run.instances, "metrics": run.metrics}, "fixtures", "val")
    assert "nan" not in text.lower()
    assert "|height error| median n/a mm" in text
