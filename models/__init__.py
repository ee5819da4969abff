"""Joint geometries (Gmsh) and their dolfinx meshes."""

from models.frame import Frame
from models.kinds import KINDS, JointKind
from models.layout import layout
from models.mesh import JointMesh, MeshError, create_mesh
from models.parameters import (
    CAPSULE_TISSUE,
    CARTILAGE,
    Capsule,
    Joint,
    Kinematics,
    Material,
    MeshSize,
    Plate,
    Rudiment,
    ball_and_socket,
    hinge,
    paralysis,
)
from models.tags import Body, Surface
from models.validation import ParameterError

__all__ = [
    "Body",
    "CAPSULE_TISSUE",
    "CARTILAGE",
    "Capsule",
    "Frame",
    "Joint",
    "JointKind",
    "KINDS",
    "Kinematics",
    "JointMesh",
    "Material",
    "MeshError",
    "MeshSize",
    "ParameterError",
    "Plate",
    "Rudiment",
    "Surface",
    "ball_and_socket",
    "create_mesh",
    "hinge",
    "layout",
    "paralysis",
]
