"""End to end on the real chain: generate -> features -> gearcm train -> gearcm evaluate (slow)."""

import json

import pytest

from synth.app.cli import main

SPEC = """
[dataset]
name = "learn-e2e"
seed = 11
design = "grid"
repeats = 1
records_per_shard = 12

[parameters]
crack_level_pct = [0, 10, 20, 30, 40, 50]
crack_angle_deg = [20]
limiting_line = ["parabolic"]
rpm = [900, 1100, 1300]
torque_nm = [10.0]
snr_db = [20.0, "none"]
duration_s = [1.0]
fs_hz = [25600.0]

[split]
by = ["rpm", "torque_nm"]

[output]
channels = ["accel_y", "tach"]
"""


@pytest.mark.slow
def test_generate_features_train_evaluate(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    assert main(["generate", str(spec), str(tmp_path / "ds"), "--no-progress"]) == 0
    assert main(["features", str(tmp_path / "ds"), str(tmp_path / "feat"), "--no-progress",
                 "--no-methods"]) == 0
    capsys.readouterr()
    assert main(["train", str(tmp_path / "feat"), "--out", str(tmp_path / "m"),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_records"] == 36
    assert "shaft_frequency" in summary["features"] and "rpm" not in summary["features"]
    assert main(["evaluate", str(tmp_path / "m"), str(tmp_path / "feat"), "--split",
                 "speed", "--out", str(tmp_path / "rep"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert [f["held_out"] for f in rep["per_condition"]] == ["rpm=900", "rpm=1100", "rpm=1300"]
    # a weak floor (chance is 1/6): the chain carries severity information to unseen speeds
    assert rep["macro_f1"] > 0.5, rep["per_condition"]
    assert (tmp_path / "rep" / "confusion.png").is_file()
