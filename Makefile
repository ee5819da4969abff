# The two commands of the README. Both set up what is missing first.
#   make run   the main job on 2 MPI ranks: the joint meshes and pictures, the 2D
#              paper runs at the paper's biological share, their report, then the 3D
#              biological-only run and hinge, and the report again (resuming if stopped)
#   make test  the linter (ruff, env/lint), a run outside the checkout through env/run
#              (env/check-outside), then the test suite, serially and on 2 MPI ranks
# make run-3d: the other 3D paper runs (ball and socket, paralysis), then the report of all.
# Other simulations: make simulate CONFIG=paralysis-2d (a name from runs/ or a path), then
#              the report of that run, $(OUT)/$(RUN)/report.html and report.png; RUN is the
#              run's name, which is its file's as in runs/ (RUN=<name> for another).
# make report: the HTML report of the runs in $(OUT): $(OUT)/index.html (with the table of
#              the sensitivity analyses of benchmarks/results/sensitivity-2d.json),
#              $(OUT)/<run>/report.html and, of a finished run, report.png (docs/report.md).
# The simulations (runs.simulate) compute and write their results only; `main` and
# `simulate` call the report (runs.report) once they are done.
# PYTEST_ARGS passes options to pytest, e.g. make test PYTEST_ARGS="-k hertz".

RANKS ?= 2
PYTEST_ARGS ?=
OUT ?= out
CONFIG ?= hinge-2d-share80
RUN ?= $(basename $(notdir $(CONFIG)))
# The main job: biological-only growth and the paper's joints, with a visible mechanical part;
# in 2D all of them, in 3D the hinge (its time: README.md), the rest in run-3d.
MAIN ?= biological-2d hinge-2d-share80 ball_and_socket-2d-share80 paralysis-2d-share80
MAIN_3D ?= biological-3d hinge-3d-share80
MORE_3D ?= ball_and_socket-3d-share80 paralysis-3d-share80
REPORT = env/run mpirun -n $(RANKS) python3 -m runs.report
SENSITIVITY = --sensitivity benchmarks/results/sensitivity-2d.json

# Grow each run named in $(1), resuming it, stopping at the first that fails.
grow = for c in $(1); do \
	  env/run mpirun -n $(RANKS) python3 -m runs.simulate $$c --out $(OUT) --resume || exit 1; \
	done

.PHONY: setup run run-3d test lint meshes main simulate report

setup:
	@env/setup

run: setup meshes main

# The 2D report first: it is there after a few minutes, before the 3D runs start.
main: setup
	$(call grow,$(MAIN))
	$(REPORT) $(OUT) $(SENSITIVITY)
	$(call grow,$(MAIN_3D))
	$(REPORT) $(OUT) $(SENSITIVITY)

run-3d: setup
	$(call grow,$(MORE_3D))
	$(REPORT) $(OUT) $(SENSITIVITY)

simulate: setup
	env/run mpirun -n $(RANKS) python3 -m runs.simulate $(CONFIG) --out $(OUT) --resume
	$(REPORT) $(OUT)/$(RUN)

meshes: setup
	env/run mpirun -n $(RANKS) python3 -m runs.report.mesh_gallery --out $(OUT)/meshes

report: setup
	$(REPORT) $(OUT) $(SENSITIVITY)

lint:
	env/lint check .

test: setup lint
	env/check-outside
	env/run python3 -m pytest --color=no $(PYTEST_ARGS)
	env/run mpirun -n $(RANKS) env/mpi-pytest $(PYTEST_ARGS)
