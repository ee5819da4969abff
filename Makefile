# The two commands of the README. Both set up what is missing first.
#   make run   the main job, on 2 MPI ranks
#   make test  the test suite, serially and on 2 MPI ranks
# PYTEST_ARGS passes options to pytest, e.g. make test PYTEST_ARGS="-k hertz".

RANKS ?= 2
PYTEST_ARGS ?=
OUT ?= out

.PHONY: setup run test meshes

setup:
	@env/setup

run: setup meshes

meshes: setup
	env/run mpirun -n $(RANKS) python3 -m runs.mesh_gallery --out $(OUT)/meshes

test: setup
	env/run python3 -m pytest --color=no $(PYTEST_ARGS)
	env/run mpirun -n $(RANKS) env/mpi-pytest $(PYTEST_ARGS)
