#!/usr/bin/env python3
"""Mutation check of the tilecast test suite.

Applies each mutation of a curated list (tests/mutation/mutations.json) one at a time to a
scratch copy of the working tree, rebuilds incrementally, runs the ctest labels the mutation
names, and records whether the suite caught it (some test failed) or it survived. The
result goes to bench/results/mutation.md (and a JSON file beside it).

Not part of the normal test command: it rebuilds once per mutation. With ccache and 2 cores
expect about a minute per mutation.

  python3 tests/mutation/run_mutations.py                 # all mutations
  python3 tests/mutation/run_mutations.py --only W1,R1    # a few, by id
  python3 tests/mutation/run_mutations.py --check         # only validate the list

Every mutation is an exact text replacement that must match exactly once in its file, so the
list fails loudly when the code it targets changes. Python 3 standard library only.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_LIST = REPO / "tests" / "mutation" / "mutations.json"
DEFAULT_RESULTS = REPO / "bench" / "results" / "mutation.md"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def log(message: str) -> None:
    print(message, flush=True)


def load_list(path: Path) -> dict:
    with path.open() as f:
        spec = json.load(f)
    ids = [m["id"] for m in spec["mutations"]]
    duplicates = {i for i in ids if ids.count(i) > 1}
    if duplicates:
        sys.exit(f"mutation list: duplicate ids {sorted(duplicates)}")
    for m in spec["mutations"]:
        for key in ("id", "area", "file", "find", "replace", "labels", "what"):
            if key not in m:
                sys.exit(f"mutation {m.get('id', '?')}: missing '{key}'")
        unknown = [label for label in m["labels"] if label not in spec["label_targets"]]
        if unknown:
            sys.exit(f"mutation {m['id']}: labels {unknown} have no entry in label_targets")
    return spec


def check_list(spec: dict, root: Path) -> list[str]:
    """Problems with the list against the tree at `root` (empty when every mutation applies)."""
    problems = []
    for m in spec["mutations"]:
        path = root / m["file"]
        if not path.is_file():
            problems.append(f"{m['id']}: {m['file']} does not exist")
            continue
        count = path.read_text().count(m["find"])
        if count != 1:
            problems.append(f"{m['id']}: 'find' occurs {count} times in {m['file']} (needs 1)")
        if m["find"] == m["replace"]:
            problems.append(f"{m['id']}: 'replace' equals 'find'")
    return problems


def tracked_files(root: Path) -> list[str]:
    out = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        check=True, capture_output=True).stdout
    return [p for p in out.decode().split("\0") if p and (root / p).is_file()]


def sync_tree(source: Path, scratch: Path) -> None:
    """Copies the working tree into `scratch`, writing only files whose bytes differ, so that an
    existing scratch build stays incremental."""
    scratch.mkdir(parents=True, exist_ok=True)
    wanted = set(tracked_files(source))
    for rel in sorted(wanted):
        src = source / rel
        dst = scratch / rel
        data = src.read_bytes()
        if dst.is_file() and dst.read_bytes() == data:
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(data)
        shutil.copymode(src, dst)
    # Files deleted from the working tree must not linger in the copy (they could be compiled).
    for dirpath, dirnames, filenames in os.walk(scratch):
        rel_dir = Path(dirpath).relative_to(scratch)
        if rel_dir.parts and rel_dir.parts[0] in ("build", ".git"):
            dirnames.clear()
            continue
        for name in filenames:
            rel = (rel_dir / name).as_posix()
            if rel not in wanted:
                (scratch / rel).unlink()


def run(cmd: list[str], cwd: Path, timeout: float, env: dict | None = None):
    started = time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                              env=env)
        return proc.returncode, proc.stdout + proc.stderr, time.monotonic() - started
    except subprocess.TimeoutExpired as e:
        out = (e.stdout or b"") + (e.stderr or b"")
        if isinstance(out, bytes):
            out = out.decode(errors="replace")
        return 124, out, time.monotonic() - started


def build_env() -> dict:
    env = dict(os.environ)
    env.setdefault("CCACHE_BASEDIR", str(REPO.parent))
    # With -g ccache hashes the build folder too; without this the scratch copy could never
    # reuse the main build's objects.
    env.setdefault("CCACHE_NOHASHDIR", "1")
    return env


def configure(scratch: Path, build: Path) -> None:
    # Release: the same -O2 code as the default RelWithDebInfo build (cmake/tilecast_flags.cmake
    # sets the optimisation level), without debug info, so that each mutant links faster.
    cmd = ["cmake", "-S", str(scratch), "-B", str(build), "-G", "Ninja",
           "-DCMAKE_BUILD_TYPE=Release", "-DTILECAST_BUILD_BENCH=OFF"]
    if shutil.which("ccache"):
        cmd.append("-DCMAKE_CXX_COMPILER_LAUNCHER=ccache")
    code, out, _ = run(cmd, scratch, 600, build_env())
    if code != 0:
        sys.exit(f"configure failed:\n{out[-4000:]}")


def targets_for(spec: dict, labels: list[str]) -> list[str]:
    targets: list[str] = []
    for label in labels:
        for t in spec["label_targets"][label]:
            if t not in targets:
                targets.append(t)
    return targets


def build(build_dir: Path, targets: list[str], jobs: int):
    return run(["cmake", "--build", str(build_dir), "-j", str(jobs), "--target", *targets],
               build_dir, 1800, build_env())


FAILED_LINE = re.compile(r"^\s*\d+\s+-\s+(\S+)\s+\((Failed|Timeout|SEGFAULT|Subprocess aborted|"
                         r"Child aborted|Exception|Not Run|[A-Za-z ]+)\)", re.M)


PROGRESS_FAILED = re.compile(r"Test\s+#\d+: (\S+) \.*\s*\*\*\*")


def run_tests(build_dir: Path, labels: list[str], jobs: int, test_timeout: int, exclude: str):
    cmd = ["ctest", "--test-dir", str(build_dir), "-L", "^(" + "|".join(labels) + ")$",
           "-j", str(jobs), "--stop-on-failure", "--timeout", str(test_timeout)]
    if exclude:
        cmd += ["-E", exclude]
    code, out, seconds = run(cmd, build_dir, 3600)
    failed = [name for name, _ in FAILED_LINE.findall(out.split("The following tests FAILED:")[-1])
              ] if "The following tests FAILED:" in out else []
    if not failed:  # --stop-on-failure can end before the summary: read the progress lines.
        failed = PROGRESS_FAILED.findall(out)
    ran = re.search(r"(\d+)% tests passed, (\d+) tests failed out of (\d+)", out)
    return code, failed, out, seconds, ran


def markdown(spec: dict, results: list[dict], meta: dict) -> str:
    counted = [r for r in results if r["status"] in ("caught", "survived")]
    caught = [r for r in counted if r["status"] == "caught"]
    survived = [r for r in counted if r["status"] == "survived"]
    equivalent = [r for r in survived if r.get("equivalent")]
    real = [r for r in counted if not (r["status"] == "survived" and r.get("equivalent"))]
    lines = [
        "# Mutation check of the test suite",
        "",
        f"- Date: {meta['date']}",
        f"- Machine: {meta['machine']}",
        f"- Command: `{meta['command']}`",
        f"- Tree: `{meta['commit']}`" + (" plus uncommitted changes" if meta["dirty"] else ""),
        f"- Wall time: {meta['minutes']:.1f} min for {len(results)} mutations",
        f"- Tests left out of every run (ctest -E): `{meta['exclude'] or 'none'}`",
        *[f"- Re-run after fixes: {line}" for line in meta.get("reruns", [])],
        "",
        "Each mutation is a one-line bug applied alone to a scratch copy of the tree "
        "(`tests/mutation/mutations.json`); the tree is rebuilt and the ctest labels named for "
        "the mutation are run (`--stop-on-failure`). *Caught* means a test failed.",
        "",
        f"**{len(caught)} of {len(counted)} caught ({100.0 * len(caught) / max(1, len(counted)):.0f} %).** "
        f"{len(equivalent)} survivors are explained below as equivalent (no test can tell them "
        f"apart from the real code); without them, {len(caught)} of {len(real)} "
        f"({100.0 * len(caught) / max(1, len(real)):.0f} %).",
        "",
        "| id | area | mutation | labels | result | caught by | s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        result = r["status"]
        if r["status"] == "survived" and r.get("equivalent"):
            result = "survived (explained)"
        caught_by = ", ".join(r.get("failed", [])[:2]) or "–"
        lines.append(f"| {r['id']} | {r['area']} | {r['what']} | {','.join(r['labels'])} | "
                     f"{result} | {caught_by} | {r['seconds']:.0f} |")
    if survived:
        lines += ["", "## Survivors", ""]
        for r in survived:
            why = r.get("equivalent") or "not explained: a test is missing"
            lines.append(f"- **{r['id']}** ({r['what']}): {why}")
    other = [r for r in results if r["status"] not in ("caught", "survived")]
    if other:
        lines += ["", "## Not counted", ""]
        for r in other:
            lines.append(f"- **{r['id']}**: {r['status']} ({r.get('detail', '')})")
    lines.append("")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--list", type=Path, default=DEFAULT_LIST)
    parser.add_argument("--only", default="", help="comma-separated mutation ids")
    parser.add_argument("--scratch", type=Path, default=REPO.parent / "tilecast-mutation",
                        help="scratch copy of the tree, kept between runs for speed (default: "
                        "beside the repository, so that ccache with CCACHE_BASEDIR set to the "
                        "parent folder shares the main build's objects)")
    parser.add_argument("--results", type=Path, default=DEFAULT_RESULTS)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--test-timeout", type=int, default=300, help="seconds per ctest test")
    parser.add_argument("--exclude", default="ImageSizes.Huge",
                        help="ctest -E regex of tests left out of every run (default: the "
                        "16384x16384 image test, which alone takes 15-50 s and checks only size "
                        "limits)")
    parser.add_argument("--budget-minutes", type=float, default=180.0,
                        help="stop starting new mutations after this long")
    parser.add_argument("--check", action="store_true", help="only validate the list")
    parser.add_argument("--update", action="store_true",
                        help="with --only: replace those mutations' rows in the recorded results "
                        "instead of printing them (after a fix, re-run what it should now catch)")
    args = parser.parse_args()

    spec = load_list(args.list)
    problems = check_list(spec, REPO)
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 2
    mutations = spec["mutations"]
    if args.only:
        wanted = set(args.only.split(","))
        mutations = [m for m in mutations if m["id"] in wanted]
        missing = wanted - {m["id"] for m in mutations}
        if missing:
            sys.exit(f"--only: unknown ids {sorted(missing)}")
    if args.check:
        log(f"{len(mutations)} mutations apply cleanly")
        return 0

    started = time.monotonic()
    # The tree as synced, recorded now: the working tree may change while the run goes on.
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "-C", str(REPO), "status", "--porcelain"],
                                capture_output=True, text=True).stdout.strip())
    scratch = args.scratch.resolve()
    build_dir = scratch / "build"
    log(f"syncing the working tree into {scratch}")
    sync_tree(REPO, scratch)
    configure(scratch, build_dir)

    labels = sorted({label for m in mutations for label in m["labels"]})
    log(f"baseline: building and running labels {labels}")
    code, out, _ = build(build_dir, targets_for(spec, labels), args.jobs)
    if code != 0:
        sys.exit(f"baseline build failed:\n{out[-4000:]}")
    code, failed, out, _, _ = run_tests(build_dir, labels, args.jobs, args.test_timeout, args.exclude)
    if code != 0:
        sys.exit(f"baseline tests fail ({failed}); fix the suite first:\n{out[-4000:]}")

    results = []
    for index, m in enumerate(mutations, 1):
        if time.monotonic() - started > args.budget_minutes * 60:
            results.append({**m, "status": "not run", "detail": "time budget", "seconds": 0.0})
            continue
        path = scratch / m["file"]
        original = path.read_text()
        path.write_text(original.replace(m["find"], m["replace"], 1))
        t0 = time.monotonic()
        try:
            code, out, _ = build(build_dir, targets_for(spec, m["labels"]), args.jobs)
            if code != 0:
                errors = [line for line in out.splitlines() if "error" in line][:2]
                result = {"status": "build error", "detail": " / ".join(errors)[:300]}
            else:
                code, failed, out, _, ran = run_tests(build_dir, m["labels"], args.jobs,
                                                      args.test_timeout, args.exclude)
                if code == 0:
                    result = {"status": "survived"}
                elif failed:
                    result = {"status": "caught", "failed": failed}
                else:
                    result = {"status": "caught", "failed": ["ctest exit " + str(code)]}
        finally:
            path.write_text(original)
        result = {**m, **result, "seconds": time.monotonic() - t0}
        results.append(result)
        log(f"[{index}/{len(mutations)}] {m['id']:5} {result['status']:11} "
            f"{', '.join(result.get('failed', []))[:90]} ({result['seconds']:.0f} s)")

    # Leave the scratch build matching the unmutated tree for the next run.
    build(build_dir, targets_for(spec, labels), args.jobs)

    meta = {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": f"{cpu_model()}, {os.cpu_count()} cores, load average at the end "
                   f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}",
        "command": "python3 tests/mutation/run_mutations.py " + " ".join(sys.argv[1:]),
        "commit": commit,
        "dirty": dirty,
        "minutes": (time.monotonic() - started) / 60,
        "exclude": args.exclude,
    }
    args.results.parent.mkdir(parents=True, exist_ok=True)
    if args.only and args.update:
        recorded = json.loads(args.results.with_suffix(".json").read_text())
        by_id = {r["id"]: r for r in results}
        merged = [by_id.pop(r["id"], r) for r in recorded["results"]] + list(by_id.values())
        reruns = recorded["meta"].get("reruns", []) + [
            f"{meta['date']}: {', '.join(sorted(r['id'] for r in results))} on `{meta['commit']}`"
            + (" plus uncommitted changes" if meta["dirty"] else "")]
        meta = {**recorded["meta"], "reruns": reruns}
        results = merged
    if not args.only or args.update:
        args.results.write_text(markdown(spec, results, meta))
        args.results.with_suffix(".json").write_text(
            json.dumps({"meta": meta, "results": results}, indent=1) + "\n")
        log(f"wrote {args.results}")
    else:
        print(markdown(spec, results, meta))
    counted = [r for r in results if r["status"] in ("caught", "survived")]
    unexplained = [r for r in counted if r["status"] == "survived" and not r.get("equivalent")]
    return 1 if unexplained else 0


if __name__ == "__main__":
    sys.exit(main())
