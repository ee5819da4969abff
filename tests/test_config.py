"""Run configurations: every shipped file loads; bad values name key, value and range."""

import copy
import dataclasses
import pathlib
import re
import tomllib

import pytest

import growth
import models
from growth.parameters import GrowthParameters
from models.validation import ParameterError
from runs import config
from runs.config import ConfigError

SHIPPED = sorted(p.stem for p in config.RUNS_FOLDER.glob("*.toml"))


def test_every_paper_simulation_is_shipped():
    for kind in ("hinge", "ball_and_socket", "paralysis", "biological"):
        for dim in (2, 3):
            assert f"{kind}-{dim}d" in SHIPPED
    assert "paralysis-2d-minus60" in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_configurations_load(name):
    c = config.load(name)
    assert c.name == name
    assert c.steps == 10
    assert c.joint.dim == int(name.split("-")[1][0])


def test_movement_patterns_follow_the_paper():
    hinge = config.load("hinge-3d")
    assert [(p.kind, p.steps) for p in hinge.phases] == [("static", 2), ("dynamic", 8)]
    assert [hinge.poses[n].sagittal_deg for n in hinge.phases[1].poses] == [45.0, 90.0, 120.0]
    ball = config.load("ball_and_socket-3d")
    angles = sorted(
        (ball.poses[n].sagittal_deg, ball.poses[n].frontal_deg) for n in ball.phases[1].poses
    )
    assert angles == [(-40, 0), (0, -40), (0, 0), (0, 40), (40, 0)]
    assert [p.kind for p in config.load("paralysis-3d").phases] == ["static"]
    assert config.load("paralysis-2d-minus60").joint.sagittal_deg == -60.0
    assert [p.kind for p in config.load("biological-2d").phases] == ["biological"]
    assert hinge.phase_of_step(2).kind == "static" and hinge.phase_of_step(3).kind == "dynamic"


def base():
    with open(config.RUNS_FOLDER / "hinge-2d.toml", "rb") as f:
        return tomllib.load(f)


def edit(path, value):
    data = copy.deepcopy(base())
    *parents, last = path
    node = data
    for p in parents:
        node = node[p]
    node[last] = value
    return data


@pytest.mark.parametrize(
    "path, value, key",
    [
        (("geometry", "kind"), "knee", "geometry.kind"),
        (("geometry", "dim"), 4, "geometry.dim"),
        (("geometry", "gap_mm"), -0.1, "geometry.gap_mm"),
        (("geometry", "rudiment"), {"radius_mm": 0.0}, "geometry.rudiment.radius_mm"),
        (("geometry", "mesh"), "medium", "geometry.mesh"),
        (("geometry", "mesh"), {"size_mm": -1.0}, "geometry.mesh.size_mm"),
        (
            ("geometry", "capsule"),
            {"diameter_mm": 2.0, "truncation_mm": 1.0},
            "geometry.capsule.diameter_mm",
        ),
        (("geometry", "start_pose"), "30", "geometry.start_pose"),
        (("geometry", "colour"), "red", "geometry.colour"),
        (("poses", "120"), {"sagittal_deg": 170.0}, "poses.120.sagittal_deg"),
        # The start pose's angles are the pose's, not the geometry's.
        (("poses", "45"), {"sagittal_deg": 1e300}, "poses.45.sagittal_deg"),
        (("poses", "45"), {"sagittal_deg": float("nan")}, "poses.45.sagittal_deg"),
        (("poses", "45"), {"sagittal_deg": float("-inf")}, "poses.45.sagittal_deg"),
        (("poses", "45"), {"frontal_deg": 10.0}, "poses.45.frontal_deg"),
        (("poses", "90"), {"sagittal_deg": "ninety"}, "poses.90.sagittal_deg"),
        (("phases",), [], "phases"),
        (("phases", 0, "kind"), "isometric", "phases[0].kind"),
        (("phases", 0, "steps"), 0, "phases[0].steps"),
        (("phases", 0, "steps"), 2.5, "phases[0].steps"),
        (("phases", 0, "poses"), ["45", "90"], "phases[0].poses"),
        (("phases", 1, "poses"), ["45", "60"], "phases[1].poses"),
        (("growth",), {"density": "quadratic"}, "growth.density"),
        (("growth",), {"weight_per_MPa": -1.0}, "growth.weight_per_MPa"),
        (("growth",), {"xi_one_at": "middle"}, "growth.xi_one_at"),
        (("loading",), {"indentation_mm": 0.0}, "loading.indentation_mm"),
        (("loading",), {"indentation_mm": 0.5}, "loading.indentation_mm"),
        (("loading",), {"pivot": "knee"}, "loading.pivot"),
        (("loading",), {"direction": "down"}, "loading.direction"),
        (("loading",), {"spin": 1.0}, "loading.spin"),
        (("growth",), {"stimulus": "tensile"}, "growth.stimulus"),
        (("growth",), {"inhibition": "never"}, "growth.inhibition"),
        (("growth",), {"stimulus_length_mm": -0.1}, "growth.stimulus_length_mm"),
        (("growth",), {"support_band_mm": -0.1}, "growth.support_band_mm"),
        (("growth",), {"k_per_step": 0.0}, "growth.k_per_step"),
        (("growth",), {"k_per_step": "11e3"}, "growth.k_per_step"),
        # Strict types: what passed a range check and broke far from it.
        (("geometry", "dim"), 2.0, "geometry.dim"),
        (("geometry", "rudiment"), {"radius_mm": True}, "geometry.rudiment.radius_mm"),
        (("geometry", "mesh"), {"far_ratio": "1.5"}, "geometry.mesh.far_ratio"),
        (("geometry", "gap_mm"), "0.2", "geometry.gap_mm"),
        (("growth",), {"substeps": 2.0}, "growth.substeps"),
        (("growth",), {"weight_per_MPa": True}, "growth.weight_per_MPa"),
        # A phase's own stepping: the same checks, under the phase's key.
        (("phases", 0, "growth"), {"tolerance": 0.0}, "phases[0].growth.tolerance"),
        (("phases", 1, "growth"), {"integrator": "rk4"}, "phases[1].growth.integrator"),
        (("phases", 0, "growth"), {"density": "linear"}, "phases[0].growth.density"),
        (("phases", 0, "growth"), 0.1, "phases[0].growth"),
        # A name is one folder below --out, never a path out of it.
        (("name",), "..", "name"),
        (("name",), ".", "name"),
        (("name",), "runs/hinge", "name"),
        (("name",), "", "name"),
        (("description",), 3, "description"),
        # The solver tables: each validated by its dataclass, unknown keys named.
        (
            ("solver",),
            {"contact": {"max_active_set_iterations": 0}},
            "solver.contact.max_active_set_iterations",
        ),
        (
            ("solver",),
            {"contact": {"augmented_lagrangian": 1}},
            "solver.contact.augmented_lagrangian",
        ),
        (("solver",), {"linear": {"method": "ilu"}}, "solver.linear.method"),
        (("solver",), {"linear": {"max_iterations": 10.5}}, "solver.linear.max_iterations"),
        (("solver",), {"linear": {"options_prefix": "mine_"}}, "solver.linear.options_prefix"),
        (("solver",), {"growth": {"rtol": 2.0}}, "solver.growth.rtol"),
        (("solver",), {"growth": {"material": "bone"}}, "solver.growth.material"),
        (("solver",), {"quality": {"remesh_below": 1.0}}, "solver.quality.remesh_below"),
        (("solver",), {"quality": {"remesh_above": 0.5}}, "solver.quality.remesh_above"),
        (("solver",), {"multigrid": {}}, "solver.multigrid"),
        (("solver",), {"contact": 3}, "solver.contact"),
    ],
)
def test_bad_values_name_key_value_and_range(path, value, key):
    with pytest.raises(ConfigError, match=rf"^{re.escape(key)} = .* allowed "):
        config.parse(edit(path, value))


def test_a_phase_steps_its_own_steps():
    """A phase's growth table replaces the run's stepping keys in its steps only."""
    data = edit(("phases", 0, "growth"), {"integrator": "fixed", "max_strain_increment": 0.05})
    c = config.parse(data)
    static, dynamic = c.control_of_step(1), c.control_of_step(3)
    assert (static.integrator, static.max_strain_increment) == ("fixed", 0.05)
    assert static.substeps == dynamic.substeps == c.growth.stepping.substeps
    assert dynamic == c.growth.stepping
    assert (dynamic.integrator, dynamic.max_strain_increment) == ("heun", 0.1)


def _table_keys():
    """Every key of the [growth], [loading] and [solver.*] tables, as (table path, key)."""
    yield from ((("growth",), k) for k in GrowthParameters.keys())
    yield from ((("loading",), k) for k in ("indentation_mm", "pivot", "direction"))
    for name, keys in config.SOLVER_KEYS.items():
        yield from ((("solver", name), k) for k in sorted(keys))


@pytest.mark.parametrize(
    "table, key", list(_table_keys()), ids=lambda v: ".".join(v) if isinstance(v, tuple) else v
)
def test_every_table_key_names_itself(table, key):
    """A value of the wrong type under each key of the reference is refused under
    that key's whole path (a string where a number, a choice or a flag belongs)."""
    data = copy.deepcopy(base())
    node = data
    for part in table:
        node = node.setdefault(part, {})
    node[key] = "not-a-value"
    path = ".".join((*table, key))
    with pytest.raises(ConfigError, match=rf"^{re.escape(path)} = .* allowed "):
        config.parse(data)


def _dataclasses_of(package) -> list[type]:
    """The dataclasses defined in the modules of a package."""
    import importlib
    import pkgutil

    found = []
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        found += [
            v
            for v in vars(module).values()
            if dataclasses.is_dataclass(v)
            and isinstance(v, type)
            and v.__module__ == module.__name__
        ]
    return found


@pytest.mark.parametrize("key", list(GrowthParameters.keys()))
def test_each_growth_key_is_one_field_with_one_default_and_one_check(key):
    """A key of [growth] is a field of one dataclass of growth/ (and of none of
    runs/), under its own name; its default is that field's; a bad value is named
    by that dataclass under the key, and by the file under growth.<key>."""
    import runs

    part = GrowthParameters.keys()[key]
    owner = type(getattr(GrowthParameters(), part))
    holders = [
        kind
        for kind in _dataclasses_of(growth) + _dataclasses_of(runs)
        # GrowthParameters's own fields are its parts, not keys.
        if kind is not GrowthParameters and key in {f.name for f in dataclasses.fields(kind)}
    ]
    assert holders == [owner]
    default = next(f.default for f in dataclasses.fields(owner) if f.name == key)
    assert GrowthParameters().table()[key] == default
    with pytest.raises(ParameterError, match=rf"^{key} = 'not-a-value' .* allowed "):
        owner(**{key: "not-a-value"})
    data = copy.deepcopy(base())
    data.setdefault("growth", {}).pop("biological_share", None)
    data["growth"][key] = "not-a-value"
    with pytest.raises(ConfigError, match=rf"^growth\.{key} = 'not-a-value' .* allowed "):
        config.parse(data)


def test_a_direction_that_cannot_press_names_the_pose():
    """Along the proximal axis, the hinge's distal head at 90 degrees (turned about
    the proximal centre) passes beside the proximal rudiment: stopped before any mesh."""
    with pytest.raises(
        ConfigError, match=r"^poses\.90: loading\.direction = 'proximal_axis'.*misses"
    ):
        config.parse(edit(("loading",), {"direction": "proximal_axis"}))
    # Turned about its own head centre, it stays over the proximal head in every pose.
    turned = config.parse(
        edit(("loading",), {"direction": "proximal_axis", "pivot": "distal_centre"})
    )
    assert turned.joint.kinematics.pivot == "distal_centre"


def test_open_readings_reach_the_run():
    data = edit(("loading",), {"pivot": "distal_centre", "direction": "centres"})
    data["growth"] = {
        "stimulus": "compressive",
        "support_band_mm": 0.1,
        "k_per_step": 0.02,
        "inhibition": "stops",
        "stimulus_length_mm": 0.05,
    }
    c = config.parse(data)
    law = c.growth.law
    assert (law.inhibition, law.stimulus_length_mm) == ("stops", 0.05)
    assert c.joint.kinematics == models.Kinematics("distal_centre", "centres", (45.0, 0.0))
    assert c.joint_at("90").kinematics == c.joint.kinematics
    assert (law.stimulus, law.support_band_mm, c.growth.density.k_per_step) == (
        "compressive",
        0.1,
        0.02,
    )


def test_solver_tables_reach_the_parameters():
    data = edit(
        ("solver",),
        {
            "contact": {"max_active_set_iterations": 12, "search_radius_mm": 0.25},
            "linear": {
                "max_iterations": 500,
                "extra_options": {"ksp_norm_type": "unpreconditioned"},
            },
            "growth": {"max_iterations": 400},
            "quality": {"remesh_below": 0.2},
        },
    )
    c = config.parse(data)
    assert (
        c.solver.contact.max_active_set_iterations == 12
        and c.solver.contact.search_radius_mm == 0.25
    )
    assert c.solver.contact.penalty_factor == config.ContactParameters().penalty_factor
    assert c.solver.linear.max_iterations == 500
    assert c.solver.linear.extra_options == {"ksp_norm_type": "unpreconditioned"}
    assert c.solver.growth.max_iterations == 400 and c.solver.quality.remesh_below == 0.2
    # Without the table, the solvers' own defaults.
    assert config.parse(base()).solver == config.Solvers()


def test_containment_is_checked_in_every_pose():
    data = edit(("geometry", "capsule"), {"diameter_mm": 6.5, "truncation_mm": 3.0})
    with pytest.raises(
        ConfigError, match=r"^poses\.120\.capsule\.(diameter|truncation)_mm = .* allowed "
    ):
        config.parse(data)


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="hinge-3d"):
        config.load("no-such-run")


def test_invalid_toml_is_reported(tmp_path: pathlib.Path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        config.load(bad)


def test_other_readings_of_a_shipped_run_are_checked_as_a_file_is():
    hinge = config.load("hinge-2d-share80")
    rolled = config.with_options(
        hinge, {"loading.pivot": "rolling", "loading.direction": "centres"}
    )
    assert rolled.joint.kinematics.reference_deg == hinge.joint.kinematics.reference_deg
    assert (rolled.joint.kinematics.pivot, rolled.growth) == ("rolling", hinge.growth)
    with pytest.raises(ConfigError, match=r"^poses\.120: loading\.direction = 'proximal_axis'"):
        config.with_options(
            hinge, {"loading.pivot": "rolling", "loading.direction": "proximal_axis"}
        )
    with pytest.raises(ConfigError, match=r"^growth\.stimulus = 'both' is out of range"):
        config.with_options(hinge, {"growth.stimulus": "both"})
    with pytest.raises(ConfigError, match=r"loading\.spin"):
        config.with_options(hinge, {"loading.spin": 1.0})
    linear = config.with_options(hinge, {"growth.density": "linear", "growth.weight_per_MPa": 2.0})
    assert (linear.growth.density.density, linear.growth.law.weight_per_MPa) == ("linear", 2.0)
    assert linear.growth.law.biological_share is None
