# The two commands of the README. Both set up what is missing first.
#   make run   the main job on 2 MPI ranks: the joint meshes and pictures,
#              then the 3D hinge growth simulation (resumes if stopped)
#   make test  the linter (ruff, env/lint), then the test suite, serially and on 2 MPI ranks
# Other simulations: make simulate CONFIG=paralysis-2d (a name from runs/ or a path).
# PYTEST_ARGS passes options to pytest, e.g. make test PYTEST_ARGS="-k hertz".

RANKS ?= 2
PYTEST_ARGS ?=
OUT ?= out
CONFIG ?= hinge-3d

.PHONY: setup run test lint meshes simulate

setup:
	@env/setup

run: setup meshes simulate

simulate: setup
	env/run mpirun -n $(RANKS) python3 -m runs.simulate $(CONFIG) --out $(OUT) --resume

meshes: setup
	env/run mpirun -n $(RANKS) python3 -m runs.mesh_gallery --out $(OUT)/meshes

lint:
	env/lint check .

test: setup lint
	env/run python3 -m pytest --color=no $(PYTEST_ARGS)
	env/run mpirun -n $(RANKS) env/mpi-pytest $(PYTEST_ARGS)
