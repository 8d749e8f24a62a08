"""The study report: every number in its tables equals the one computed here from the runs' CSV/JSON
files; the HTML is self-contained and opens in a real headless browser without errors."""

from __future__ import annotations

import contextlib
import csv
import json
import math
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import rlstudy
from rlstudy.study import figures, stats
from rlstudy.study import report as report_module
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
        # two seeds give no 95% interval (a bootstrap of two runs is their [min, max])
        assert row["IQM 95% CI"] == row["mean 95% CI"] == "n/a (2 seeds)"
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
    # on- vs off-policy: the change in final return and in action entropy that "fake" makes to DQN,
    # paired by seed
    (onoff,) = md_table(md, "env", "change in final return")
    assert (onoff["kind"], onoff["seeds"], onoff["return 95% CI"]) == ("off-policy", "2", "n/a (2 seeds)")
    assert onoff["change in final return"] == f"{np.mean([a - b for a, b in zip(x, y, strict=True)]):.2f}"
    ent_x = [f["action_entropy"] for f in finals(study, "dqn-fake")]
    ent_y = [f["action_entropy"] for f in finals(study, "dqn-none")]
    ent_d = [a - b for a, b in zip(ent_x, ent_y, strict=True)]
    assert onoff["change in action entropy"] == f"{np.mean(ent_d):.3f}"
    assert "the data cannot tell whether fake helps or hurts dqn" in md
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
    assert f"On CartPole-v1, {best['algo-IM']} has the highest IQM ({best['IQM']})" in md
    assert "No cell failed." in md
    # report.json holds the same tables, as numbers
    doc = json.loads((study / "report" / "report.json").read_text())
    assert len(doc["tables"]["performance"]["rows"]) == 3
    assert doc["scores"]["final_return"]["CartPole-v1"]["dqn-fake"] == {"0": x[0], "1": x[1]}
    (effect,) = doc["effects"]
    assert (effect["algo"], effect["im"], effect["seeds"], effect["ci_low"]) == ("dqn", "fake", 2, None)
    assert effect["effect"] == pytest.approx(np.mean(x) - np.mean(y))
    assert doc["interaction"] == []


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


# --- synthetic study folders: known effects, no training -----------------------------------------
def write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def fake_cell(
    root: Path,
    env: str,
    algo: str,
    im: str,
    seed: int,
    score: float | None,
    counts: tuple[int, int] = (50, 50),
    params: dict | None = None,
    steps: int = 1000,
    paid: tuple[float, float] | None = None,
    actions: tuple[int, int] | None = None,
    config: dict | None = None,
    grown_from: list[dict] | None = None,
) -> dict:
    """One cell's run folder as the runner leaves it: status.json, final-evaluation JSON and the CSV
    logs. ``score=None`` makes a failed cell (no final evaluation). ``paid``: (extrinsic_paid,
    intrinsic_paid) of every training episode (IM cells); ``actions``: the counts of actions 0 and 1
    in every row of actions.csv; ``config``: its config.yaml; ``grown_from``: the budgets before."""
    params = params or {}
    cid = (
        env.replace("/", "-")
        + f"/{algo}-{im}"
        + "".join(f"-{k.split('.')[-1]}={v}" for k, v in params.items())
        + f"/s{seed}"
    )
    run = root / cid
    (run / "eval").mkdir(parents=True)
    ret = 0.0 if score is None else score
    episodes = [
        {"global_step": s, "episode": i, "return": ret * s / steps}
        for i, s in enumerate((250, 500, 750, 1000), 1)
    ]
    if im != "none":
        episodes = [dict(r, intrinsic_return=0.5) for r in episodes]
        if paid is not None:
            episodes = [dict(r, intrinsic_paid=paid[1], extrinsic_paid=paid[0]) for r in episodes]
    write_csv(run / "episodes.csv", episodes)
    if actions is not None:
        write_csv(
            run / "actions.csv",
            [{"global_step": 250 * i, "action_0": actions[0], "action_1": actions[1]} for i in (1, 2, 3, 4)],
        )
    if config is not None:
        (run / "config.yaml").write_text(yaml.safe_dump(config))
    write_csv(run / "evals.csv", [{"global_step": s, "mean_return": ret * s / steps} for s in (500, 1000)])
    terms = ["loss_policy", "loss_value"] if algo in ("ppo", "a2c") else ["loss_q"]
    write_csv(
        run / "updates.csv",
        [
            {"global_step": 250 * i, "update": i, "wall_time_s": 0.1 * i, "sps": 1000}
            | {t: 1.0 / i for t in terms}
            for i in (1, 2, 3, 4)
        ],
    )
    status: dict = {"attempt": 1, "steps": steps, "wall_s": 2.0}
    if grown_from:
        status["grown_from"] = grown_from
    if score is None:
        status |= {"state": "failed", "attempt": 3, "error": "RuntimeError: boom"}
    else:
        shares = np.array(counts, float) / sum(counts)
        final = {
            "mean_return": score,
            "returns": [score, score],
            "action_counts": {"0": counts[0], "1": counts[1]},
            "action_names": ["left", "right"],
            "action_entropy": float(-(shares[shares > 0] * np.log(shares[shares > 0])).sum()),
            "distinct_states": 10 + seed,
            "rooms_visited": None,
        }
        (run / "eval" / f"eval_step{steps}.json").write_text(json.dumps(final))
        status |= {
            "state": "done",
            "final_eval": {"path": f"eval/eval_step{steps}.json", "mean_return": score},
        }
    (run / "status.json").write_text(json.dumps(status))
    return {
        "id": cid,
        "env": env,
        "algo": algo,
        "intrinsic": im,
        "seed": seed,
        "steps": steps,
        "params": params,
        "overrides": [],
    }


@contextlib.contextmanager
def quick_report() -> Iterator[dict[str, Any]]:
    """Within: fewer bootstrap resamples (the rules, not the precision, are under test), and figures
    kept by file name for inspection instead of rendered (the smoke study's tests render them)."""
    drawn: dict[str, Any] = {}

    def keep(fig: Any, path: Path, dpi: int = 90) -> Path:
        drawn[Path(path).name] = fig
        figures.pyplot().close(fig)
        Path(path).write_bytes(b"")
        return Path(path)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stats, "BOOTSTRAP_REPS", 20)
        mp.setattr(report_module, "CURVE_REPS", 10)
        mp.setattr(figures, "save", keep)
        yield drawn


def fake_study(root: Path, cells: list[dict], references: list[dict] | None = None, **fields: Any) -> Path:
    spec = {
        "name": root.name,
        "scale": 1.0,
        "eval": {"episodes": 2, "deterministic": True},
        "references": references or [],
        **fields,
    }
    (root / "study.yaml").write_text(yaml.safe_dump(spec))
    (root / "cells.json").write_text(json.dumps({"name": root.name, "base": None, "cells": cells}))
    return root


def js(p: list[float], q: list[float]) -> float:
    """Jensen-Shannon divergence in nats, by hand."""
    p_, q_ = np.array(p, float) / sum(p), np.array(q, float) / sum(q)
    m = (p_ + q_) / 2
    return 0.5 * sum(a * math.log(a / b) for a, b in zip(p_, m, strict=True) if a > 0) + 0.5 * sum(
        a * math.log(a / b) for a, b in zip(q_, m, strict=True) if a > 0
    )


E1, E2 = "CartPole-v1", "Acrobot-v1"
BASE = [0.0, 100.0, 200.0, 300.0, 1000.0]  # seed 4 far off, so unpaired comparisons mislead
OFFSET = {"ppo": 5.0, "a2c": 7.0, "dqn": 3.0}
A2C_E1 = [4.0, 8.0, -2.0, 6.0, 9.0]  # a2c-fake minus a2c-none on E1, per seed


def effect_scores() -> dict[tuple[str, str, str], dict[int, float | None]]:
    """(env, algo, im) -> {seed: score}: on E1, fake adds 10 to PPO on every seed, A2C_E1 to A2C and
    takes 50 from DQN (whose no-IM seed 4 failed); on E2, fake adds 10 to every learner."""
    out: dict[tuple[str, str, str], dict[int, float | None]] = {}
    for env, shift in ((E1, 0.0), (E2, 20.0)):
        for algo in ("ppo", "a2c", "dqn"):
            base = {s: b + OFFSET[algo] + shift for s, b in enumerate(BASE)}
            out[(env, algo, "none")] = dict(base)
            e1_gain = {"ppo": [10.0] * 5, "a2c": A2C_E1, "dqn": [-50.0] * 5}[algo]
            gain = e1_gain if env == E1 else [10.0] * 5
            out[(env, algo, "fake")] = {s: base[s] + gain[s] for s in base}
    out[(E1, "dqn", "none")][4] = None
    return out


def effect_counts(env: str, algo: str, im: str, seed: int) -> tuple[int, int]:
    if env == E1 and algo == "ppo" and im == "fake":
        return 70 + seed, 30 - seed
    return 50 + 2 * seed, 50 - 2 * seed


REFS = [
    {"env": E1, "algo": "ppo", "score": 500.0, "frames": 100_000, "source": "Inside, 2020"},
    {"env": E1, "algo": "dqn", "score": 100_000.0, "frames": 10_000_000, "source": "Far above, 2021"},
]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> dict:
    """A study of 2 envs x (ppo, a2c, dqn) x (none, fake) x 5 seeds with the effects above, its report
    written once, and the figures it drew."""
    root = tmp_path_factory.mktemp("synthetic") / "effects"
    scores = effect_scores()
    cells = [
        fake_cell(root, env, algo, im, s, v, effect_counts(env, algo, im, s))
        for (env, algo, im), per in scores.items()
        for s, v in per.items()
    ]
    fake_study(root, cells, REFS)
    with quick_report() as drawn:
        rlstudy.report(root)
        diffs = {}  # per (env, algo), by hand: fake minus none for the seeds both finished
        for env in (E1, E2):
            for algo in ("ppo", "a2c", "dqn"):
                x, y = scores[(env, algo, "fake")], scores[(env, algo, "none")]
                diffs[(env, algo)] = {s: x[s] - y[s] for s in x if x[s] is not None and y[s] is not None}
        intervals = {k: stats.bootstrap_mean(np.array(list(d.values()))) for k, d in diffs.items()}
    return {
        "root": root,
        "md": (root / "report" / "report.md").read_text(),
        "doc": json.loads((root / "report" / "report.json").read_text()),
        "figures": drawn,
        "scores": scores,
        "diffs": diffs,
        "intervals": intervals,
    }


def test_effects_are_paired_by_seed(synthetic) -> None:
    effects = {(r["env"], r["algo"]): r for r in synthetic["doc"]["effects"]}
    assert len(effects) == 6 and all(
        r["im"] == "fake" and r["baseline"] == f"{r['algo']}-none" for r in effects.values()
    )
    # +10 on every seed is +10 [10, 10], however far apart the seeds' scores are
    ppo = effects[(E1, "ppo")]
    assert (ppo["effect"], ppo["ci_low"], ppo["ci_high"], ppo["seeds"]) == (10.0, 10.0, 10.0, 5)
    # a failed no-IM seed is left out, not compared with the IM side's seed: -50 stays -50
    dqn = effects[(E1, "dqn")]
    assert (dqn["effect"], dqn["ci_low"], dqn["ci_high"], dqn["seeds"]) == (-50.0, -50.0, -50.0, 4)
    assert dqn["seed_ids"] == [0, 1, 2, 3] and dqn["unpaired_seeds"] == [4]
    # an effect that varies by seed: its mean and the bootstrap of the per-seed differences
    a2c = effects[(E1, "a2c")]
    assert a2c["effect"] == pytest.approx(np.mean(A2C_E1)) and a2c["seeds"] == 5
    assert (a2c["ci_low"], a2c["ci_high"]) == pytest.approx(synthetic["intervals"][(E1, "a2c")])
    assert a2c["ci_low"] < a2c["effect"] < a2c["ci_high"]
    for env, algo in [(E2, a) for a in ("ppo", "a2c", "dqn")]:
        assert (effects[(env, algo)]["effect"], effects[(env, algo)]["ci_low"]) == (10.0, 10.0)
    md = synthetic["md"]
    rows = {(r["env"], r["algo"]): r for r in md_table(md, "env", "change in final return")}
    assert rows[(E1, "ppo")]["change in final return"] == "10.00"
    assert rows[(E1, "ppo")]["return 95% CI"] == "[10.00, 10.00]"
    assert (rows[(E1, "dqn")]["change in final return"], rows[(E1, "dqn")]["seeds"]) == ("-50.00", "4")
    assert (
        "fake changes ppo's final return by +10.00 (95% CI [10.00, 10.00], 5 seeds): the interval excludes zero, fake helps ppo here."
        in md
    )
    assert (
        "fake changes dqn's final return by -50.00 (95% CI [-50.00, -50.00], 4 seeds) (seed(s) 4 left out"
        in md
    )
    assert "fake hurts dqn here." in md


def test_interaction_of_on_and_off_policy_learners(synthetic) -> None:
    rows = {(r["env"], r["on"], r["off"]): r for r in synthetic["doc"]["interaction"]}
    # one row per (on-policy, off-policy) pair, per env and over envs
    assert set(rows) == {(e, on, "dqn") for e in (E1, E2, "all") for on in ("ppo", "a2c")}
    d = synthetic["diffs"]
    for env in (E1, E2):
        for on in ("ppo", "a2c"):
            per_seed = {s: d[(env, on)][s] - d[(env, "dqn")][s] for s in d[(env, "dqn")]}
            row = rows[(env, on, "dqn")]
            assert row["effect"] == pytest.approx(np.mean(list(per_seed.values())))
            assert (row["seeds"], row["im"]) == (len(per_seed), "fake")
    # by hand: PPO gains 10 and DQN loses 50 on E1 (seeds 0-3), both gain 10 on E2
    assert [rows[(E1, "ppo", "dqn")][k] for k in ("effect", "ci_low", "ci_high", "seeds")] == [
        60.0,
        60.0,
        60.0,
        4,
    ]
    assert [rows[(E2, "ppo", "dqn")][k] for k in ("effect", "ci_low", "ci_high", "seeds")] == [
        0.0,
        0.0,
        0.0,
        5,
    ]
    # over envs: per seed the mean over envs, for the seeds both envs have; Acrobot-v1 has no score
    # range here, so the all row averages raw returns and says so
    assert [
        rows[("all", "ppo", "dqn")][k] for k in ("effect", "ci_low", "ci_high", "seeds", "normalised")
    ] == [
        30.0,
        30.0,
        30.0,
        4,
        False,
    ]
    a2c_all = [((A2C_E1[s] + 50) + 0.0) / 2 for s in range(4)]
    assert rows[("all", "a2c", "dqn")]["effect"] == pytest.approx(np.mean(a2c_all))
    md = synthetic["md"]
    table = md_table(md, "env", "interaction")
    shown = {("all" if r["env"] == "all (raw)" else r["env"], r["on-policy"], r["off-policy"]) for r in table}
    assert shown == set(rows)
    assert "Over all envs (per seed the mean over envs, in raw returns)" in md
    # with a score range for every env, each env's interaction is divided by its range first
    _, cells = report_module.load_cells(synthetic["root"])
    data = report_module.StudyData.of([E1, E2], [c for c in cells if c.done])
    ranges = {E1: stats.ScoreRange(0.0, 200.0, "study"), E2: stats.ScoreRange(-500.0, 0.0, "study")}
    normalised = {(i.env, i.on.algo): i for i in report_module.interactions(data, ranges)}
    assert normalised[("all", "ppo")].normalised
    assert normalised[("all", "ppo")].estimate.value == pytest.approx((60.0 / 200.0 + 0.0 / 500.0) / 2)
    by_hand = [((A2C_E1[s] + 50) / 200.0 + 0.0) / 2 for s in range(4)]
    assert normalised[("all", "a2c")].estimate.value == pytest.approx(np.mean(by_hand))
    assert normalised[(E1, "ppo")].estimate.value == 60.0  # per env: raw, as before
    assert (
        "On CartPole-v1, fake's effect on ppo minus its effect on dqn is +60.00 (95% CI [60.00, 60.00], 4 seeds): the interval excludes zero"
        in md
    )
    assert (
        "On Acrobot-v1, fake's effect on ppo minus its effect on dqn is +0.00 (95% CI [0.00, 0.00], 5 seeds): the interval includes zero, so the data cannot tell"
        in md
    )
    assert (
        'With one off-policy algorithm (dqn), "off-policy" in these rows means dqn: that side of the comparison is confounded'
        in md
    )


def test_report_json_holds_numbers(synthetic) -> None:
    doc = synthetic["doc"]
    assert doc["statistics"]["min_seeds_for_interval"] == 3

    def plain(v) -> bool:
        return v is None or isinstance(v, bool | int | float | str)

    for key, table in doc["tables"].items():
        width = len(table["headers"])
        for row in table["rows"]:
            assert len(row) == width and all(plain(v) for v in row), (key, row)
            for v in row:  # no number hidden in a string
                if isinstance(v, str):
                    assert not v.startswith("[") and not v.startswith("n/a"), (key, row)
                    with pytest.raises(ValueError):
                        float(v)
    perf = doc["tables"]["performance"]
    assert perf["headers"] == [
        "env",
        "algo-IM",
        "seeds",
        "mean",
        "mean 95% CI low",
        "mean 95% CI high",
        "IQM",
        "IQM 95% CI low",
        "IQM 95% CI high",
    ]
    row = next(r for r in perf["rows"] if r[:2] == [E1, "ppo-fake"])
    values = [BASE[s] + 15.0 for s in range(5)]
    assert row[2] == 5 and row[3] == pytest.approx(np.mean(values)) and row[6] == pytest.approx(iqm(values))
    assert row[4] <= row[3] <= row[5]
    # every per-seed score behind the tables, failed cells absent
    finals = doc["scores"]["final_return"]
    for (env, algo, im), per in synthetic["scores"].items():
        assert finals[env][f"{algo}-{im}"] == {str(s): v for s, v in per.items() if v is not None}
    for r in doc["effects"] + doc["interaction"]:
        assert all(isinstance(r[k], float) for k in ("effect", "ci_low", "ci_high")) and isinstance(
            r["seeds"], int
        )


def test_js_divergence_beside_its_noise_floor(synthetic) -> None:
    doc = synthetic["doc"]
    beh = doc["tables"]["behaviour"]
    col = {h: i for i, h in enumerate(beh["headers"])}
    rows = {(r[0], r[1]): r for r in beh["rows"]}
    twin = [effect_counts(E1, "ppo", "none", s) for s in range(5)]
    mine = [effect_counts(E1, "ppo", "fake", s) for s in range(5)]
    paired = [js(a, b) for a, b in zip(mine, twin, strict=True)]
    floor = np.mean([js(twin[a], twin[b]) for a in range(5) for b in range(a + 1, 5)])
    row = rows[(E1, "ppo-fake")]
    assert row[col["JS divergence from no-IM twin"]] == pytest.approx(np.mean(paired))
    assert row[col["JS noise floor"]] == pytest.approx(floor)
    low, high = row[col["JS 95% CI low"]], row[col["JS 95% CI high"]]
    assert floor < low <= np.mean(paired) <= high  # far above what chance gives
    assert doc["scores"]["js_from_twin"][E1]["ppo-fake"] == pytest.approx(
        {str(s): v for s, v in enumerate(paired)}
    )
    # a no-IM row: no divergence from itself, but the floor between its own seeds
    none = rows[(E1, "ppo-none")]
    assert none[col["JS divergence from no-IM twin"]] is None and none[
        col["JS noise floor"]
    ] == pytest.approx(floor)
    assert "On CartPole-v1, ppo-fake's actions diverge from ppo-none's by" in synthetic["md"]
    assert "the interval lies above the floor, more than chance gives." in synthetic["md"]


def test_loss_figure_gives_each_variant_one_colour_and_a_legend(synthetic) -> None:
    fig = synthetic["figures"]["losses_0.png"]
    (legend,) = fig.legends
    legend_colours = {
        t.get_text(): h.get_color() for t, h in zip(legend.get_texts(), legend.legend_handles, strict=True)
    }
    assert set(legend_colours) == {f"{a}-{i}" for a in ("ppo", "a2c", "dqn") for i in ("none", "fake")}
    assert len(set(legend_colours.values())) == 6
    seen: dict[str, set[str]] = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            seen.setdefault(line.get_label(), set()).add(line.get_color())
    # dqn's loss_q panel has only DQN's lines: they keep DQN's colour, not the first of the cycle
    assert {k: v for k, v in seen.items()} == {k: {c} for k, c in legend_colours.items()}
    # the same colours in the other figures
    curves = synthetic["figures"]["learning_curves_0.png"]
    assert {
        ln.get_label(): ln.get_color()
        for ln in curves.axes[0].get_lines()
        if ln.get_label() in legend_colours
    } == legend_colours


def test_references_outside_the_curves_do_not_squash_them(synthetic) -> None:
    ax = synthetic["figures"]["learning_curves_0.png"].axes[0]
    low, high = ax.get_ylim()
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines() if ln.get_linestyle() != "--"]
    ys += [path.vertices[:, 1] for band in ax.collections for path in band.get_paths()]  # 95% bands
    top, bottom = max(y.max() for y in ys), min(y.min() for y in ys)
    assert low <= bottom and top <= high < 1.2 * top  # the range is the curves', not the far reference's
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert [list(ln.get_ydata()) for ln in dashed] == [[500.0, 500.0]]  # the reference inside the range
    texts = [t.get_text() for t in ax.texts]
    assert any(t.startswith("ppo Inside (100,000 frames): 500") for t in texts)
    (arrow,) = [t for t in texts if "Far above" in t]
    assert arrow == "dqn Far above (10,000,000 frames): 100000 (above this range)"


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict:
    """Ties (every score 0, every action distribution equal), one and two seeds, and a params axis."""
    root = tmp_path_factory.mktemp("synthetic") / "small"
    cells = [
        fake_cell(root, E1, a, i, s, 0.0) for a in ("ppo", "dqn") for i in ("none", "fake") for s in (0, 1)
    ]
    cells += [fake_cell(root, E2, "ppo", "none", 0, 213.0), fake_cell(root, E2, "dqn", "none", 0, 100.0)]
    env3 = "MountainCar-v0"
    for s in (0, 1, 2):
        cells.append(fake_cell(root, env3, "ppo", "none", s, float(s + 1), params={"algo.gamma": 0.9}))
        cells.append(fake_cell(root, env3, "ppo", "fake", s, 2.0 * (s + 1), params={"algo.gamma": 0.9}))
    fake_study(root, cells)
    with quick_report():
        rlstudy.report(root)
    return {
        "md": (root / "report" / "report.md").read_text(),
        "doc": json.loads((root / "report" / "report.json").read_text()),
    }


def test_ties_are_said_as_ties(small) -> None:
    md = small["md"]
    assert "On CartPole-v1, ppo-none, ppo-fake, dqn-none and dqn-fake all tie with an IQM of 0.00." in md
    assert "has the highest IQM (0.00" not in md
    assert (
        "On CartPole-v1, ppo-none, ppo-fake, dqn-none and dqn-fake spread their actions equally (entropy 0.693 nats)."
        in md
    )
    assert "spreads its actions most" not in md.split("## 3. Behaviour")[1].split("On Acrobot-v1")[0]


def test_intervals_need_three_seeds(small) -> None:
    md, doc = small["md"], small["doc"]
    perf = {(r["env"], r["algo-IM"]): r for r in md_table(md, "env", "IQM")}
    assert perf[(E2, "ppo-none")]["mean 95% CI"] == perf[(E2, "ppo-none")]["IQM 95% CI"] == "n/a (1 seed)"
    assert perf[(E1, "ppo-none")]["mean 95% CI"] == "n/a (2 seeds)"
    assert "[213.00, 213.00]" not in md and "[0.00, 0.00]" not in md
    rows = {(r[0], r[1]): r for r in doc["tables"]["performance"]["rows"]}
    assert rows[(E2, "ppo-none")][3:] == [213.0, None, None, 213.0, None, None]
    # with one seed the higher score is not called better
    assert (
        "On Acrobot-v1, ppo-none has the highest IQM (213.00), ahead of dqn-none (100.00); ppo-none's final "
        "return minus dqn-none's, paired by seed, is +113.00 (1 seed, no interval): with 1 seed there is no "
        "interval (it needs 3), so the data cannot tell which is better."
    ) in md
    assert "so the data cannot tell whether the two learners respond differently" in md
    # what each statistic needs, in the header
    assert "differs from the mean only from 4 seeds" in md and "needs at least 3 seeds" in md
    # the confound of one algorithm per kind
    assert (
        'With one algorithm of each kind (ppo on-policy, dqn off-policy), "on- vs off-policy" is confounded with the algorithm'
        in md
    )


def test_params_variants_pair_with_their_own_twin(small) -> None:
    (row,) = [r for r in small["doc"]["effects"] if r["env"] == "MountainCar-v0"]
    assert (row["variant"], row["baseline"], row["params"]) == (
        "ppo-fake-gamma=0.9",
        "ppo-none-gamma=0.9",
        {"algo.gamma": 0.9},
    )
    assert row["effect"] == pytest.approx(2.0) and row["seeds"] == 3
    with quick_report():
        assert (row["ci_low"], row["ci_high"]) == pytest.approx(
            stats.bootstrap_mean(np.array([1.0, 2.0, 3.0]))
        )


# --- the thesis's questions: reward process, actions over training, normalised scores across envs,
# grown budgets and the x-axis, on a synthetic study whose every answer is known ---------------------
SI, QB, MC = "ALE/SpaceInvaders-v5", "ALE/Qbert-v5", "MountainCar-v0"
RANGES = {SI: (148.0, 1668.7), QB: (163.9, 13455.0), MC: (-200.0, -100.0)}  # MC: the study's own
SHIFT = {SI: 0.0, QB: 0.1, MC: 0.2}
BASE_NORM = {"dqn": [0.1, 0.2, 0.3], "ppo": [0.4, 0.5, 0.6]}
GAIN = {"none": 0.0, "curiosity": 0.05}
CONFIGS: dict[str, dict | None] = {
    SI: {"env": {"id": SI}},
    QB: {"env": {"id": QB, "atari": {"frame_skip": 3}}},
    MC: None,
}


def normalised_score(env: str, algo: str, im: str, seed: int) -> float:
    return BASE_NORM[algo][seed] + GAIN[im] + SHIFT[env]


@pytest.fixture(scope="module")
def thesis(tmp_path_factory) -> dict:
    """3 envs (two Atari games, human normalised; MountainCar with the study's own scores) x (dqn, ppo)
    x (none, curiosity) x 3 seeds. Curiosity cells are paid 3 extrinsic and 1 + seed intrinsic reward
    per episode, take actions 0 and 1 in the ratio (10 + 10 seed) : 30 in training and end with final
    shares 0.6 + 0.1 seed of action 0; no-IM cells 10 : 30 and 0.5. One cell grew from 500 steps; the
    x-axis is frames (Qbert's config skips 3 frames, SpaceInvaders' the default 4)."""
    root = tmp_path_factory.mktemp("synthetic") / "thesis"
    cells = []
    for env in (SI, QB, MC):
        random, top = RANGES[env]
        for algo in ("dqn", "ppo"):
            for im in ("none", "curiosity"):
                for s in range(3):
                    score = random + normalised_score(env, algo, im, s) * (top - random)
                    curious = im == "curiosity"
                    cells.append(
                        fake_cell(
                            root,
                            env,
                            algo,
                            im,
                            s,
                            score,
                            (60 + 10 * s, 40 - 10 * s) if curious else (50, 50),
                            paid=(3.0, 1.0 + s),
                            actions=(10 + 10 * s, 30) if curious else (10, 30),
                            config=CONFIGS[env],
                            grown_from=[{"steps": 500, "episodes": None}]
                            if (env, algo, im, s) == (SI, "dqn", "none", 0)
                            else None,
                        )
                    )
    fake_study(
        root,
        cells,
        scores={MC: {"random": -200.0, "solved": -100.0}},
        report={"x_axis": "frames"},
    )
    with quick_report() as drawn:
        rlstudy.report(root)
    return {
        "md": (root / "report" / "report.md").read_text(),
        "doc": json.loads((root / "report" / "report.json").read_text()),
        "figures": drawn,
    }


def rows_of(doc: dict, table: str) -> list[dict]:
    t = doc["tables"][table]
    return [dict(zip(t["headers"], r, strict=True)) for r in t["rows"]]


def test_reward_process_shows_what_the_learner_was_paid(thesis) -> None:
    rows = {(r["env"], r["algo-IM"]): r for r in rows_of(thesis["doc"], "reward_process")}
    shares = [(1.0 + s) / (3.0 + 1.0 + s) for s in range(3)]  # intrinsic / (|3| + |1 + seed|)
    for env in (SI, QB, MC):
        row = rows[(env, "dqn-curiosity")]
        assert row["intrinsic paid (end)"] == pytest.approx(2.0)  # mean over seeds of 1, 2, 3
        assert row["intrinsic share (end)"] == pytest.approx(np.mean(shares))
        assert (row["share min"], row["share max"]) == pytest.approx((0.25, 0.5))
        none = rows[(env, "dqn-none")]
        assert none["intrinsic paid (end)"] is None and none["intrinsic share (end)"] is None
    assert (
        "On ALE/Qbert-v5, the intrinsic share of the reward paid at the end of training (last bin, mean over "
        "seeds): dqn-curiosity 38.3% (seeds 25.0% to 50.0%); ppo-curiosity 38.3% (seeds 25.0% to 50.0%)."
    ) in thesis["md"]
    fig = thesis["figures"]["reward_signal_1.png"]
    ext, paid, share = fig.axes
    assert "extrinsic" in ext.get_title() and "paid" in paid.get_title() and "share" in share.get_title()
    assert share.get_xlabel() == "frames (env steps x frame skip)"
    (line,) = [ln for ln in share.get_lines() if ln.get_label() == "dqn-curiosity"]
    assert np.allclose(line.get_ydata(), np.mean(shares))
    assert (
        max(line.get_xdata()) <= 3000 < max(line.get_xdata()) + 3000 / figures.CURVE_BINS
    )  # Qbert: 3 frames
    assert {ln.get_label() for ln in paid.get_lines()} == {"dqn-curiosity", "ppo-curiosity"}


def test_runs_logged_before_intrinsic_paid_are_named(synthetic) -> None:
    assert (
        "On CartPole-v1, ppo-fake, a2c-fake and dqn-fake logged no intrinsic_paid (runs from before it was "
        "logged)" in synthetic["md"]
    )


def test_action_shares_over_training_and_per_algorithm(thesis) -> None:
    doc = thesis["doc"]
    training = doc["actions"]["training"][SI]["ppo-curiosity"]
    assert training["labels"] == ["left", "right"] and training["seeds"] == [0, 1, 2]
    firsts = [(10 + 10 * s) / (40 + 10 * s) for s in range(3)]  # share of action 0 per seed
    for b in (10, 20, 30, 39):  # the bins of steps 250, 500, 750 and 1000 (x 4 frames)
        assert training["mean"][b] == pytest.approx([np.mean(firsts), 1 - np.mean(firsts)])
        assert training["min"][b] == pytest.approx([0.25, 0.5])
        assert training["max"][b] == pytest.approx([0.5, 0.75])
    assert training["mean"][5] == [None, None]  # no update row in that bin
    assert doc["actions"]["training"][SI]["dqn-none"]["mean"][10] == pytest.approx([0.25, 0.75])
    curves = thesis["figures"]["action_curves_0.png"]
    titled = [ax for ax in curves.axes if ax.get_title()]
    assert [ax.get_title() for ax in titled] == ["dqn-none", "dqn-curiosity", "ppo-none", "ppo-curiosity"]
    colours = [{ln.get_label(): ln.get_color() for ln in ax.get_lines()} for ax in titled]
    assert all(c == colours[0] for c in colours) and set(colours[0]) == {"left", "right"}
    # the thesis's figures 5.1-5.3: one panel per algorithm, a bar per IM method, seeds' spread
    final = doc["actions"]["final"][SI]["dqn-curiosity"]
    assert final["per_seed"] == {str(s): pytest.approx([0.6 + 0.1 * s, 0.4 - 0.1 * s]) for s in range(3)}
    assert final["mean"] == pytest.approx([0.7, 0.3])
    assert (final["min"], final["max"]) == (pytest.approx([0.6, 0.2]), pytest.approx([0.8, 0.4]))
    fig = thesis["figures"]["actions_by_algo_0.png"]
    assert [ax.get_title() for ax in fig.axes] == ["dqn", "ppo"]
    for ax in fig.axes:
        bars = [c for c in ax.containers if hasattr(c, "patches")]
        assert [b.get_label() for b in bars] == ["none", "curiosity"]
        assert [p.get_height() for p in bars[1].patches] == pytest.approx([0.7, 0.3])
        assert [p.get_height() for p in bars[0].patches] == pytest.approx([0.5, 0.5])
        segments = bars[1].errorbar.lines[2][0].get_segments()  # the error bars of the curiosity bars
        assert [(seg[0][1], seg[1][1]) for seg in segments] == [
            pytest.approx((0.6, 0.8)),
            pytest.approx((0.2, 0.4)),
        ]


def test_normalised_scores_across_envs_with_rliables_aggregates(thesis) -> None:
    from scipy import stats as sp

    doc = thesis["doc"]
    ranges = {r["env"]: r for r in rows_of(doc, "score_ranges")}
    assert (ranges[SI]["random (0)"], ranges[SI]["top (1)"]) == (148.0, 1668.7)
    assert (ranges[QB]["random (0)"], ranges[QB]["top (1)"]) == (163.9, 13455.0)
    assert ranges[QB]["normalisation"].startswith("human normalised")
    assert ranges[MC]["normalisation"].endswith("(the study file's scores)")
    assert doc["scores"]["normalised"][QB]["ppo-none"] == pytest.approx({"0": 0.5, "1": 0.6, "2": 0.7})
    agg = {r["algo-IM"]: r for r in rows_of(doc, "across_envs")}
    assert set(agg) == {"dqn-none", "dqn-curiosity", "ppo-none", "ppo-curiosity"}
    for name, row in agg.items():
        algo, im = name.split("-")
        mat = np.array([[normalised_score(e, algo, im, s) for e in (SI, QB, MC)] for s in range(3)])
        by_hand = {
            "IQM": sp.trim_mean(mat.ravel(), 0.25),
            "mean": mat.mean(),
            "median": np.median(mat.mean(axis=0)),
            "optimality gap": np.mean(1.0 - np.minimum(mat, 1.0)),
        }
        assert (row["envs"], row["seeds"]) == (3, 3)
        for key, value in by_hand.items():
            assert row[key] == pytest.approx(value), (name, key)
            assert row[f"{key} 95% CI low"] <= row[key] + 1e-12 <= row[f"{key} 95% CI high"] + 2e-12
    # the performance profile: per variant the share of its 9 runs above each tau
    profile = thesis["figures"]["performance_profile.png"]
    lines = {ln.get_label(): ln for ln in profile.axes[0].get_lines()}
    normalised = doc["scores"]["normalised"]
    runs = np.array([v for e in (SI, QB, MC) for v in normalised[e]["dqn-none"].values()])
    taus = np.asarray(lines["dqn-none"].get_xdata())
    assert taus[0] == 0.0 and taus[-1] == 1.0
    assert np.allclose(lines["dqn-none"].get_ydata(), [(runs > t).mean() for t in taus])
    # probability of improvement: one bar per IM variant, its interval from the table
    improvement = {(r["algo"], r["IM"]): r for r in rows_of(doc, "improvement")}
    assert improvement[("dqn", "curiosity")]["P(IM > none)"] == pytest.approx(6 / 9)
    ax = thesis["figures"]["improvement.png"].axes[0]
    rects = [p for p in ax.patches if p.get_width() > 0]
    assert len(rects) == 2
    for rect, pair in zip(
        sorted(rects, key=lambda p: p.get_y()), [("dqn", "curiosity"), ("ppo", "curiosity")], strict=True
    ):
        ci = improvement[pair]
        assert rect.get_x() == pytest.approx(ci["95% CI low"])
        assert rect.get_x() + rect.get_width() == pytest.approx(ci["95% CI high"])
    assert (
        "Across these envs, the highest normalised IQM is ppo-curiosity's (0.650) and the lowest dqn-none's "
        "(0.300)" in thesis["md"]
    )


def test_aggregates_need_two_normalised_envs(small) -> None:
    md = small["md"]
    assert "Acrobot-v1 and MountainCar-v0 have no random and solved scores" in md
    assert "Aggregates across envs need at least 2 envs with normalised scores; this study has 1" in md
    assert "across_envs" not in small["doc"]["tables"]


def test_a_grown_cell_is_flagged(thesis) -> None:
    doc, md = thesis["doc"], thesis["md"]
    grown_id = "ALE-SpaceInvaders-v5/dqn-none/s0"
    assert (
        f"One cell was continued from a checkpoint after its budget grew: {grown_id} (500 steps -> 1,000 steps)."
        in md
    )
    assert "its results are not what a fresh run at that budget gives" in md
    listed = {c["id"]: c for c in doc["cells"]["list"]}
    assert len(listed) == 36 and listed[grown_id]["grown_from"] == [{"steps": 500, "episodes": None}]
    assert all(c["grown_from"] is None for i, c in listed.items() if i != grown_id)
    cost = {r["cell"]: r for r in rows_of(doc, "cost")}
    assert (
        cost[grown_id]["first budget"] == 500 and cost["MountainCar-v0/dqn-none/s0"]["first budget"] is None
    )


def test_grown_budgets_read_both_status_formats() -> None:
    """status.json's grown_from entries: {steps, episodes} mappings, or step counts in older folders."""
    old = {"attempt": 1, "grown_from": [500, 1000]}
    new = {"grown_from": [{"steps": 500, "episodes": 4}]}
    info = {"id": "E/ppo-none/s0", "env": "E", "seed": 0, "steps": 2000, "episodes": 8}
    cells = [report_module.CellData(dict(info), st, None, [], [], []) for st in (old, new)]
    sentence = report_module._grown_sentence(cells)
    assert sentence is not None and sentence.startswith("2 cells were continued")
    assert "(500 steps -> 1,000 steps -> 2,000 steps / 8 episodes)" in sentence
    assert "(500 steps / 4 episodes -> 2,000 steps / 8 episodes)" in sentence


def test_curves_are_drawn_against_the_studys_x_axis(thesis) -> None:
    figs = thesis["figures"]
    assert thesis["doc"]["x_axis"] == "frames"
    assert "Curves are drawn against frames (env steps x frame skip)." in thesis["md"]
    for k, skip in ((0, 4), (1, 3), (2, 1)):  # SpaceInvaders (default skip), Qbert (config: 3), MountainCar
        ax = figs[f"learning_curves_{k}.png"].axes[0]
        assert ax.get_xlabel() == "frames (env steps x frame skip)"
        xs = {tuple(ln.get_xdata()) for ln in ax.get_lines() if ln.get_linestyle() != "--"}
        assert xs == {(500.0 * skip, 1000.0 * skip)}
    losses = figs["losses_1.png"]
    assert all(ax.get_xlabel() == "frames (env steps x frame skip)" for ax in losses.axes if ax.get_title())


def test_the_episodes_axis_counts_finished_episodes() -> None:
    cell = report_module.CellData(
        {"id": "E/ppo-none/s0", "env": "E", "seed": 0, "steps": 500},
        {},
        None,
        [{"global_step": str(s)} for s in (100, 250, 400)],
        [],
        [],
    )
    axis = report_module.Axis("episodes")
    assert axis.map(cell)(np.array([50, 100, 300, 1000])).tolist() == [0.0, 1.0, 2.0, 3.0]
    assert axis.top([cell]) == 3.0 and axis.label == "training episodes"
    assert report_module.Axis("frames").map(cell)(np.array([10])).tolist() == [10.0]  # not Atari: 1 frame


def test_new_figures_render(tmp_path) -> None:
    """The rliable figures drawn and written for real (the synthetic studies keep figures unrendered)."""
    taus = np.linspace(0.0, 1.0, 11)
    scores = np.array([[0.2, 0.5], [0.4, 0.9], [0.6, 0.7]])
    profile = {"a-none": stats.performance_profile(scores, taus, reps=20)}
    colours = {"a-none": "#1f77b4", "a-fake": "#ff7f0e"}
    paths = [
        figures.save(figures.draw_performance_profile(taus, profile, colours, "tau"), tmp_path / "p.png"),
        figures.save(
            figures.draw_improvement({("a-fake", "a-none"): (0.6, 0.4, 0.8)}, colours), tmp_path / "i.png"
        ),
    ]
    assert all(p.stat().st_size > 1000 for p in paths)
