"""Fuzz the scenario loader and `udmc-sumo run` with mutated scenario files (issue 10).

Every file goes through the CLI in this process (``--driver sumo --max-time 0.1``, so valid ones
run one short episode); prints the counts by mutation class and outcome. A traceback, a run that
fails after the file passed the checks (exit 1 with an error line), or anything but exit 2 with
one line for an invalid file is a failure (listed; the script then exits 1).

    python3 scripts/fuzz_scenarios.py [--count 1000] [--seed 0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import copy
import io
import json
import math
import random
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from udmc_sumo import cli  # noqa: E402

BASES = ("ml_acc", "sig_inter", "mix_t_u", "roundabout")
ODD = [float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 2**63 - 1, -(2**63), -1, 0,
       "", "   ", "x" * 300, True, [], {}, [1], "ego", "a b", "traffic_0", "é\u2028x"]


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def to_toml(tree: dict[str, Any]) -> str:
    return "\n".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in tree.items()) + "\n"


def leaves(tree: Any, prefix: tuple = ()) -> list[tuple]:
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) \
        if isinstance(tree, list) else None
    if items is None:
        return [prefix]
    out = [prefix] if prefix else []
    for k, v in items:
        out += leaves(v, (*prefix, k))
    return out


def _at(tree: Any, path: tuple) -> tuple[Any, Any]:
    for k in path[:-1]:
        tree = tree[k]
    return tree, path[-1]


def mutate(kind: str, base: dict[str, Any], text: str, rng: random.Random,
           folder: Path) -> str | bytes:
    tree = copy.deepcopy(base)
    paths = leaves(tree)
    if kind == "valid":
        return text
    if kind == "syntax":
        i = rng.randrange(len(text))
        return text[:i] + rng.choice(["[", "]", "=", '"', "\n[[", "{", "= ="]) + text[i:]
    if kind == "encoding":
        return text.replace('"', '"\xe9', 1).encode("latin-1")
    if kind == "nesting":
        depth = rng.choice([9, 50, 5000])
        return text + "\nx = " + "[" * depth + "]" * depth + "\n"
    if kind == "missing_field":
        parent, key = _at(tree, rng.choice(paths))
        del parent[key]
    elif kind == "unknown_field":
        parent, _ = _at(tree, rng.choice([p for p in paths if p] + [("name",)]))
        target = parent if isinstance(parent, dict) else tree
        target[rng.choice(["colour", "speed", "x y", "\n", "id2"])] = 1
    elif kind == "wrong_type":
        parent, key = _at(tree, rng.choice(paths))
        parent[key] = rng.choice(["fast", [1, 2, 3], {"a": 1}, True, 3.5, [["red"]]])
    elif kind == "nonfinite_huge":
        numeric = [p for p in paths if isinstance(_at(tree, p)[0][_at(tree, p)[1]], int | float)]
        parent, key = _at(tree, rng.choice(numeric))
        parent[key] = rng.choice(ODD[:8])
    elif kind == "odd_id":
        ids = [p for p in paths if p[-1] in ("id", "name", "junction")] or [("name",)]
        parent, key = _at(tree, rng.choice(ids))
        parent[key] = rng.choice(["ego", "   ", "a b", "traffic_3", "x|y", "", "ok_id", "é"])
    elif kind == "off_map":
        points = [p for p in paths if p[-1] in ("start", "goal")]
        parent, key = _at(tree, rng.choice(points))
        parent[key] = [rng.uniform(-2000, 2000), rng.uniform(-2000, 2000)]
    elif kind == "goal_at_start":
        tree["ego"]["goal"] = [tree["ego"]["start"][0] + rng.choice([0.0, 1.0, -0.5]),
                               tree["ego"]["start"][1]]
    elif kind == "start_speed":
        tree["ego"]["start_speed_kmh"] = rng.choice([80, 150, 199, 300])
    elif kind == "broken_network":
        net = folder / f"net{rng.randrange(10**9)}.xodr"
        net.write_text(rng.choice(["", "<html/>", "<OpenDRIVE>", "garbage"]))
        tree["network"] = str(net)
    return to_toml(tree)


KINDS = ("valid", "syntax", "encoding", "nesting", "missing_field", "unknown_field",
         "wrong_type", "nonfinite_huge", "odd_id", "off_map", "goal_at_start", "start_speed",
         "broken_network")


def run_one(path: Path, out: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(["run", str(path), "--driver", "sumo", "--max-time", "0.1", "-q",
                             "--out", str(out)])
        except SystemExit as exc:
            code = int(exc.code or 0)
        except BaseException as exc:  # exactly what must never happen
            return -1, f"TRACEBACK {type(exc).__name__}: {exc}"
    return code, err.getvalue()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", type=Path, default=None, help="keep the generated files here")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    folder = args.keep or Path(tempfile.mkdtemp(prefix="udmc-fuzz-"))
    folder.mkdir(parents=True, exist_ok=True)
    bases = {}
    for name in BASES:
        text = (ROOT / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")
        bases[name] = (tomllib.loads(text), text)
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    failures = []
    for i in range(args.count):
        kind = KINDS[i % len(KINDS)]
        name = rng.choice(BASES)
        content = mutate(kind, *bases[name], rng, folder)
        path = folder / f"{i:04d}_{kind}.toml"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        code, err = run_one(path, folder / "out")
        lines = err.strip().splitlines()
        errors = [ln for ln in lines if ln.startswith("udmc-sumo: error:")]
        # exit 1 without an error line: a valid file whose 0.1 s run ended by the time limit
        outcome = ("bad input (2)" if code == 2 else "run failed (1)" if errors
                   else f"ran ({code})")
        counts[kind][outcome] += 1
        bad = (code not in (0, 1, 2) or "Traceback" in err or "TRACEBACK" in err
               or (code == 2 and len(errors) != 1)
               or (code == 1 and errors))  # a file that passed the checks and still failed
        if bad:
            failures.append((path.name, code, err.strip()[-300:]))
    print(f"{args.count} files in {folder}")
    print(f"{'class':<16} {'files':>5}  outcomes (exit code)")
    for kind in KINDS:
        c = counts[kind]
        print(f"{kind:<16} {sum(c.values()):>5}  " + ", ".join(f"{k}: {v}"
                                                             for k, v in sorted(c.items())))
    total = collections.Counter()
    for c in counts.values():
        total.update(c)
    print(f"{'all':<16} {sum(total.values()):>5}  "
          + ", ".join(f"{k}: {v}" for k, v in sorted(total.items())))
    print(f"failures (tracebacks, runs failing after the checks, exit 2 not one line): "
          f"{len(failures)}")
    for name, code, err in failures[:20]:
        print(f"  {name}: exit {code}: {err}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
