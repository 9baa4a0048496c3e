#!/usr/bin/env python3
"""Runs every test suite of the project and prints one summary (stdlib only).

A *suite* is one Rust test binary (from `cargo test --no-run --message-format=json`) or one
pytest directory. Every suite runs even when another fails; each writes its whole output to
`<log-dir>/<suite>.log`. Suites run two at a time (the machine's cores), except the
*exclusive* ones, which time real-time loops or wall-clock deadlines and run alone so that
the CPU they measure is not shared with another suite of ours (a machine's other load is
theirs to tolerate: their bounds are stated for it).

The summary lists passed / failed / skipped per suite with its time, every failing test by
name and the tail of its log, and ends with the plain line `total: N passed, N failed, N
skipped`. The exit status is 1 when any test or suite failed (a crash, a timeout or a
build failure counts as a failure of that suite), else 0.

Usage: run_tests.py --build-json FILE --log-dir DIR [--jobs N] [--pytest NAME=DIR]...
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

# Test binaries that time real-time loops or wall-clock deadlines (watchdog stops, deadline
# misses, a 1 kHz plant on the wall clock): each runs with no other suite of ours beside it.
EXCLUSIVE = {
    "fault_injection",
    "fleet",
    "isolation",
    "loaded_realtime",
    "netns_zenohd",
    "realtime_options",
    "soak",
    "tls_acl",
    "watchdog",
    "watchdog_timing",
}

# One suite may take this long before it is stopped and counted as failed [s]. The longest
# suite (soak) takes about 3 min on a quiet 2-core machine.
SUITE_TIMEOUT_S = float(os.environ.get("WMR_SUITE_TIMEOUT_S", "1200"))

LIBTEST_LINE = re.compile(r"^test (\S+) \.\.\. (ok|FAILED|ignored)")
LIBTEST_RESULT = re.compile(
    r"^test result: (?:ok|FAILED)\. (\d+) passed; (\d+) failed; (\d+) ignored"
)


@dataclass
class Suite:
    name: str
    argv: list[str]
    cwd: Path
    kind: str  # "rust" | "pytest"
    exclusive: bool = False
    junit: Path | None = None
    passed: int = 0
    failed: int = 0
    skipped: int = 0
    failures: list[str] = field(default_factory=list)
    problem: str = ""  # crash, timeout, missing result line
    seconds: float = 0.0
    log: Path | None = None

    @property
    def ok(self) -> bool:
        return self.failed == 0 and not self.problem


def rust_suites(build_json: Path, repo: Path) -> list[Suite]:
    """The test executables of a `cargo test --no-run --message-format=json` build."""
    suites, seen = [], set()
    for line in build_json.read_text().splitlines():
        if not line.startswith("{"):
            continue
        msg = json.loads(line)
        if msg.get("reason") != "compiler-artifact" or not msg.get("executable"):
            continue
        if not msg.get("profile", {}).get("test"):
            continue
        target = msg["target"]
        pkg = msg["package_id"]
        # package_id: "path+file:///…/tests#wmr-tests@0.1.0" (or older "name version (…)").
        m = re.search(r"#([^@]+)@", pkg) or re.match(r"(\S+) ", pkg)
        crate = m.group(1) if m else pkg
        kinds = target["kind"]
        # One suite per test executable: a package's integration tests by name, its library's
        # and each binary's unit tests apart (a package may have a lib and several bins).
        if "test" in kinds:
            label = f"{crate}::{target['name']}"
        elif "bin" in kinds:
            label = f"{crate} (unit, bin {target['name']})"
        else:
            label = f"{crate} (unit)"
        if msg["executable"] in seen:
            continue
        seen.add(msg["executable"])
        manifest_dir = Path(msg["manifest_path"]).parent
        suites.append(
            Suite(
                name=label,
                # --show-output: the measurements passing tests print go to the log too.
                argv=[msg["executable"], "--show-output"],
                cwd=manifest_dir,
                kind="rust",
                exclusive="test" in kinds and target["name"] in EXCLUSIVE,
            )
        )
    return suites


def pytest_suite(name: str, directory: Path, python: str, log_dir: Path) -> Suite:
    junit = log_dir / f"{name}.junit.xml"
    return Suite(
        name=name,
        argv=[python, "-m", "pytest", "-ra", f"--junitxml={junit}", "tests"],
        cwd=directory,
        kind="pytest",
        junit=junit,
    )


def parse_rust(suite: Suite, text: str, rc: int) -> None:
    result_seen = False
    for line in text.splitlines():
        m = LIBTEST_LINE.match(line)
        if m and m.group(2) == "FAILED":
            suite.failures.append(m.group(1))
        r = LIBTEST_RESULT.match(line)
        if r:
            result_seen = True
            suite.passed += int(r.group(1))
            suite.failed += int(r.group(2))
            suite.skipped += int(r.group(3))
    if not result_seen and not suite.problem:
        suite.problem = f"exit {rc} without a result line (crashed?)"
        suite.failed = max(suite.failed, 1)
    elif rc != 0 and suite.failed == 0 and not suite.problem:
        suite.problem = f"exit {rc} with no failing test"


def parse_pytest(suite: Suite, rc: int) -> None:
    if suite.junit is None or not suite.junit.exists():
        if not suite.problem:
            suite.problem = f"exit {rc} without a JUnit report"
        return
    root = ET.parse(suite.junit).getroot()
    for case in root.iter("testcase"):
        name = f"{case.get('classname', '')}::{case.get('name', '')}"
        if case.find("failure") is not None or case.find("error") is not None:
            suite.failed += 1
            suite.failures.append(name)
        elif case.find("skipped") is not None:
            suite.skipped += 1
        else:
            suite.passed += 1
    # pytest exit 5: no test collected, which is not a pass.
    if rc == 5 and not suite.problem:
        suite.problem = "no test collected"
    elif rc != 0 and suite.failed == 0 and not suite.problem:
        suite.problem = f"exit {rc} with no failing test"


def run(suite: Suite, log_dir: Path, env: dict[str, str]) -> None:
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", suite.name)
    suite.log = log_dir / f"{safe}.log"
    t0 = time.monotonic()
    with open(suite.log, "w") as out:
        out.write(f"$ (cd {suite.cwd} && {' '.join(suite.argv)})\n")
        out.flush()
        # Its own process group, so that a timeout stops the processes its tests spawned too.
        proc = subprocess.Popen(
            suite.argv,
            cwd=suite.cwd,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            rc = proc.wait(timeout=SUITE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            rc = proc.wait()
            suite.problem = f"timed out after {SUITE_TIMEOUT_S:.0f} s"
            suite.failed = max(suite.failed, 1)
    suite.seconds = time.monotonic() - t0
    text = suite.log.read_text(errors="replace")
    if suite.kind == "rust":
        parse_rust(suite, text, rc)
    else:
        parse_pytest(suite, rc)


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


class Progress:
    def __init__(self, total: int) -> None:
        self.total, self.done, self.lock = total, 0, threading.Lock()
        self.t0 = time.monotonic()

    def report(self, s: Suite) -> None:
        with self.lock:
            self.done += 1
            verdict = "ok  " if s.ok else "FAIL"
            extra = f"; {s.problem}" if s.problem else ""
            print(
                f"[{self.done:>3}/{self.total} +{time.monotonic() - self.t0:5.0f} s] {verdict} "
                f"{s.name:<44} {s.seconds:7.1f} s  "
                f"{s.passed} passed, {s.failed} failed, {s.skipped} skipped{extra}",
                flush=True,
            )


def schedule(suites: list[Suite], jobs: int, log_dir: Path, env: dict[str, str]) -> None:
    """Shared suites `jobs` at a time (pytest and the big ones first), then the exclusive
    ones one by one."""
    progress = Progress(len(suites))
    shared = [s for s in suites if not s.exclusive]
    shared.sort(key=lambda s: (s.kind != "pytest", s.kind == "rust" and "(unit)" in s.name))
    queue, lock = list(shared), threading.Lock()

    def worker() -> None:
        while True:
            with lock:
                if not queue:
                    return
                s = queue.pop(0)
            run(s, log_dir, env)
            progress.report(s)

    threads = [threading.Thread(target=worker) for _ in range(max(1, jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for s in (s for s in suites if s.exclusive):
        run(s, log_dir, env)
        progress.report(s)


ERROR_LINE = re.compile(r"\bERROR\b|\berror:|\bError:|exited|refused|did not come up|timed out")


def failure_excerpt(s: Suite, lines: int = 40, errors: int = 12) -> str:
    """The log's end (from the failures section of a Rust suite), after the last few lines
    anywhere in the log that look like a child process's error (a spawned binary's stderr
    comes before the test's own verdict)."""
    full = s.log.read_text(errors="replace").splitlines() if s.log else []
    text = full
    if s.kind == "rust" and "failures:" in full:
        text = full[full.index("failures:"):]
    end = text[-lines:]
    seen = set(end)
    flagged = [l for l in full if ERROR_LINE.search(l) and l not in seen][-errors:]
    out = []
    if flagged:
        out.append("    (error lines earlier in the log:)")
        out += ["    " + l[:300] for l in flagged]
    out += ["    " + l for l in end]
    return "\n".join(out)


def summary(suites: list[Suite], wall: float, load0: str) -> int:
    width = max(len(s.name) for s in suites)
    print("\n== test summary")
    print(f"{'suite':<{width}}  verdict  passed  failed  skipped   time")
    for s in suites:
        verdict = "ok" if s.ok else "FAILED"
        print(
            f"{s.name:<{width}}  {verdict:<7}  {s.passed:>6}  {s.failed:>6}  {s.skipped:>7}  "
            f"{s.seconds:5.0f} s"
        )
    bad = [s for s in suites if not s.ok]
    for s in bad:
        print(f"\n-- {s.name} FAILED{': ' + s.problem if s.problem else ''} (log: {s.log})")
        for name in s.failures:
            print(f"   failed: {name}")
        print(failure_excerpt(s))
    p = sum(s.passed for s in suites)
    f = sum(s.failed for s in suites)
    k = sum(s.skipped for s in suites)
    print(
        f"\n{len(suites)} suites, {len(bad)} failed; wall {wall:.0f} s; load average "
        f"{load0} at the start, {loadavg()} at the end; logs in {suites[0].log.parent}"
    )
    if bad:
        print("failing tests: " + ", ".join(n for s in bad for n in (s.failures or [s.name])))
    print(f"total: {p} passed, {f} failed, {k} skipped")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-json", type=Path, required=True)
    ap.add_argument("--log-dir", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--python", default=sys.executable, help="the venv's interpreter")
    ap.add_argument("--pytest", action="append", default=[], metavar="NAME=DIR")
    ap.add_argument(
        "--filter",
        default="",
        help="run only the suites whose name contains one of these comma-separated texts",
    )
    a = ap.parse_args()
    repo = Path(__file__).resolve().parent.parent
    a.log_dir.mkdir(parents=True, exist_ok=True)
    for old in a.log_dir.glob("*"):
        old.unlink()
    suites = rust_suites(a.build_json, repo)
    for spec in a.pytest:
        name, _, d = spec.partition("=")
        suites.append(pytest_suite(name, (repo / d).resolve(), a.python, a.log_dir))
    if a.filter:
        wanted = [w for w in a.filter.split(",") if w]
        suites = [s for s in suites if any(w in s.name for w in wanted)]
    if not suites:
        print("no test suite found", file=sys.stderr)
        print("total: 0 passed, 1 failed, 0 skipped")
        return 1
    env = dict(os.environ)
    load0, t0 = loadavg(), time.monotonic()
    print(
        f"== {len(suites)} suites ({sum(s.exclusive for s in suites)} exclusive), "
        f"{a.jobs} at a time; load average {load0}",
        flush=True,
    )
    schedule(suites, a.jobs, a.log_dir, env)
    return summary(suites, time.monotonic() - t0, load0)


if __name__ == "__main__":
    sys.exit(main())
