"""The study report: every number in its tables equals the one computed here from the runs' CSV/JSON
files; the HTML is self-contained and opens in a real headless browser without errors."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import rlstudy
from rlstudy.study.runner import read_status, run_cell, write_study_files
from rlstudy.study.spec import load_study

pytest.importorskip(
    "rliable", reason="the report needs rliable: pip install -c constraints.txt -e '.[report]'"
)

SMOKE = Path(__file__).resolve().parents[2] / "studies" / "smoke.yaml"


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    """The smoke study, plus a made-up intrinsic method "fake" for DQN: copies of dqn-none's runs with
    the seeds swapped and seed 0's final evaluation changed, so every IM section has data."""
    out = tmp_path_factory.mktemp("report") / "smoke"
    study = load_study(SMOKE)
    write_study_files(study, out, 1.0)
    for cell in study.cells:  # in this process, one after another: no process start-up per cell
        assert run_cell(cell.as_dict(), str(out), study.base, study.spec.eval.model_dump(), 1) == 0
    cells = json.loads((out / "cells.json").read_text())
    extra = []
    for c in cells["cells"]:
        if c["algo"] != "dqn":
            continue
        fake = dict(c, intrinsic="fake", id=c["id"].replace("dqn-none", "dqn-fake"))
        other = c["id"][:-1] + str(1 - c["seed"])
        shutil.copytree(out / other, out / fake["id"])
        status = read_status(out / fake["id"])
        path = out / fake["id"] / status["final_eval"]["path"]
        final = json.loads(path.read_text())
        if c["seed"] == 0:
            final["mean_return"] += 100.0
            counts = final["action_counts"]
            counts["0"], counts["1"] = counts["0"] + counts["1"] // 2, counts["1"] - counts["1"] // 2
            shares = np.array([counts["0"], counts["1"]], float) / (counts["0"] + counts["1"])
            final["action_entropy"] = float(-(shares * np.log(shares)).sum())
        path.write_text(json.dumps(final))
        extra.append(fake)
    cells["cells"] += extra
    (out / "cells.json").write_text(json.dumps(cells))
    return out


def md_table(md: str, first_header: str, header_word: str) -> list[dict[str, str]]:
    """The rows of the first table whose header starts with ``first_header`` and holds ``header_word``."""
    lines = md.splitlines()
    for i, line in enumerate(lines):
        cols = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| ") and cols[0] == first_header and header_word in cols:
            rows = []
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    break
                rows.append(dict(zip(cols, [c.strip() for c in row.strip("|").split("|")], strict=True)))
            return rows
    raise AssertionError(f"no table with {header_word!r}")


def finals(study: Path, variant: str) -> list[dict]:
    out = []
    for seed in (0, 1):
        run = study / "CartPole-v1" / variant / f"s{seed}"
        out.append(json.loads((run / read_status(run)["final_eval"]["path"]).read_text()))
    return out


def iqm(x: list[float]) -> float:
    """25% trimmed mean, by hand: drop floor(n/4) from each end."""
    v = sorted(x)
    k = int(len(v) * 0.25)
    return float(np.mean(v[k : len(v) - k]))


def test_report_numbers_equal_the_runs(study) -> None:
    paths = rlstudy.report(study)
    md = (study / "report" / "report.md").read_text()
    assert {p.name for p in paths} >= {"report.md", "report.html", "report.json"}
    perf = {r["algo-IM"]: r for r in md_table(md, "env", "IQM")}
    assert set(perf) == {"ppo-none", "dqn-none", "dqn-fake"}
    for variant, row in perf.items():
        scores = [f["mean_return"] for f in finals(study, variant)]
        assert row["seeds"] == "2"
        assert row["mean"] == f"{np.mean(scores):.2f}"
        assert row["IQM"] == f"{iqm(scores):.2f}"
        low, high = (float(v) for v in row["IQM 95% CI"].strip("[]").split(","))
        assert min(scores) - 0.01 <= low <= high <= max(scores) + 0.01
    # behaviour: entropy from the JSONs, divergence from the action counts
    beh = {r["algo-IM"]: r for r in md_table(md, "env", "action entropy (nats)")}
    for variant in perf:
        ent = [f["action_entropy"] for f in finals(study, variant)]
        assert beh[variant]["action entropy (nats)"] == f"{np.mean(ent):.3f}"
        distinct = [f["distinct_states"] for f in finals(study, variant)]
        assert beh[variant]["distinct states"] == f"{np.mean(distinct):.1f}"
    js = []
    for f, g in zip(finals(study, "dqn-fake"), finals(study, "dqn-none"), strict=True):
        p = np.array([f["action_counts"][k] for k in ("0", "1")], float)
        q = np.array([g["action_counts"][k] for k in ("0", "1")], float)
        p, q = p / p.sum(), q / q.sum()
        m = (p + q) / 2
        js.append(
            0.5 * sum(a * math.log(a / b) for a, b in zip(p, m, strict=True) if a > 0)
            + 0.5 * sum(a * math.log(a / b) for a, b in zip(q, m, strict=True) if a > 0)
        )
    assert beh["dqn-fake"]["JS divergence from no-IM twin"] == f"{np.mean(js):.4f}"
    assert beh["dqn-none"]["JS divergence from no-IM twin"] == "-"
    # probability of improvement: the share of (fake, none) seed pairs where fake is higher
    x = [f["mean_return"] for f in finals(study, "dqn-fake")]
    y = [f["mean_return"] for f in finals(study, "dqn-none")]
    pairs = [1.0 if a > b else 0.5 if a == b else 0.0 for a in x for b in y]
    (imp,) = md_table(md, "algo", "P(IM > none)")
    assert (imp["algo"], imp["IM"], imp["envs"], imp["seeds"]) == ("dqn", "fake", "1", "2")
    assert imp["P(IM > none)"] == f"{np.mean(pairs):.3f}"
    # on- vs off-policy: the change in final return and in action entropy that "fake" makes to DQN
    (onoff,) = md_table(md, "env", "change in final return")
    assert (onoff["kind"], onoff["seeds"]) == ("off-policy", "2")
    assert onoff["change in final return"] == f"{np.mean(x) - np.mean(y):.2f}"
    ent_x = [f["action_entropy"] for f in finals(study, "dqn-fake")]
    ent_y = [f["action_entropy"] for f in finals(study, "dqn-none")]
    assert onoff["change in action entropy"] == f"{np.mean(ent_x) - np.mean(ent_y):.3f}"
    # cost from status.json
    cost = {r["cell"]: r for r in md_table(md, "cell", "steps per second")}
    assert len(cost) == 6
    for cell, row in cost.items():
        status = read_status(study / cell)
        assert row["steps"] == str(status["steps"]) == "2048"
        assert row["wall time (s)"] == f"{status['wall_s']:.1f}"
        assert row["steps per second"] == f"{status['steps'] / status['wall_s']:.0f}"
    # the sentences follow the numbers
    best = max(perf.values(), key=lambda r: float(r["IQM"]))
    assert f"On CartPole-v1, {best['algo-IM']} has the highest IQM ({best['IQM']}" in md
    assert "No cell failed." in md
    # report.json holds the same tables
    tables = json.loads((study / "report" / "report.json").read_text())
    assert len(tables["performance"]["rows"]) == 3


def test_report_html_is_self_contained(study) -> None:
    rlstudy.report(study, study / "r2")
    page = (study / "r2" / "report.html").read_text()
    md = (study / "r2" / "report.md").read_text()
    pngs = re.findall(r"!\[[^]]*\]\(([^)]+\.png)\)", md)
    assert len(pngs) >= 4 and all((study / "r2" / p).is_file() for p in pngs)
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert len(srcs) == len(pngs)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "http://" not in page and "https://" not in page


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


PROBE = """<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(String(e.message || e.type)), true);
const _err = console.error; console.error = (...a) => { window.__errors.push(a.join(' ')); _err(...a); };
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).length;
  const p = document.createElement('pre'); p.id = 'probe';
  p.textContent = JSON.stringify({images: imgs.length, broken: bad, errors: window.__errors});
  document.body.appendChild(p);
});
</script>"""


def test_report_opens_in_headless_chromium(study, tmp_path) -> None:
    browser = _chromium()
    if browser is None:
        pytest.skip("headless browser check needs chromium: apt-get install -y chromium")
    rlstudy.report(study, study / "r3")
    page = (study / "r3" / "report.html").read_text()
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("<head>", "<head>" + PROBE, 1))
    flags = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--allow-file-access-from-files",
        "--virtual-time-budget=5000",
    ]
    dom = subprocess.run([*flags, "--dump-dom", probed.as_uri()], capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom.stdout, re.S)
    assert found, dom.stderr[-2000:]
    probe = json.loads(found.group(1).replace("&quot;", '"'))
    assert probe["images"] >= 4 and probe["broken"] == 0 and probe["errors"] == [], probe
    shot = tmp_path / "shot.png"
    page_path = study / "r3" / "report.html"
    subprocess.run(
        [*flags, "--window-size=1200,1600", f"--screenshot={shot}", page_path.as_uri()],
        capture_output=True,
        timeout=120,
    )
    import matplotlib.image

    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[0] >= 1000 and pixels[..., :3].std() > 0.02  # not blank
