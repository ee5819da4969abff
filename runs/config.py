"""One simulation, read from one TOML file and checked before any mesh is built.

A movement pattern is data: a table of named poses and a list of phases, each
phase a number of steps of one kind (static, dynamic or biological) over some
of the poses. Reduced, asymmetric or absent movement needs a new file, not
new code. Every error names the key, its value and the allowed range.

    name = "hinge-3d"
    [geometry]              # models.Joint, at the starting pose
    kind = "hinge"
    dim = 3
    capsule = true          # or false, or { diameter_mm = 10.0, truncation_mm = 4.0,
                            #   cavity_mm = 0.5 }: meshed about the rudiments per pose
    mesh = "default"        # a level (coarse, default, fine), or
                            # { size_mm = 0.05, contact_facets = 8 }
    start_pose = "45"
    [poses]
    45 = { sagittal_deg = 45.0 }
    [[phases]]
    kind = "static"
    steps = 2
    poses = ["45"]
    [solver.contact]        # optional: solvers.contact.ContactParameters
    max_active_set_iterations = 30
    [solver.linear]         # solvers.linear.LinearSolverParameters (not options_prefix)
    max_iterations = 2000
    [solver.growth]         # growth.eigenstrain.EigenstrainParameters (not material)
    max_iterations = 1000
    [solver.quality]        # growth.warp.QualityParameters
    remesh_below = 0.1

The [solver] tables are recorded in the run's config.toml like the rest; their
defaults are the solvers' own.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import re
import tomllib
from dataclasses import dataclass, field

import models
from growth.eigenstrain import EigenstrainParameters
from growth.integrator import StepControl
from growth.parameters import GrowthParameters
from growth.warp import QualityParameters
from models.layout import check_contained, first_touch
from models.parameters import DIRECTIONS, PIVOTS
from models.validation import (
    ParameterError,
    check,
    choice,
    fail,
    known_keys,
    number,
    positive,
    whole,
)
from runs.sandbox import out_of_reach
from solvers.contact import ContactParameters
from solvers.linear import LinearSolverParameters


class ConfigError(ParameterError):
    """A configuration value outside its allowed range; the message names both."""


def _fail(key: str, value, allowed: str):
    fail(key, value, allowed, ConfigError)


def toml_value(value) -> str:
    """A scalar as a run's TOML writes it (`true`, `0.1`, `"rolling"`), for tables that
    name an option's values the way a user sets them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


class _rekeyed:
    """A context in which a ParameterError of a dataclass becomes a ConfigError
    whose key is prefixed with where it sits in the file."""

    def __init__(self, prefix: str):
        self.prefix = prefix

    def __enter__(self):
        return self

    def __exit__(self, kind, error, traceback):
        if isinstance(error, ParameterError) and not isinstance(error, ConfigError):
            raise ConfigError(f"{self.prefix}{error}") from error
        return False


def _number(
    key: str, value, low: float = float("-inf"), high: float = float("inf"), low_open: bool = False
) -> float:
    with _rekeyed(""):
        return float(number(key, value, low, high, low_open=low_open))


def _whole(key: str, value, low: int, high: int) -> int:
    with _rekeyed(""):
        return whole(key, value, low, high)


def _choice(key: str, value, allowed):
    with _rekeyed(""):
        return choice(key, value, allowed)


def _only(key: str, table, allowed) -> dict:
    return known_keys(key, table, allowed, ConfigError)


@dataclass(frozen=True)
class Pose:
    """Distal rudiment orientation (models.Joint angles), degrees."""

    sagittal_deg: float = 0.0
    frontal_deg: float = 0.0

    def __post_init__(self):
        # The joint checks the angles' range in its own pose (models.Joint).
        number("pose.sagittal_deg", self.sagittal_deg)
        number("pose.frontal_deg", self.frontal_deg)


PHASE_KINDS = ("static", "dynamic", "biological")


@dataclass(frozen=True)
class Phase:
    """`steps` growth steps; static: one pose held (compression inhibits growth);
    dynamic: the mean over `poses` (compression promotes it); biological: no load.
    growth: the phase's own time stepping, (key, value) pairs of [growth]'s STEPPING
    keys (growth.integrator.StepControl's) that replace the run's in this phase's
    steps: the phases grow at rates of another kind."""

    kind: str
    steps: int
    poses: tuple[str, ...] = ()
    growth: tuple[tuple[str, object], ...] = ()

    def __post_init__(self):
        choice("phase.kind", self.kind, PHASE_KINDS)
        whole("phase.steps", self.steps, 1, 1000)
        check(
            "phase.poses",
            self.poses,
            isinstance(self.poses, tuple) and all(isinstance(p, str) for p in self.poses),
            "a tuple of pose names",
        )


# The keys of [growth] that a phase may set for its own steps: how they are cut.
STEPPING = tuple(f.name for f in dataclasses.fields(StepControl))


@dataclass(frozen=True)
class Loading:
    """indentation_mm: displacement of the distal loaded end past first touch,
    along the distal rudiment's axis towards the proximal rudiment."""

    indentation_mm: float = 0.010

    def __post_init__(self):
        # Below the rest gap too: parse checks that, knowing the joint.
        positive("loading.indentation_mm", self.indentation_mm)


@dataclass(frozen=True)
class Solvers:
    """The numerical parameters of the solvers of a run ([solver] in the TOML file):
    the contact problem, its Krylov solver, the growth solve and the remesh threshold."""

    contact: ContactParameters = field(default_factory=ContactParameters)
    linear: LinearSolverParameters = field(default_factory=LinearSolverParameters)
    growth: EigenstrainParameters = field(default_factory=EigenstrainParameters)
    quality: QualityParameters = field(default_factory=QualityParameters)


# The keys of each [solver.*] table: the dataclass's fields, less those that are
# not the run's to choose (the public options prefix names the solver's options
# on the command line; the rudiments' material is the geometry's).
SOLVER_TABLES = {
    "contact": ContactParameters,
    "linear": LinearSolverParameters,
    "growth": EigenstrainParameters,
    "quality": QualityParameters,
}
SOLVER_KEYS = {
    name: {f.name for f in dataclasses.fields(kind)} - {"options_prefix", "material"}
    for name, kind in SOLVER_TABLES.items()
}

# A run's name is a folder name below --out: one plain name, never a path.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class RunConfig:
    name: str
    joint: models.Joint  # at the starting pose
    start_pose: str
    poses: dict[str, Pose]
    phases: tuple[Phase, ...]
    growth: GrowthParameters = field(default_factory=GrowthParameters)
    loading: Loading = field(default_factory=Loading)
    solver: Solvers = field(default_factory=Solvers)
    description: str = ""
    source: pathlib.Path | None = None

    @property
    def steps(self) -> int:
        return sum(p.steps for p in self.phases)

    def phase_of_step(self, step: int) -> Phase:
        """The phase of growth step `step` (1-based)."""
        for phase in self.phases:
            if step <= phase.steps:
                return phase
            step -= phase.steps
        raise IndexError(f"step beyond the {self.steps} steps of {self.name}")

    def control_of_step(self, step: int) -> StepControl:
        """The time stepping of growth step `step` (1-based): [growth]'s, with its
        phase's own keys."""
        return dataclasses.replace(self.growth.stepping, **dict(self.phase_of_step(step).growth))

    def joint_at(self, pose: str) -> models.Joint:
        p = self.poses[pose]
        return self.joint.replace(sagittal_deg=p.sagittal_deg, frontal_deg=p.frontal_deg)


def _mesh(value) -> models.MeshSize:
    if isinstance(value, str):
        _choice("geometry.mesh", value, sorted(models.MeshSize.LEVELS))
        return models.MeshSize.level(value)
    _only("geometry.mesh", value, {f.name for f in dataclasses.fields(models.MeshSize)})
    return models.MeshSize(**value)


def _capsule(value) -> models.Capsule | None:
    if isinstance(value, bool):
        return models.Capsule() if value else None
    _only("geometry.capsule", value, {f.name for f in dataclasses.fields(models.Capsule)})
    return models.Capsule(**value)


def _joint(table: dict, pose: Pose) -> models.Joint:
    kw = {k: table[k] for k in ("kind", "dim", "gap_mm") if k in table}
    if "rudiment" in table:
        _only("geometry.rudiment", table["rudiment"], {"radius_mm", "length_mm"})
        kw["rudiment"] = models.Rudiment(**table["rudiment"])
    if "plate" in table:
        _only("geometry.plate", table["plate"], {"radius_mm", "thickness_mm"})
        kw["plate"] = models.Plate(**table["plate"])
    kw["capsule"] = _capsule(table.get("capsule", True))
    kw["mesh"] = _mesh(table.get("mesh", "default"))
    return models.Joint(sagittal_deg=pose.sagittal_deg, frontal_deg=pose.frontal_deg, **kw)


def _solvers(table) -> Solvers:
    _only("solver", table, set(SOLVER_TABLES))
    values = {}
    for name, kind in SOLVER_TABLES.items():
        entries = _only(f"solver.{name}", table.get(name, {}), SOLVER_KEYS[name])
        with _rekeyed(f"solver.{name}."):
            values[name] = kind(**entries)
    return Solvers(**values)


def parse(data: dict, source: pathlib.Path | None = None) -> RunConfig:
    """Check a configuration table and build the RunConfig, or raise ConfigError.

    Args:
        data: the TOML file's table.
        source: the file, if any (its stem is the default name).

    Returns:
        The configuration; every value checked, the capsule (if any) found to
        contain the joint in every pose.
    """
    _only(
        "",
        data,
        {"name", "description", "geometry", "poses", "phases", "growth", "loading", "solver"},
    )
    name = data.get("name", source.stem if source else None)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        _fail(
            "name",
            name,
            "a plain folder name: letters, digits, '.', '_' and '-', "
            "starting with a letter or digit",
        )
    description = data.get("description", "")
    if not isinstance(description, str):
        _fail("description", description, "a string")

    poses_table = data.get("poses", {})
    if not isinstance(poses_table, dict):
        _fail("poses", poses_table, "a table of named poses")
    poses = {}
    for pose_name, p in poses_table.items():
        _only(f"poses.{pose_name}", p, {"sagittal_deg", "frontal_deg"})
        poses[str(pose_name)] = Pose(
            **{k: _number(f"poses.{pose_name}.{k}", v) for k, v in p.items()}
        )

    phases_list = data.get("phases")
    if not isinstance(phases_list, list) or not phases_list:
        _fail("phases", phases_list, "a non-empty list of [[phases]] tables")
    phases = []
    for i, ph in enumerate(phases_list):
        key = f"phases[{i}]"
        _only(key, ph, {"kind", "steps", "poses", "growth"})
        kind = _choice(f"{key}.kind", ph.get("kind"), PHASE_KINDS)
        steps = _whole(f"{key}.steps", ph.get("steps"), 1, 1000)
        names = ph.get("poses", [])
        if not isinstance(names, list) or any(
            not isinstance(n, str) or n not in poses for n in names
        ):
            _fail(f"{key}.poses", names, f"a list of names from [poses]: {sorted(poses)}")
        needed = {"static": (1, 1), "dynamic": (1, 100), "biological": (0, 0)}[kind]
        if not needed[0] <= len(names) <= needed[1]:
            _fail(f"{key}.poses", names, f"{needed[0]} to {needed[1]} poses for a {kind} phase")
        stepping = _only(f"{key}.growth", ph.get("growth", {}), set(STEPPING))
        phases.append(Phase(kind, steps, tuple(names), tuple(sorted(stepping.items()))))

    geometry = data.get("geometry")
    _only(
        "geometry",
        geometry,
        {"kind", "dim", "capsule", "mesh", "gap_mm", "rudiment", "plate", "start_pose"},
    )
    if not poses:
        poses["rest"] = Pose()
    first_loaded = next((p.poses[0] for p in phases if p.poses), next(iter(poses)))
    start = geometry.get("start_pose", first_loaded)
    if not isinstance(start, str) or start not in poses:
        _fail("geometry.start_pose", start, f"a name from [poses]: {sorted(poses)}")

    # The geometry is checked in the rest pose and each pose's angles in the joint under
    # the pose's own key: an angle out of the joint's range is the pose's, not the
    # geometry's, even in the start pose. The containment of the joint in its capsule
    # is checked here, in every pose, and again where a joint is meshed
    # (models.create_mesh).
    with _rekeyed("geometry."):
        rest = _joint(geometry, Pose())
    posed = {}
    for pose_name, p in poses.items():
        with _rekeyed(f"poses.{pose_name}."):
            posed[pose_name] = rest.replace(sagittal_deg=p.sagittal_deg, frontal_deg=p.frontal_deg)
    joint = posed[start]
    with _rekeyed("geometry."):
        check_contained(joint)
    for pose_name, j in posed.items():
        with _rekeyed(f"poses.{pose_name}."):
            check_contained(j)

    growth_table = _only("growth", data.get("growth", {}), set(GrowthParameters.keys()))
    if "weight_per_MPa" in growth_table and "biological_share" in growth_table:
        _fail(
            "growth.biological_share",
            growth_table["biological_share"],
            "only without growth.weight_per_MPa (the share sets the weight)",
        )
    with _rekeyed("growth."):
        growth = GrowthParameters.from_table(growth_table)
    _check_stepping(growth, phases)
    loading_table = _only(
        "loading", data.get("loading", {}), {"indentation_mm", "pivot", "direction"}
    )
    loading = Loading(
        _number(
            "loading.indentation_mm",
            loading_table.get("indentation_mm", Loading.indentation_mm),
            0.0,
            joint.gap_mm,
            low_open=True,
        )
    )
    # The kinematics are the geometry's (where the distal rudiment sits in a pose), read
    # from [loading] as the paper describes them there; "distal_centre" turns about where
    # the start pose puts the distal head.
    kinematics = models.Kinematics(
        pivot=_choice("loading.pivot", loading_table.get("pivot", "proximal_centre"), PIVOTS),
        direction=_choice(
            "loading.direction", loading_table.get("direction", "distal_axis"), DIRECTIONS
        ),
        reference_deg=(joint.sagittal_deg, joint.frontal_deg),
    )
    joint = joint.replace(kinematics=kinematics)
    _check_pressable(joint, phases, poses)
    return RunConfig(
        name=name,
        joint=joint,
        start_pose=start,
        poses=poses,
        phases=tuple(phases),
        growth=growth,
        loading=loading,
        solver=_solvers(data.get("solver", {})),
        description=description,
        source=source,
    )


KINEMATICS_KEYS = ("loading.pivot", "loading.direction")


def with_options(config: RunConfig, options: dict) -> RunConfig:
    """The run with some of its options changed, checked as a file's are.

    Args:
        config: the run.
        options: values by TOML key: "loading.pivot", "loading.direction",
            "geometry.capsule" (true, false or a table, as in a file), or
            "growth.<key>" for any key of [growth] (density, stimulus,
            biological_share, ...: GrowthParameters.keys()).

    Returns:
        The changed run; every loaded pose checked to be pressable.

    Raises:
        ConfigError: an unknown key, a value out of range, or a pose the
            direction cannot press, named.
    """
    growth_keys = {f"growth.{key}" for key in GrowthParameters.keys()}
    _only("options", options, set(KINEMATICS_KEYS) | growth_keys | {"geometry.capsule"})
    kinematics = config.joint.kinematics
    kinematics = models.Kinematics(
        pivot=_choice("loading.pivot", options.get("loading.pivot", kinematics.pivot), PIVOTS),
        direction=_choice(
            "loading.direction",
            options.get("loading.direction", kinematics.direction),
            DIRECTIONS,
        ),
        reference_deg=kinematics.reference_deg,
    )
    changes = {k.removeprefix("growth."): v for k, v in options.items() if k in growth_keys}
    if "weight_per_MPa" in changes:
        changes.setdefault("biological_share", None)  # a weight replaces a share
    with _rekeyed("growth."):
        growth = config.growth.replace(**changes)
    joint = config.joint.replace(kinematics=kinematics)
    if "geometry.capsule" in options:
        joint = joint.replace(capsule=_capsule(options["geometry.capsule"]))
    _check_pressable(joint, config.phases, config.poses)
    return dataclasses.replace(config, joint=joint, growth=growth)


def with_phases(config: RunConfig, phases: tuple[Phase, ...]) -> RunConfig:
    """The run with other phases (their own stepping, say), checked as a file's are.

    Raises:
        ConfigError: a phase's stepping key out of range, named
            (`phases[1].growth.tolerance`).
    """
    _check_stepping(config.growth, phases)
    return dataclasses.replace(config, phases=tuple(phases))


def _check_stepping(growth: GrowthParameters, phases) -> None:
    for i, phase in enumerate(phases):
        with _rekeyed(f"phases[{i}].growth."):
            dataclasses.replace(growth.stepping, **dict(phase.growth))


def _check_pressable(joint: models.Joint, phases, poses: dict) -> None:
    for phase in phases:
        for pose_name in phase.poses:
            p = poses[pose_name]
            with _rekeyed(f"poses.{pose_name}: "):
                posed = joint.replace(sagittal_deg=p.sagittal_deg, frontal_deg=p.frontal_deg)
                first_touch(posed)
                check_contained(posed)


RUNS_FOLDER = pathlib.Path(__file__).parent


def load(name_or_path: str | pathlib.Path) -> RunConfig:
    """A configuration by path, or by name from runs/ (e.g. "hinge-3d")."""
    path = pathlib.Path(name_or_path)
    if not path.suffix:
        path = RUNS_FOLDER / f"{path}.toml"
    if not path.is_file():
        why = out_of_reach(path)
        if why is not None:
            raise ConfigError(f"configuration {str(name_or_path)!r} cannot be read: {why}")
        known = sorted(p.stem for p in RUNS_FOLDER.glob("*.toml"))
        raise ConfigError(
            f"configuration {str(name_or_path)!r} not found: allowed a path or one of {known}"
        )
    with open(path, "rb") as f:
        try:
            data = tomllib.load(f)
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"{path}: not valid TOML: {error}") from error
    return parse(data, path)


def readings(config: RunConfig) -> dict:
    """The run's value of each choice the paper leaves open (docs/model.md), by TOML key."""
    k, c = config.joint.kinematics, config.joint.capsule
    density, law, stepping = config.growth.density, config.growth.law, config.growth.stepping
    return {
        "loading.pivot": k.pivot,
        "loading.direction": k.direction,
        "growth.stimulus": law.stimulus,
        "growth.inhibition": law.inhibition,
        "growth.stimulus_length_mm": law.stimulus_length_mm,
        "growth.support_band_mm": law.support_band_mm,
        "growth.k_per_step": density.k_per_step,
        "growth.density": density.density,
        "growth.xi_one_at": density.xi_one_at,
        "growth.biological_share": law.biological_share,
        "growth.weight_per_MPa": None if law.biological_share is not None else law.weight_per_MPa,
        # Not the paper's, but what a study may raise (runs/batch.py): what ran.
        "growth.integrator": stepping.integrator,
        "growth.substeps": stepping.substeps if stepping.integrator == "fixed" else None,
        "growth.tolerance": stepping.tolerance if stepping.integrator == "heun" else None,
        "geometry.capsule.cavity_mm": None if c is None else c.cavity_mm,
    }


def config_text(config: RunConfig) -> str:
    """What a run's config.toml records: the file as written, what the run overrode
    of it, and, as comments, the reading of every open choice, defaults included."""
    if config.source:
        text = config.source.read_text()
        written = load(config.source)
        for part in ("mesh", "capsule", "phases", "growth", "solver"):
            held = config.joint if part in ("mesh", "capsule") else config
            value = getattr(held, part)
            if value != getattr(written.joint if held is config.joint else written, part):
                shown = value.table() if part == "growth" else value
                text += f"\n# run with the {part} overridden: {shown}\n"
    else:
        text = f"name = {json.dumps(config.name)}\n# built in code, not read from a file\n"
    text += "\n# The paper's open choices as this run read them (docs/model.md):\n"
    for key, value in readings(config).items():
        if value is not None:
            text += f"#   {key} = {json.dumps(value)}\n"
    return text
