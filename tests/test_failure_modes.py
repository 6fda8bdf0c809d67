"""Claims of the "Failure modes" table (docs/failure_modes.md, issue #14 item 7): inputs that used to end in a
traceback or pass silently get one typed error naming what is wrong."""

import subprocess
import sys

import pytest

from wheelrail_env.errors import CalibrationError, ParameterError
from wheelrail_env.estimation.imm import ModelPeaks
from wheelrail_env.physics.creep import ExponentialCurve
from wheelrail_env.recorded.calibration import calibration_from


@pytest.mark.parametrize("peak_creepage", [1e-300, 1e-9, 0.0, -0.01, 1.5])
def test_a_peak_creepage_outside_the_searchable_range_is_a_parameter_error(peak_creepage):
    with pytest.raises(ParameterError, match="peak_creepage"):
        ExponentialCurve.from_peak(0.2, peak_creepage)


@pytest.mark.parametrize("log_mean, log_std", [((100.0, -2.0), (0.3, 0.3)), ((-2.0, -9.0), (0.3, 0.3)),
                                               ((-2.0, -1.0), (0.3, 10.0))])
def test_an_implausible_calibration_is_refused(log_mean, log_std):
    with pytest.raises(ParameterError, match="implausible"):
        ModelPeaks(log_mean, log_std)
    with pytest.raises(CalibrationError, match="implausible"):
        calibration_from({"log_mean": list(log_mean), "log_std": list(log_std)})


def test_a_plausible_calibration_is_taken():
    assert ModelPeaks((-0.9, -3.4), (0.2, 0.5)).n_models == 2


def test_an_absurd_row_interval_is_one_line_and_exit_code_2(tmp_path):
    record = tmp_path / "rec.csv"
    record.write_text("time_s,yaw_rate_rad_s,lateral_accel_m_s2\n" + "".join(
        f"{k * 1e-3},{1e-4 * (k % 7)},{1e-3 * (k % 5)}\n" for k in range(3000)))
    result = subprocess.run([sys.executable, "-m", "wheelrail_env", "estimate", str(record), "--out",
                             str(tmp_path / "out"), "--every", "1e300", "--speed", "20"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "--every" in result.stderr
