"""Bad input: every kind gives exit 2 and a message naming the TOML key and the reason."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from saltation_cli.cli import app

runner = CliRunner()
INLINE = """kind = "inline"
spheres = [
  { position = [0.0005, 0.0005, 0.0005] },
  { position = [0.0015, 0.0005, 0.0015] },
]"""


def validate_json(path):
    result = runner.invoke(app, ["validate", str(path), "--json"])
    return result.exit_code, json.loads(result.stdout)


def validate_text(path):
    result = runner.invoke(app, ["validate", str(path)])
    return result.exit_code, result.output


def errors_of(path) -> list[str]:
    code, obj = validate_json(path)
    assert code == 2, obj
    assert obj["valid"] is False
    return [f"{e['path']}: {e['message']}" for e in obj["errors"]]


def test_base_case_is_valid(make_case):
    code, obj = validate_json(make_case())
    assert code == 0, obj["errors"]
    assert obj["valid"] is True
    assert obj["derived"]["particles"] == {"total": 2, "fixed": 0, "mobile": 2}


def test_unknown_key(make_case):
    errs = errors_of(make_case(("cells = [32, 32, 32]", "cells = [32, 32, 32]\ncell = 3")))
    assert errs == ["grid.cell: unknown key; did you mean 'cells'?"]


def test_wrong_type(make_case):
    errs = errors_of(make_case(("density = 1000.0", 'density = "water"')))
    assert errs == ["fluid.density: expected a number, got 'water'"]


def test_negative_length(make_case):
    errs = errors_of(make_case(("lengths = [0.002,", "lengths = [-0.002,")))
    assert errs == ["domain.lengths[0]: must be > 0, got -0.002"]


def test_missing_required_section(make_case):
    text = "[fluid]\ndensity = 1000.0\nkinematic_viscosity = 1.0e-6\n"
    errs = errors_of(make_case((text, "")))
    assert errs == ["fluid: required, but missing"]


def test_malformed_toml_gives_line_and_column(make_case):
    path = make_case(("[grid]", "[grid"))
    code, out = validate_text(path)
    assert code == 2
    assert "malformed TOML" in out
    assert "line 11" in out and "column" in out
    assert "Traceback" not in out


def test_unknown_phase_kind(make_case):
    errs = errors_of(make_case(('kind = "simulate"', 'kind = "warmup"')))
    assert len(errs) == 1
    assert errs[0].startswith("phases[0]: unknown kind 'warmup'; expected one of")
    assert "'les_spinup'" in errs[0]


def test_odd_periodic_face(make_case):
    errs = errors_of(make_case(('x_high = "periodic"', 'x_high = "no_slip"')))
    assert errs == [
        "domain.boundaries.x_high: periodic faces come in pairs: x_low is periodic"
        " but x_high is 'no_slip'"
    ]


def test_grid_not_divisible_by_les_factor(make_case):
    phases = '[[phases]]\nkind = "simulate"\nduration = 1.0e-3\n'
    pipeline = (
        '[[phases]]\nkind = "les_spinup"\nduration = 1.0e-3\n\n'
        '[[phases]]\nkind = "interpolate"\n\n' + phases
    )
    path = make_case((phases, pipeline), ("[grid]", "[grid]\nles_coarsening = 3"))
    errs = errors_of(path)
    assert errs == [
        "grid.les_coarsening: the grid 32x32x32 is not divisible by 3 along x (32), y (32), z (32)"
    ]


def test_sphere_outside_the_domain(make_case):
    errs = errors_of(make_case(("[0.0015, 0.0005, 0.0015]", "[0.0015, 0.0021, 0.0015]")))
    assert len(errs) == 1
    assert errs[0].startswith(
        "particles.source.spheres[1].position: sphere 1 is outside the domain along y"
    )


def test_nonexistent_sphere_file(make_case, tmp_path):
    errs = errors_of(make_case((INLINE, 'kind = "file"\npath = "nowhere.txt"')))
    assert errs == [f"particles.source.path: sphere file not found: {tmp_path / 'nowhere.txt'}"]


def test_sphere_file_with_a_bad_line(make_case, tmp_path):
    (tmp_path / "bed.txt").write_text(
        "# x y z D\n0.0005 0.0005 0.0005 0.001\n\n0.0015 0.0005 O.0015 0.001\n"
    )
    errs = errors_of(make_case((INLINE, 'kind = "file"\npath = "bed.txt"')))
    assert errs == [
        "particles.source.path: bed.txt line 4: not a number in '0.0015 0.0005 O.0015 0.001'"
    ]


@pytest.mark.parametrize("value", ["1.2", "0.0", "-0.5"])
def test_restitution_outside_unit_interval(make_case, value):
    errs = errors_of(make_case(("restitution = 0.9", f"restitution = {value}")))
    assert len(errs) == 1
    assert errs[0].startswith("particles.material.restitution: must be")
    assert f"got {float(value)}" in errs[0]


def test_cells_per_diameter_below_8(make_case):
    errs = errors_of(make_case(("cells = [32, 32, 32]", "cells_per_diameter = 4")))
    assert errs == ["grid.cells_per_diameter: must be >= 8, got 4"]


def test_cells_too_coarse_for_the_spheres(make_case):
    errs = errors_of(make_case(("cells = [32, 32, 32]", "cells = [8, 8, 8]")))
    assert errs == ["grid.cells: D/dx must be >= 8, got 4"]


def test_d_over_dx_between_8_and_12_is_a_warning(make_case):
    code, obj = validate_json(make_case(("cells = [32, 32, 32]", "cells = [20, 20, 20]")))
    assert code == 0
    assert [w["path"] for w in obj["warnings"]] == ["grid.cells"]
    assert "D/dx = 10 is below 12" in obj["warnings"][0]["message"]


def test_overlapping_spheres(make_case):
    errs = errors_of(make_case(("[0.0015, 0.0005, 0.0015]", "[0.0009, 0.0005, 0.0005]")))
    assert len(errs) == 1
    assert errs[0].startswith("particles.source.spheres[0].position: sphere 0 and sphere 1 overlap")
    assert "0.6 D" in errs[0]


def test_overlap_across_a_periodic_face(make_case):
    # x = 0.0001 and x = 0.0019 are 0.2 mm apart through the periodic face x = 0
    errs = errors_of(
        make_case(
            ("[0.0005, 0.0005, 0.0005]", "[0.0001, 0.0005, 0.0005]"),
            ("[0.0015, 0.0005, 0.0015]", "[0.0019, 0.0005, 0.0005]"),
        )
    )
    assert len(errs) == 1 and "overlap by 0.8 D" in errs[0]


def test_negative_duration(make_case):
    errs = errors_of(make_case(("duration = 1.0e-3", "duration = -1.0")))
    assert errs == ["phases[0].duration: must be > 0, got -1.0"]


def test_duration_in_T_without_friction_velocity(make_case):
    errs = errors_of(
        make_case(
            ("[forcing]\nbody_force = [0.5, 0.0, 0.0]\n", ""),
            ("duration = 1.0e-3", "duration_T = 2.0"),
        )
    )
    assert len(errs) == 1
    assert errs[0].startswith("phases[0].duration_T: T = d/u_tau is undefined here")


def test_dt_and_cfl_together(make_case):
    errs = errors_of(make_case(("dt = 1.0e-5", "dt = 1.0e-5\ncfl = 0.3")))
    assert errs == ["numerics: give only one of dt, cfl; got dt, cfl"]


def test_interpolate_without_les_spinup(make_case):
    errs = errors_of(make_case(("[[phases]]", '[[phases]]\nkind = "interpolate"\n\n[[phases]]')))
    assert errs == ["phases[0].kind: 'interpolate' must follow 'les_spinup' directly"]


def test_every_error_is_reported_at_once(make_case):
    errs = errors_of(
        make_case(
            ("density = 1000.0", "density = -1.0"),
            ("restitution = 0.9", "restitution = 2.0"),
            ("cells = [32, 32, 32]", "cells = [32, 32, 32]\nbogus = 1"),
        )
    )
    assert sorted(e.split(":")[0] for e in errs) == [
        "fluid.density",
        "grid.bogus",
        "particles.material.restitution",
    ]


def test_missing_case_file(tmp_path):
    code, out = validate_text(tmp_path / "absent.toml")
    assert code == 2
    assert "case file not found" in out


def test_text_output_names_key_and_exits_2(make_case):
    code, out = validate_text(make_case(("density = 1000.0", "density = -1.0")))
    assert code == 2
    assert "fluid.density: must be > 0, got -1.0" in out
    assert "Traceback" not in out


def test_history_spheres_must_name_spheres_of_the_bed(make_case):
    errs = errors_of(make_case(("[numerics]", "[output]\nhistory_spheres = [0, 99]\n\n[numerics]")))
    assert any(e.startswith("output.history_spheres[1]: no sphere 99") for e in errs), errs


GENERATED = """kind = "generator"
count = 4
crest_height = 0.0015"""


def test_bed_crest_above_the_domain_top(make_case):
    errs = errors_of(make_case((INLINE, GENERATED.replace("0.0015", "0.02"))))
    assert errs == [
        "particles.source.crest_height: the bed crest 0.02 m is at or above the domain top"
        " (domain.lengths[1] = 0.002 m): no flow above the bed"
    ]
    code, obj = validate_json(make_case((INLINE, GENERATED), name="ok.toml"))
    assert code == 0, obj["errors"]


def test_a_case_larger_than_the_machines_memory_is_a_warning(make_case, monkeypatch):
    from saltation_cli.config import resolve

    code, obj = validate_json(make_case())
    need = obj["derived"]["memory_bytes"]
    assert code == 0 and not [w for w in obj["warnings"] if "memory" in w["message"]]
    monkeypatch.setattr(resolve, "machine_memory_bytes", lambda: need // 2)
    code, obj = validate_json(make_case())
    assert code == 0
    (warning,) = [w for w in obj["warnings"] if "memory" in w["message"]]
    assert warning["path"] == "grid.cells"
    assert "more than this machine's" in warning["message"]


@pytest.mark.parametrize("density", ["500.0", "1000.0"])
def test_spheres_not_heavier_than_the_fluid_are_a_warning(make_case, density):
    code, obj = validate_json(make_case(("density = 2650.0", f"density = {density}")))
    assert code == 0, obj["errors"]
    paths = [w["path"] for w in obj["warnings"]]
    assert paths == ["particles.material.density"]
    word = "lighter" if density == "500.0" else "as dense"
    assert word in obj["warnings"][0]["message"]


@pytest.mark.parametrize(
    ("old", "new", "expect"),
    [
        (
            "[numerics]",
            "[run]\nseed = true\n\n[numerics]",
            "run.seed: expected a whole number, got true",
        ),
        ("density = 1000.0", "density = false", "fluid.density: expected a number, got false"),
    ],
)
def test_a_boolean_is_no_number(make_case, old, new, expect):
    assert errors_of(make_case((old, new))) == [expect]


def test_a_boolean_is_still_a_boolean(make_case):
    spheres = INLINE.replace("0.0005] }", "0.0005], fixed = true }").replace(
        "0.0015] }", "0.0015], fixed = false }"
    )
    flag = '[particles.mobility]\nrule = "flag"\n\n[numerics]'
    code, obj = validate_json(make_case((INLINE, spheres), ("[numerics]", flag)))
    assert code == 0, obj["errors"]
    assert obj["derived"]["particles"] == {"total": 2, "fixed": 1, "mobile": 1}
