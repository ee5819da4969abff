"""The meshes of a run, refined where its poses touch (models/refinement.py).

The zones are read off a mesh of the joint's current shape: for the first
mesh, off a mesh without refinement; for a remesh, off the grown mesh itself.
So the refinement follows the contact as the rudiments grow.
"""

from __future__ import annotations

from mpi4py import MPI

import models
from growth.remesh import remesh
from models.refinement import Zone
from runs.config import RunConfig
from solvers.contact_zones import contact_zones


def loaded_poses(config: RunConfig) -> list[models.Joint]:
    """The joint in every pose that some phase of the run loads, once each."""
    names = dict.fromkeys(name for phase in config.phases for name in phase.poses)
    return [config.joint_at(name) for name in names]


def run_zones(jm: models.JointMesh, config: RunConfig) -> list[Zone]:
    """The contact zones of every loaded pose, on the mesh `jm` (in the start pose)."""
    poses = loaded_poses(config)
    if config.joint.mesh.contact_facets == 0 or not poses:
        return []
    return contact_zones(jm, config.joint, poses, config.loading.indentation_mm)


def rudiments_only(joint: models.Joint) -> models.Joint:
    """The joint a run's own mesh holds: the rudiments. Their capsule is meshed about
    them in each pose (models/capsule.py), so that it never carries an earlier
    pose's motion and never grows."""
    return joint.replace(capsule=None)


def initial_mesh(config: RunConfig, comm: MPI.Comm) -> models.JointMesh:
    """The run's first mesh, of the rudiments, refined about the contact zones of its poses."""
    joint = rudiments_only(config.joint)
    jm = models.create_mesh(joint, comm)
    zones = run_zones(jm, config)
    return models.create_mesh(joint, comm, zones=zones) if zones else jm


def remesh_run(jm: models.JointMesh, config: RunConfig) -> models.JointMesh:
    """A new mesh of the grown joint, refined about the zones of its grown shape."""
    return remesh(jm, run_zones(jm, config))
