"""Every geometric and material default of the joint models, in one place.

Units: mm, N, MPa. Dimensions in the paper are arbitrary (its figures carry a
0.35 mm scale bar next to rudiments of about a millimetre), so the defaults
below are chosen to keep the whole joint well inside the paper's 10 mm
synovial capsule through every pose of the motion; results are read relative
to the initial size.

Coordinates: z is the proximal rudiment's long axis, pointing away from the
joint; x-z is the sagittal (midline) plane, +x anterior; the joint centre,
the middle of the rest gap, is the origin. A 2D model is the sagittal section
with (x, z) of 3D written as (x, y).

Every dataclass checks itself on construction, so a bad value is reported
with its key and allowed range before any Gmsh call.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from models.kinds import ANGLES, KINDS, movers
from models.validation import check, choice, fail, is_number, is_whole, number, positive, whole


@dataclass(frozen=True)
class Material:
    """Linear elastic, isotropic, homogeneous."""

    E_MPa: float
    nu: float

    def __post_init__(self):
        positive("E_MPa", self.E_MPa)
        number("nu", self.nu, -1.0, 0.5, low_open=True, high_open=True)

    @property
    def mu_MPa(self) -> float:
        return self.E_MPa / (2 * (1 + self.nu))

    @property
    def lmbda_MPa(self) -> float:
        return self.E_MPa * self.nu / ((1 + self.nu) * (1 - 2 * self.nu))


CARTILAGE = Material(E_MPa=1.1, nu=0.49)  # embryonic mouse rib (Tanck et al. 2004)
CAPSULE_TISSUE = Material(E_MPa=2.87e-4, nu=0.4)  # Roddy et al. 2011a; McCarty et al. 2011


@dataclass(frozen=True)
class Rudiment:
    """A cylinder of `radius_mm` with a hemispherical articular end; `length_mm`
    runs from the articular tip (apex) to the flat far end."""

    radius_mm: float = 0.5
    length_mm: float = 2.0

    def __post_init__(self):
        positive("rudiment.radius_mm", self.radius_mm)
        number(
            "rudiment.length_mm",
            self.length_mm,
            self.radius_mm,
            low_open=True,
            allowed=f"> rudiment.radius_mm = {self.radius_mm} (the hemispherical end)",
        )


@dataclass(frozen=True)
class Plate:
    """The flat proximal rudiment of the ball and socket (a bone such as the
    pelvis or scapula): a disc of `radius_mm` and `thickness_mm`, its lower
    face the articular surface."""

    radius_mm: float = 1.25
    thickness_mm: float = 0.5

    def __post_init__(self):
        positive("plate.radius_mm", self.radius_mm)
        positive("plate.thickness_mm", self.thickness_mm)


@dataclass(frozen=True)
class Capsule:
    """The synovial capsule: a sphere of `diameter_mm` about the joint centre,
    cut by the planes z = +-`truncation_mm` (fewer elements), with the
    rudiments removed from it. Its size and shape never change. In each pose
    the joint cavity, the capsule within `cavity_mm` of the rudiments' touch
    point, holds no capsule (models/capsule.py): there the rudiments touch
    each other directly."""

    diameter_mm: float = 10.0
    truncation_mm: float = 4.0
    cavity_mm: float = 0.5

    def __post_init__(self):
        positive("capsule.diameter_mm", self.diameter_mm)
        number(
            "capsule.truncation_mm",
            self.truncation_mm,
            0.0,
            self.diameter_mm / 2,
            low_open=True,
            allowed=f"(0, capsule.diameter_mm / 2 = {self.diameter_mm / 2}]",
        )
        number(
            "capsule.cavity_mm",
            self.cavity_mm,
            0.0,
            self.truncation_mm,
            low_open=True,
            high_open=True,
            allowed=f"(0, capsule.truncation_mm = {self.truncation_mm})",
        )


@dataclass(frozen=True)
class MeshSize:
    """The mesh resolution: `size_mm`, the element size at the articular
    surfaces, and `contact_facets`, the number of facets across each contact
    zone (models/refinement.py), where the mesh is refined to resolve the
    contact; 0 refines nothing. The rest of each rudiment gets `far_ratio`
    times `size_mm`, the capsule grades from that up to `capsule_ratio` times
    it away from the rudiments. About a contact zone the fine size holds
    within `contact_margin` zone radii and grows back to `size_mm` by
    `contact_grading` mm of element size per mm of distance.

    The default is the resolution at which the 2D paper runs' midline depths
    and verdicts settle: a contact zone is far narrower than an element of a
    mesh that is not refined there (docs/convergence-2d.md has the study).
    """

    size_mm: float = 0.03125
    contact_facets: int = 16
    far_ratio: float = 1.5
    capsule_ratio: float = 16.0
    contact_margin: float = 1.5
    contact_grading: float = 0.3

    # Named levels (size_mm, contact_facets): from the tests' coarse meshes to
    # production; "fine" is twice the resolution of "default" in both numbers.
    LEVELS = {"coarse": (0.15, 4), "default": (0.03125, 16), "fine": (0.015625, 32)}
    MAX_CONTACT_FACETS = 64

    @classmethod
    def level(cls, name: str) -> "MeshSize":
        if not isinstance(name, str) or name not in cls.LEVELS:
            fail("mesh.level", name, f"{sorted(cls.LEVELS)}")
        size_mm, contact_facets = cls.LEVELS[name]
        return cls(size_mm=size_mm, contact_facets=contact_facets)

    def refined(self, factor: int) -> "MeshSize":
        """`factor` times the resolution in both numbers (h / factor, n x factor)."""
        return dataclasses.replace(
            self, size_mm=self.size_mm / factor, contact_facets=self.contact_facets * factor
        )

    def __post_init__(self):
        # In order: each range may name a value checked before it.
        positive("mesh.size_mm", self.size_mm)
        whole("mesh.contact_facets", self.contact_facets, 0, self.MAX_CONTACT_FACETS)
        number("mesh.far_ratio", self.far_ratio, 1.0)
        number(
            "mesh.capsule_ratio",
            self.capsule_ratio,
            self.far_ratio,
            allowed=f">= mesh.far_ratio = {self.far_ratio}",
        )
        number("mesh.contact_margin", self.contact_margin, 1.0)
        number("mesh.contact_grading", self.contact_grading, 0.0, 2.0, low_open=True)


def is_whole_dim(value) -> bool:
    """2 or 3 as an integer (2.0 is not a dimension)."""
    return is_whole(value) and value in (2, 3)


PIVOTS = ("proximal_centre", "distal_centre", "rolling")
DIRECTIONS = ("distal_axis", "proximal_axis", "centres")


@dataclass(frozen=True)
class Kinematics:
    """How the distal rudiment is placed in a pose and which way it is pressed
    (docs/model.md section 2). The paper says only that "a displacement was
    applied to the lower surface of the distal rudiment towards the proximal
    element, with the angle and position of the displacement determined by the
    type of movement", so each reading is a value here.

    `pivot`: where the distal rudiment turns between poses.
        "proximal_centre": its axis passes through the proximal joint centre
        (the hinge's proximal hemisphere centre; the centre of the plate's face).
        "distal_centre": its own hemisphere centre stays where the reference
        pose puts it under "proximal_centre".
        "rolling": the line of the two head centres bisects the rudiment axes
        (the contact moves by half the pose angle over each head); for the
        plate, the head rolls on the plate without slip.
    `direction`: the displacement of the distal rudiment's loaded end.
        "distal_axis": along its own axis; "proximal_axis": along the proximal
        rudiment's axis; "centres": from the distal head centre towards the
        proximal one (for the plate: along the plate's normal), a normal press.
    `reference_deg`: (sagittal, frontal) of the pose that fixes the pivot of
        "distal_centre" (a run's start pose); None: the joint's own pose.
    """

    pivot: str = "proximal_centre"
    direction: str = "distal_axis"
    reference_deg: tuple[float, float] | None = None

    def __post_init__(self):
        choice("loading.pivot", self.pivot, PIVOTS)
        choice("loading.direction", self.direction, DIRECTIONS)
        if self.reference_deg is not None:
            check(
                "kinematics.reference_deg",
                self.reference_deg,
                isinstance(self.reference_deg, tuple)
                and len(self.reference_deg) == 2
                and all(is_number(a) for a in self.reference_deg),
                "None or (sagittal_deg, frontal_deg)",
            )


@dataclass(frozen=True)
class Joint:
    """One joint configuration in one pose.

    `sagittal_deg` rotates the distal rudiment in the sagittal (x-z) plane:
    0 is aligned with the proximal rudiment, positive swings its shaft towards
    -x (posterior), as in flexion. `frontal_deg` rotates it in the frontal
    (y-z) plane (ball and socket only, 3D only): `kind` names its entry of
    models.kinds.KINDS, which holds the angles it moves in and their limit.
    Where the distal rudiment sits in the pose, and which way it is pressed,
    is `kinematics`; in every pose its head is `gap_mm` from the proximal body.
    """

    kind: str = "hinge"
    dim: int = 3
    rudiment: Rudiment = field(default_factory=Rudiment)
    plate: Plate = field(default_factory=Plate)
    gap_mm: float = 0.2
    sagittal_deg: float = 45.0
    frontal_deg: float = 0.0
    capsule: Capsule | None = field(default_factory=Capsule)
    mesh: MeshSize = field(default_factory=MeshSize)
    kinematics: Kinematics = field(default_factory=Kinematics)

    def __post_init__(self):
        choice("kind", self.kind, KINDS)
        check("dim", self.dim, is_whole_dim(self.dim), "2 or 3")
        for key, cls in (
            ("rudiment", Rudiment),
            ("plate", Plate),
            ("mesh", MeshSize),
            ("kinematics", Kinematics),
        ):
            check(
                key,
                getattr(self, key),
                isinstance(getattr(self, key), cls),
                f"a models.{cls.__name__}",
            )
        check(
            "capsule",
            self.capsule,
            self.capsule is None or isinstance(self.capsule, Capsule),
            "a models.Capsule or None",
        )
        number(
            "gap_mm",
            self.gap_mm,
            0.0,
            self.rudiment.radius_mm,
            low_open=True,
            allowed=f"(0, rudiment.radius_mm = {self.rudiment.radius_mm}]",
        )
        kind = KINDS[self.kind]
        for angle in ANGLES:
            value = getattr(self, angle)
            if angle in kind.moves_in(self.dim):
                number(angle, value, -kind.limit_deg, kind.limit_deg)
            else:
                check(
                    angle,
                    value,
                    is_number(value) and value == 0,
                    f"0 (only {movers(angle)} moves in the {angle.removesuffix('_deg')} plane)",
                )
        number(
            "mesh.size_mm",
            self.mesh.size_mm,
            0.0,
            self.rudiment.radius_mm / 2,
            low_open=True,
            allowed=f"(0, rudiment.radius_mm / 2 = {self.rudiment.radius_mm / 2}]",
        )
        # Whether the capsule contains the joint is checked where a joint is meshed or
        # configured (models.layout.check_contained): it needs the layout of the bodies.

    def replace(self, **changes) -> "Joint":
        return dataclasses.replace(self, **changes)


def hinge(dim: int = 3, angle_deg: float = 45.0, **kw) -> Joint:
    """Two equal rudiments, the distal at `angle_deg` to the vertical proximal."""
    return Joint(kind="hinge", dim=dim, sagittal_deg=angle_deg, **kw)


def ball_and_socket(
    dim: int = 3, sagittal_deg: float = 0.0, frontal_deg: float = 0.0, **kw
) -> Joint:
    """A flat proximal plate opposite a distal rudiment with a hemispherical end."""
    return Joint(
        kind="ball_and_socket", dim=dim, sagittal_deg=sagittal_deg, frontal_deg=frontal_deg, **kw
    )


def paralysis(dim: int = 3, angle_deg: float = 0.0, **kw) -> Joint:
    """The hinge pair, aligned (rigid paralysis); the 2D variant uses -60 degrees."""
    return Joint(kind="paralysis", dim=dim, sagittal_deg=angle_deg, **kw)
