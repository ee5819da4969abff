"""The report of real tiny runs: pages that parse and hold every picture they
name, the outcome table, a run stopped half way, a missing field file."""

import base64
import contextlib
import html
import html.parser
import io
import json
import math
import pathlib
import shutil
import subprocess

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI
from PIL import Image

from runs import config as run_config
from runs.provenance import code_version
from runs.report import page as report
from runs.report.figures import progress_key
from runs.report.page import ReportError, ReportWarning
from runs.simulate import run

# Coarse 2D runs in whole steps, as tests/test_simulate.py makes them: they
# test the report's pipeline, not the model. Read from files, as a run is, so
# that their config.toml is the file.
COMMON = """[geometry]
kind = "hinge"
dim = 2
capsule = false
mesh = "coarse"
[growth]
integrator = "fixed"
substeps = 1
max_strain_increment = 0.25
"""
RUNS = {
    "bio": COMMON
    + """[poses]
45 = { sagittal_deg = 45.0 }
[[phases]]
kind = "biological"
steps = 2
""",
    "hinge": COMMON
    + """biological_share = 0.8
[poses]
45 = { sagittal_deg = 45.0 }
90 = { sagittal_deg = 90.0 }
120 = { sagittal_deg = 120.0 }
[[phases]]
kind = "static"
steps = 1
poses = ["45"]
[[phases]]
kind = "dynamic"
steps = 1
poses = ["45", "90", "120"]
""",
}
HINGE_FINDINGS = [
    "distal surface slightly concave at the midline",
    "more proximal growth posteriorly than anteriorly",
]


class Page(html.parser.HTMLParser):
    """What a test reads of a page: its images, links, scripts, tables and text."""

    def __init__(self, path: pathlib.Path):
        super().__init__()
        self.images, self.links, self.tags, self.tables, self.text = [], [], set(), [], []
        self.in_cell = False
        self.feed(path.read_text())
        self.close()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.add(tag)
        if tag == "img":
            self.images.append(attrs)
        elif tag == "a":
            self.links.append(attrs["href"])
        elif tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self.tables[-1][-1].append("")
            self.in_cell = True

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.in_cell = False

    def handle_data(self, data):
        self.text.append(data)
        if self.in_cell:
            self.tables[-1][-1][-1] += data

    def outcomes(self) -> list[list[str]]:
        """The rows of the outcome table, without its header."""
        (found,) = [t for t in self.tables if "the paper" in t[0]]
        return found[1:]

    @property
    def all_text(self) -> str:
        return "".join(self.text)


def decoded(image: dict) -> Image.Image:
    """The picture of an <img> embedded as base64, checked against its declared size."""
    head, _, data = image["src"].partition(";base64,")
    assert head in ("data:image/png", "data:image/gif"), head[:40]
    picture = Image.open(io.BytesIO(base64.b64decode(data, validate=True)))
    assert picture.format == head.removeprefix("data:image/").upper()
    assert picture.size == (int(image["width"]), int(image["height"])), image["alt"]
    return picture


def on_rank_zero(comm, work):
    """Change the runs' files on rank 0, the others waiting."""
    if comm.rank == 0:
        work()
    comm.barrier()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A folder of two finished runs (biological-only and a hinge), with its report."""
    comm = MPI.COMM_WORLD
    path = str(tmp_path_factory.mktemp("report")) if comm.rank == 0 else None
    path = pathlib.Path(comm.bcast(path, root=0))
    for name, text in RUNS.items():
        on_rank_zero(comm, lambda: (path / f"{name}.toml").write_text(f'name = "{name}"\n' + text))
        run(run_config.load(path / f"{name}.toml"), path / "runs" / name, comm=comm)
    path = path / "runs"
    built = report.build([path], comm=comm)
    return path, built


def _copy(comm, source: pathlib.Path, target: pathlib.Path, change) -> None:
    def work():
        shutil.copytree(source, target)
        change(target)

    on_rank_zero(comm, work)


def test_pages_parse_and_every_picture_resolves(folder):
    path, built = folder
    assert sorted(built.pages) == sorted(
        [path / "index.html", path / "bio" / "report.html", path / "hinge" / "report.html"]
    )
    index = Page(path / "index.html")
    assert sorted(index.links) == ["bio/report.html", "hinge/report.html"]
    for page_path in built.pages:
        page = Page(page_path)
        # Nothing for a browser to fetch or to run.
        assert not page.tags & {"script", "link", "iframe", "object"}
        assert page.images and all(i["src"].startswith("data:") for i in page.images)
        for image in page.images:
            decoded(image)
        for link in page.links:
            assert (page_path.parent / link).is_file()
    hinge = Page(path / "hinge" / "report.html")
    alts = [i["alt"] for i in hinge.images]
    assert "sigma_h, first dynamic step (step 2)" in alts and "the growing joint" in alts
    animation = decoded(hinge.images[alts.index("the growing joint")])
    assert animation.n_frames == 3  # steps 0, 1, 2
    assert built.problems == {"bio": [], "hinge": []}
    # The driver draws nothing: report.png of each finished run is the report's.
    assert sorted(built.pictures) == [path / "bio" / "report.png", path / "hinge" / "report.png"]


def test_outcome_table_has_the_papers_findings(folder):
    path, _ = folder
    hinge = Page(path / "hinge" / "report.html").outcomes()
    assert [row[0] for row in hinge] == HINGE_FINDINGS
    assert all(row[3] in ("yes", "no") for row in hinge)
    (bio,) = Page(path / "bio" / "report.html").outcomes()
    assert bio[0] == "both joint surfaces stay convex" and bio[3] == "yes"
    index = Page(path / "index.html").outcomes()
    assert [(row[0], row[1]) for row in index] == [("bio", bio[0])] + [
        ("hinge", finding) for finding in HINGE_FINDINGS
    ]


def test_a_rendered_picture_is_not_blank(folder):
    """The sigma_h panels show a field: many colours, far from the white background."""
    path, _ = folder
    page = Page(path / "hinge" / "report.html")
    (sigma,) = [i for i in page.images if i["alt"].startswith("sigma_h, first dynamic")]
    pixels = np.asarray(decoded(sigma).convert("RGB"), dtype=float)
    blank = np.full_like(pixels, 255.0)
    assert blank.std() == 0.0
    assert pixels.std() > 20.0
    drawn = np.any(pixels < 240, axis=-1).mean()
    assert 0.05 < drawn < 0.9


def test_a_run_stopped_half_way_gets_a_page(folder, comm):
    """state.json after step 1 of 2: the page is of step 1, and says so."""
    path, _ = folder

    def stop(target):
        state = json.loads((target / "state.json").read_text())
        state.update(completed_steps=1, mesh="checkpoint/step-0001.msh")
        (target / "state.json").write_text(json.dumps(state))

    stopped = path.parent / "stopped" / "hinge"
    _copy(comm, path / "hinge", stopped, stop)
    built = report.build([stopped], biological=path / "bio", comm=comm)
    assert built.pages == [stopped / "report.html"]
    page = Page(stopped / "report.html")
    assert "stopped: 1 of 2 steps completed" in page.all_text
    assert "sigma_h, first dynamic step (step 2): the run stopped before step 2" in page.all_text
    assert [row[0] for row in page.outcomes()] == HINGE_FINDINGS
    alts = [i["alt"] for i in page.images]
    assert decoded(page.images[alts.index("the growing joint")]).n_frames == 2
    assert built.problems == {"hinge": []}
    assert built.pictures == []  # report.png is of a finished run


def test_a_resumed_run_names_what_it_was_resumed_with(folder, comm):
    """A run stopped after step 1 and resumed: its page's versions name the resume's
    code and ranks beside the start's, since the two may differ."""
    path, _ = folder

    def stop(target):
        state = json.loads((target / "state.json").read_text())
        state.update(completed_steps=1, time_steps=1.0, mesh="checkpoint/step-0001.msh")
        (target / "state.json").write_text(json.dumps(state))

    resumed = path.parent / "resumed" / "hinge"
    _copy(comm, path / "hinge", resumed, stop)
    run(run_config.load(path.parent / "hinge.toml"), resumed, resume=True, comm=comm)
    report.build([resumed], biological=path / "bio", comm=comm)
    rows = [row for t in Page(resumed / "report.html").tables for row in t]
    (made_with,) = [row[1] for row in rows if row[0] == "resumed at 1.0 steps"]
    assert made_with.startswith(f"code {code_version()}, dolfinx {dolfinx.__version__}")
    assert made_with.endswith(f"mpi_ranks {comm.size}")


def test_a_missing_field_file_is_named(folder, comm):
    path, _ = folder
    missing = "fields/step-0002/fields.h5"
    broken = path.parent / "broken" / "hinge"
    _copy(comm, path / "hinge", broken, lambda target: (target / missing).unlink())
    warned = (
        pytest.warns(ReportWarning, match=f"hinge: {missing}: missing")
        if comm.rank == 0
        else contextlib.nullcontext()
    )
    with warned:
        built = report.build([broken], to=path.parent / "pages", comm=comm)
    assert built.problems == {"hinge": [f"{missing}: missing"]}
    page = Page(path.parent / "pages" / "hinge" / "report.html")
    assert f"{missing}: missing" in page.all_text
    assert "sigma_h, first dynamic step (step 2): the files of step 2 are missing" in (
        page.all_text
    )
    # The static step's fields are there: its figure is drawn.
    assert "sigma_h, first static step (step 1)" in [i["alt"] for i in page.images]


def test_report_png_of_a_run(folder, comm):
    path, _ = folder
    config = run_config.load(path / "hinge" / "config.toml")
    written = report.write(path / "hinge", config, comm)
    assert (written is None) == (comm.rank != 0)
    picture = Image.open(path / "hinge" / "report.png")
    assert picture.format == "PNG" and np.asarray(picture.convert("L")).std() > 5.0


def test_nothing_to_report_is_refused(comm, shared_tmp_path):
    empty = shared_tmp_path / "empty"
    on_rank_zero(comm, lambda: empty.mkdir())
    with pytest.raises(ReportError, match=r"empty holds no run \(no <run>/state.json in it\)"):
        report.build([empty], comm=comm)
    with pytest.raises(ReportError, match="nowhere is neither a run"):
        report.build([shared_tmp_path / "nowhere"], comm=comm)


def test_progress_keys_order_sub_steps_before_their_step():
    names = ["step-0002", "step-0001", "step-0002.1", "step-0000", "step-0001.3"]
    assert sorted(names, key=progress_key) == [
        "step-0000",
        "step-0001.3",
        "step-0001",
        "step-0002.1",
        "step-0002",
    ]
    assert progress_key("step-0002") == (2, math.inf)
    with pytest.raises(ValueError, match="'fields.xdmf' is not a step name"):
        progress_key("fields.xdmf")


# -- In a real browser ----------------------------------------------------------------------

CHROMIUM = shutil.which("chromium")

# Injected into a copy of the page: once it has loaded, what the browser made of
# every image goes into the document, which --dump-dom prints; an error thrown by
# the page goes into the title.
CHECK = """<script>
window.onerror = function (message) { document.title = "ERROR " + message; };
window.addEventListener("load", function () {
  var pre = document.createElement("pre");
  pre.id = "browser-check";
  pre.textContent = JSON.stringify(Array.prototype.map.call(document.images, function (i) {
    return {alt: i.alt, complete: i.complete, width: i.naturalWidth, height: i.naturalHeight};
  }));
  document.body.appendChild(pre);
});
</script>"""


def chromium(*args, cwd: pathlib.Path) -> subprocess.CompletedProcess:
    # As root chromium needs --no-sandbox; the environment has no GPU.
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--enable-logging=stderr",
        "--v=0",
        *args,
    ]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on the PATH (JOINT_ENV=host?)")
def test_the_page_in_a_headless_browser(folder, comm, tmp_path):
    """Debian's chromium loads the hinge's page: no error, every image decoded at
    its declared size, and a screenshot that is not blank."""
    if comm.size > 1:
        pytest.skip("one browser, in the serial pass")
    path, _ = folder
    page_path = path / "hinge" / "report.html"
    page = Page(page_path)
    checked = tmp_path / "checked.html"
    checked.write_text(page_path.read_text().replace("</body>", CHECK + "</body>"))

    shown = chromium("--virtual-time-budget=10000", "--dump-dom", checked.as_uri(), cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr[-2000:]
    dom = shown.stdout
    assert "<title>ERROR" not in dom
    start = dom.index('<pre id="browser-check">') + len('<pre id="browser-check">')
    seen = json.loads(html.unescape(dom[start : dom.index("</pre>", start)]))
    declared = [(i["alt"], int(i["width"]), int(i["height"])) for i in page.images]
    assert [(s["alt"], s["width"], s["height"]) for s in seen] == declared
    assert all(s["complete"] for s in seen)
    for line in shown.stderr.splitlines():
        assert "Uncaught" not in line and "Failed to load" not in line, line

    shot = tmp_path / "shot.png"
    taken = chromium(
        "--window-size=1200,1600", f"--screenshot={shot}", page_path.as_uri(), cwd=tmp_path
    )
    assert taken.returncode == 0 and shot.is_file(), taken.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert pixels.shape[:2] == (1600, 1200)
    assert pixels.std() > 10.0


def test_the_sensitivity_table(tmp_path):
    """Each analysis of a sensitivity results file becomes a row that says whether the
    paper's statement holds; a file that is not one is named."""
    results = [
        {
            "name": "density",
            "option": "growth.density",
            "statement": "a linear density changes little",
            "per_value": [{"value": "cubic"}, {"value": "linear"}],
            "holds": False,
            "why": "moved by 0.72 um",
        },
        {
            "name": "capsule",
            "option": "geometry.capsule",
            "statement": "similar patterns of growth",
            "per_value": [{"value": False}, {"value": True}],
            "holds": True,
            "why": "every verdict the same",
        },
    ]
    path = tmp_path / "sensitivity.json"
    path.write_text(json.dumps(results))
    page = tmp_path / "table.html"
    page.write_text(report.page("t", report.sensitivity_table(report.read_sensitivity(path))))
    (found,) = Page(page).tables
    assert found[0] == ["analysis", "option", "values", "the paper", "here", "why"]
    assert [r[0] for r in found[1:]] == ["density", "capsule"]
    assert [r[4] for r in found[1:]] == ["does not hold", "holds"]
    # The values as a run's TOML spells them.
    assert [r[2] for r in found[1:]] == ['"cubic", "linear"', "false, true"]
    path.write_text(json.dumps([{"name": "density"}]))
    with pytest.raises(report.ReportError, match=r"^--sensitivity .*missing: \['holds'"):
        report.read_sensitivity(path)
