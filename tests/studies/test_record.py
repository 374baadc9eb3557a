"""granmix validate --record: a set's validation written into its provenance."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import ConfigError
from tests.studies.test_validation import analysed


def _my_set(tmp_path: Path) -> Path:
    from granmix.model.coefficients import SHIPPED_DIR

    mine = tmp_path / "mine.yaml"
    mine.write_text((SHIPPED_DIR / "granmix-chute-v2.yaml").read_text().replace("name: granmix-chute-v2", "name: mine", 1))
    return mine


def test_the_record_quotes_the_validations_own_rms_and_crossing_and_round_trips(tmp_path: Path) -> None:
    from granmix.cli import main
    from granmix.model.coefficients import load_coefficients

    mine = _my_set(tmp_path)
    before = load_coefficients(mine)
    runs = [analysed(tmp_path, f"r{k}", x, 0.015, R_rho=r) for k, (x, r) in enumerate([(0.62, 1.0), (0.44, 3.0)])]
    figure = tmp_path / "map.png"
    figure.write_bytes(b"png")
    assert main(["validate", *map(str, runs), "--coefficients", str(mine), "--record", str(mine),
                 "--record-figure", str(figure), "-o", str(tmp_path / "val")]) == 0
    after = load_coefficients(mine)
    text = after.provenance["validation"]
    cases = pd.read_csv(tmp_path / "val" / "cases.csv")
    rms = float(np.sqrt(np.mean((cases["xbar_l_model"] - cases["xbar_l_dem"]) ** 2)))  # computed here, not read
    assert f"{rms:.3f} over all heap cases (2," in text
    cross = pd.read_csv(tmp_path / "val" / "crossings.csv").iloc[0]
    # the DEM's crossing of two cases is the straight line's zero between them
    dem = 1.0 + 2.0 * 0.12 / (0.12 + 0.06)
    assert cross["R_rho_dem"] == pytest.approx(dem, abs=1e-3)
    assert f"R_d 1.5 at 40 cm: DEM {dem:.2f} (" in text and f"set {cross['R_rho_model']:.2f}" in text
    assert str(figure) in text and "validation.png" in text
    # the surfaces and the rest of the provenance are untouched, and the description shows it
    rest = lambda prov: {k: v for k, v in prov.items() if k != "validation"}  # noqa: E731
    assert rest(after.provenance) == rest(before.provenance) and after.provenance["validation"] != \
        before.provenance.get("validation")
    assert after.surface.keys() == before.surface.keys()
    np.testing.assert_allclose(after.evaluate(1.7, 2.3, warn=False), before.evaluate(1.7, 2.3, warn=False), rtol=1e-12)
    assert "validation: granmix validate" in after.describe()


def test_a_set_not_validated_in_the_run_is_refused_before_anything_is_written(tmp_path: Path, capsys) -> None:
    from granmix.cli import main

    mine = _my_set(tmp_path)
    runs = [analysed(tmp_path, "r0", 0.6, 0.015, R_rho=1.0)]
    assert main(["validate", *map(str, runs), "--coefficients", str(mine), "--record", "granmix-chute-v1",
                 "-o", str(tmp_path / "val")]) != 0
    assert re.search(r"--record granmix-chute-v1: not among the sets this run validates; allowed: .*mine.yaml",
                     capsys.readouterr().err)
    assert not (tmp_path / "val").exists()
    assert main(["validate", *map(str, runs), "--coefficients", str(mine), "--record", str(mine),
                 "--record-figure", str(tmp_path / "nope.png"), "-o", str(tmp_path / "val")]) != 0
    assert "--record-figure " in capsys.readouterr().err and not (tmp_path / "val").exists()


def test_a_record_of_a_set_the_tables_lack_names_the_ones_they_hold() -> None:
    from granmix.studies.record import validation_record

    rms = pd.DataFrame({"coefficients": ["a"], "profile": ["linear"], "min_width_m": [0.0], "rms": [0.1],
                        "cases": [3], "mean_difference": [0.0]})
    with pytest.raises(ConfigError, match="--record b: the set was not validated in this run; allowed: a"):
        validation_record("b", rms, pd.DataFrame(columns=["model", "c_l"]), {}, "2026-01-01")
