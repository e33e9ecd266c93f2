"""Parameter loading: the paper's values, overrides, and clear rejection of bad files."""


import pytest

from railmr_mj.model.params import ParamsError, calibration_target, default_params, load_params
from railmr_mj.model.vehicle_full import load_full_params


def write(tmp_path, text):
    path = tmp_path / "p.toml"
    path.write_text(text)
    return path


def test_paper_values_in_si():
    p = default_params()
    assert p.vehicle.mc == 3.96e4 and p.vehicle.V == pytest.approx(200 / 3.6, rel=1e-3)
    assert p.vehicle.htp == -0.452 and p.mr_damper.eta == 190.0
    assert p.damper_controller.N == 6 and isinstance(p.damper_controller.N, int)


def test_objects_are_immutable():
    p = default_params()
    with pytest.raises(Exception):
        p.vehicle.mc = 1.0  # type: ignore[misc]


def test_override_subset_keeps_the_rest(tmp_path):
    p = load_params(write(tmp_path, "[vehicle]\nmc = 4.2e4\n[mr_damper]\nn = 1\n"))
    base = default_params()
    assert p.vehicle.mc == 4.2e4 and p.mr_damper.n == 1.0
    assert p.vehicle.mt == base.vehicle.mt and p.digest() != base.digest()


@pytest.mark.parametrize(
    "text, words",
    [
        ("[vehicle]\nmcc = 1.0\n", ["unknown key 'mcc'", "did you mean 'mc'"]),
        ("[vehicel]\nmc = 1.0\n", ["unknown section [vehicel]", "did you mean 'vehicle'"]),
        ("[vehicle]\nmc = 'heavy'\n", ["mc must be a number"]),
        ("[vehicle]\nmc = true\n", ["mc must be a number"]),
        ("[vehicle]\nmc = nan\n", ["must be finite"]),
        ("[vehicle]\nksz = inf\n", ["must be finite"]),
        ("[vehicle]\nmc = 0.0\n", ["mc must be > 0"]),
        ("[vehicle]\nIcy = -1.0\n", ["Icy must be > 0"]),
        ("[vehicle]\nkpz = -7e5\n", ["kpz must be > 0"]),
        ("[vehicle]\nl = 0\n", ["l must be > 0"]),
        ("[vehicle]\ncsz = -1.0\n", ["csz must be >= 0"]),
        ("[mr_damper]\nc0b = -1.0\n", ["c0b must be >= 0"]),
        ("[damper_controller]\nN = 2.5\n", ["whole number"]),
        ("[vehicle\nmc = 1\n", ["not valid TOML"]),
    ],
)
def test_bad_files_are_rejected_with_a_named_key(tmp_path, text, words):
    with pytest.raises(ParamsError) as info:
        load_params(write(tmp_path, text))
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_missing_file():
    with pytest.raises(ParamsError, match="not found"):
        load_params("/nonexistent/params.toml")


@pytest.mark.slow
def test_cli_rejects_bad_file_with_exit_2_and_one_line(railmr_cli, tmp_path):
    path = write(tmp_path, "[vehicle]\nksz = -2.9e5\n")
    proc = railmr_cli("modes", "--params", path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "ksz must be > 0" in lines[0] and "Traceback" not in proc.stderr


def test_the_calibration_target_is_shipped_data_a_user_file_cannot_change(tmp_path):
    """The paper level's target (docs/model.md §4.9) lives in the shipped data file, outside
    Params: a parameter file cannot set it and parameter digests do not depend on it."""
    assert calibration_target().passive_vertical_rms == 6.9e-3  # m/s², Table 3's Passive
    assert "calibration" not in default_params().to_dict()
    f = tmp_path / "p.toml"
    f.write_text("[calibration]\npassive_vertical_rms = 1.0\n")
    with pytest.raises(ParamsError, match=r"unknown section \[calibration\]"):
        load_params(f)


def test_a_bad_value_names_the_file_it_came_from(tmp_path):
    """A bad value of a vehicle file, or of a full vehicle's parameter file, is refused naming
    that file, not the shipped one it overrides; a device given as a vehicle file is refused as
    not a regular file, not as missing (docs/reliability.md)."""
    vehicle = tmp_path / "mine.toml"
    vehicle.write_text("[vehicle]\nmc = -5.0\n")
    with pytest.raises(ParamsError, match=r"^.*mine\.toml: \[vehicle\] mc must be > 0"):
        load_params(vehicle=str(vehicle))
    full = tmp_path / "full.toml"
    full.write_text("[mr_damper]\nc0a = -1\n")
    with pytest.raises(ParamsError, match=r"full\.toml: \[mr_damper\] c0a must be > 0"):
        load_full_params(full)
    full.write_text("[mr_damper]\nc0a = 20000.0\n[vehicle]\nmc = 40000.0\n")  # good values pass
    assert load_full_params(full).params.mr_damper.c0a == 20000.0
    (tmp_path / "folder.toml").mkdir()
    with pytest.raises(ParamsError, match="not a regular file"):
        load_params(vehicle=str(tmp_path / "folder.toml"))
