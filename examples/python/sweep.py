"""Run a sweep of `karman run` jobs on a Dask cluster and collect their summaries in one CSV.

    python examples/python/sweep.py jobs.json --out out/sweep
    python examples/python/sweep.py jobs.json --out out/sweep --workers 4 --csv out/sweep.csv
    python examples/python/sweep.py jobs.json --out /shared/sweep --scheduler tcp://10.0.0.5:8786
    python examples/python/sweep.py --study error-vs-time --quick --out out/error-vs-time

Jobs file: a JSON list of objects, one per `karman run` (here run from the repository root):

    [
      {"name": "re100", "scene": "fmu/resources/small.toml", "set": ["fluid.re=100"], "t_end": 0.2},
      {"name": "re200", "scene": "fmu/resources/small.toml", "set": ["fluid.re=200"], "t_end": 0.2,
       "threads": 2}
    ]

* `name` (string, unique): the run's folder, OUT/runs/NAME (letters, digits, `.`, `_`, `-`, `+`,
  `=`, `,`; no path separators);
* `scene` (string): a built-in scene name or a .toml path (a relative path is taken from the
  current directory);
* `set` (list of `key.path=value` strings, optional): `--set` overrides;
* `t_end` (positive number, optional): `--t-end`;
* `threads` (integer >= 1, optional, default 1): `--threads`;
* any other key with a scalar value (string, number, bool, null) is carried into the CSV as an
  extra column after the summary's fields (as `KEY_requested` if KEY is already a column, e.g.
  the study plans' `re`).

Each job runs `karman run SCENE --out OUT/runs/NAME --quiet --threads N [--t-end T] [--set ...]`
as a subprocess of a Dask worker: by default a LocalCluster on this machine (`--workers N`
processes, default 2, one thread each), or the cluster of `--scheduler ADDRESS` (then the karman
binary and OUT must be at the same paths on every worker, e.g. a shared file system). At most as
many jobs as the cluster has worker threads are submitted at a time, so a worker that dies takes
no other job down with it (with one-thread workers). A job's folder is emptied before it runs.

Results are gathered as they complete into OUT/sweep.csv (or `--csv FILE`), one row per job in
the jobs file's order, columns

    job,status,error,scene,set,t_end_requested,<summary fields>,<extra job keys>

with the summary fields re, t_end, steps, wall_seconds, threads, particles_mean, particles_final,
strouhal_probe, strouhal_lift, cd_mean, cl_amplitude, cl_high_frequency_ratio, mean_iterations,
max_density_error, mean_density_error, mass_initial, mass_in, mass_out, mass_final (empty where
the summary has null or there is no summary); `set` is the overrides joined with `;`. The CSV is
rewritten (atomically) each time a job completes, the unfinished jobs as rows with status
`pending`, so a driver that crashes or is interrupted leaves a CSV of everything finished so far
(and every finished run's summary.json is in OUT/runs/NAME anyway).

Status is `ok` or `failed`; every job gets a row, whatever happens to it:

* karman exits non-zero: `failed`, `error` is karman's `karman: error: CAUSE`;
* karman exits 0 but leaves no readable summary.json, or a job exceeds `--timeout`: `failed`;
* the worker running it dies (each death is retried on another worker up to `--allowed-failures`
  times, default 1, then Dask gives up with KilledWorker) or the task raises any other
  exception: `failed`, `error` "worker died: ...".

OUT/runs/NAME/summary.json always agrees with the row: for a failed job whose karman wrote none
the driver writes {"status": "failed", "error": CAUSE, "scene": SCENE} (and marks a summary that
says "ok" for a job that failed anyway as failed, keeping its fields).

Study mode (`--study NAME [--quick | --finest]`): the jobs come from `karman study NAME
[--quick | --finest] --plan` (a JSON list in the jobs-file format, with extra keys such as
method, re, resolution; `--finest`, error-vs-time only, adds the D/d = 20 rung), run into
OUT/runs/NAME exactly as above; then `karman study NAME [--quick] --out OUT --no-run` reads
OUT/runs/*/summary.json and writes the study's own outputs (for error-vs-time:
OUT/error-vs-runtime.csv, .md and .png), the same rows as `karman study NAME [--quick] --out
OUT` except for the measured wall times. Jobs running side by side share the machine's cores, so
their wall_seconds (the runtime axis of error-vs-time) are larger than those of one job at a time
(as with `karman study`'s own `--jobs 2`): use `--workers 1`, or workers on separate machines,
when the runtimes matter.

Exit status: 0 when every job is ok, 1 when any failed (one line per failed job on stderr, and in
study mode also when the study's --no-run step fails), 2 for bad arguments, a bad jobs file or a
cluster that cannot be reached, 130 when interrupted.

`--karman PATH`: the binary (default: $KARMAN_BIN if set, else target/release/karman of this
repository, else `karman` on PATH). Needs `dask[distributed]` (`pip install "dask[distributed]"`).
"""

import argparse
import csv
import difflib
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

FIRST_COLUMNS = ["job", "status", "error", "scene", "set", "t_end_requested"]
SUMMARY_FIELDS = [
    "re", "t_end", "steps", "wall_seconds", "threads", "particles_mean", "particles_final",
    "strouhal_probe", "strouhal_lift", "cd_mean", "cl_amplitude", "cl_high_frequency_ratio",
    "mean_iterations", "max_density_error", "mean_density_error",
    "mass_initial", "mass_in", "mass_out", "mass_final",
]
JOB_KEYS = ["name", "scene", "set", "t_end", "threads"]
NAME_RE = re.compile(r"^[A-Za-z0-9_.+=,-]+$")


def fatal(message):
    """Stop with exit status 2 (bad arguments, jobs file or cluster)."""
    print(f"sweep: error: {message}", file=sys.stderr)
    sys.exit(2)


class JobsError(Exception):
    """A jobs file (or study plan) that is not a valid list of jobs."""


# ---------------------------------------------------------------------------------------------
# jobs


def validate_jobs(data, source):
    """The list of jobs in `data` (parsed JSON), checked; raises JobsError listing every problem."""
    if not isinstance(data, list):
        raise JobsError(f"{source}: expected a JSON list of job objects, got {type(data).__name__}")
    if not data:
        raise JobsError(f"{source}: the list of jobs is empty")
    problems = []
    seen = {}
    jobs = []
    for i, job in enumerate(data):
        where = f"job {i + 1}"
        if not isinstance(job, dict):
            problems.append(f"{where}: expected an object, got {type(job).__name__}")
            continue
        name = job.get("name")
        if isinstance(name, str):
            where = f"job {i + 1} ({name!r})"
        bad = []
        if "name" not in job:
            bad.append("missing key `name`")
        elif not isinstance(name, str):
            bad.append(f"`name` must be a string, got {json.dumps(name)}")
        elif name in (".", "..") or not NAME_RE.match(name):
            bad.append(f"`name` {name!r} is not usable as a folder name "
                       "(letters, digits and . _ - + = , only)")
        else:
            other = seen.get(name.lower())
            if other is not None:
                same = ("the same name" if data[other]["name"] == name
                        else "a name differing only in case")
                bad.append(f"{same} as job {other + 1} (names must be unique: each is a folder)")
            else:
                seen[name.lower()] = i
        scene = job.get("scene")
        if "scene" not in job:
            bad.append("missing key `scene`")
        elif not isinstance(scene, str) or not scene.strip():
            bad.append(f"`scene` must be a non-empty string, got {json.dumps(scene)}")
        elif scene.startswith("-"):
            bad.append(f"`scene` {scene!r} must not start with `-`")
        sets = job.get("set", [])
        if not isinstance(sets, list):
            bad.append("`set` must be a list of \"key.path=value\" strings, "
                       f"got {json.dumps(sets)}")
        else:
            for s in sets:
                if not isinstance(s, str) or "=" not in s or not s.split("=", 1)[0].strip() \
                        or s.startswith("-"):
                    bad.append(f"`set` entry {json.dumps(s)} is not a \"key.path=value\" string")
        if "t_end" in job and job["t_end"] is not None:
            t = job["t_end"]
            number = isinstance(t, (int, float)) and not isinstance(t, bool)
            if not number or not math.isfinite(t) or t <= 0:
                bad.append(f"`t_end` must be a positive number, got {json.dumps(t)}")
        if "threads" in job and job["threads"] is not None:
            n = job["threads"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                bad.append(f"`threads` must be an integer >= 1, got {json.dumps(n)}")
        for key, value in job.items():
            if key in JOB_KEYS:
                continue
            close = difflib.get_close_matches(key, JOB_KEYS, n=1, cutoff=0.75)
            if close:
                bad.append(f"unknown key `{key}` (did you mean `{close[0]}`?)")
            elif not (value is None or isinstance(value, (str, int, float, bool))):
                bad.append(f"extra key `{key}` must have a scalar value to be carried into the "
                           f"CSV, got {json.dumps(value)}")
        if bad:
            problems.extend(f"{where}: {b}" for b in bad)
            continue
        clean = dict(job)
        clean["set"] = list(sets)
        clean["t_end"] = None if job.get("t_end") is None else float(job["t_end"])
        clean["threads"] = 1 if job.get("threads") is None else int(job["threads"])
        jobs.append(clean)
    if problems:
        raise JobsError(f"{source}: {len(problems)} problem(s):\n  " + "\n  ".join(problems))
    return jobs


def resolve_scene(scene):
    """A scene as karman should see it on a worker: relative .toml paths made absolute."""
    p = Path(scene)
    if scene.endswith(".toml") or os.sep in scene or "/" in scene:
        if not p.is_absolute() and p.exists():
            return str(p.resolve())
    return scene


def extra_columns(jobs):
    """(job key, CSV column) of the jobs' extra keys, in first-seen order."""
    taken = set(FIRST_COLUMNS) | set(SUMMARY_FIELDS)
    out = []
    for job in jobs:
        for key in job:
            if key in JOB_KEYS or key in (k for k, _ in out):
                continue
            col = f"{key}_requested" if key in taken else key
            taken.add(col)
            out.append((key, col))
    return out


# ---------------------------------------------------------------------------------------------
# the task run on a worker (self-contained: cloudpickled by value from __main__)


def run_job(job, karman, out_root, timeout=None):
    """Run one job with karman on this worker; returns a plain dict, never raises."""
    import ctypes
    import json as _json
    import shutil as _shutil
    import signal as _signal
    import socket
    import subprocess as _sp
    import sys as _sys
    import time as _time
    from pathlib import Path as _Path

    run_dir = _Path(out_root) / "runs" / job["name"]
    result = {"name": job["name"], "host": socket.gethostname(), "returncode": None,
              "status": "failed", "error": None, "summary": None, "elapsed": None}

    def fail_summary(cause, summary):
        """Make runs/NAME/summary.json say failed (karman wrote none, or one saying ok)."""
        if summary is None:
            summary = {"status": "failed", "error": cause, "scene": job["scene"]}
        else:
            summary = dict(summary, status="failed", error=cause)
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            tmp = run_dir / "summary.json.tmp"
            tmp.write_text(_json.dumps(summary, indent=2) + "\n")
            tmp.replace(run_dir / "summary.json")
        except OSError as e:
            cause = f"{cause} (and writing its summary.json failed: {e})"
        result.update(error=cause, summary=summary)
        return result

    try:
        if run_dir.exists():
            _shutil.rmtree(run_dir)
        run_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return fail_summary(f"cannot prepare {run_dir}: {e}", None)

    cmd = [karman, "run", job["scene"], "--out", str(run_dir), "--quiet",
           "--threads", str(job.get("threads") or 1)]
    if job.get("t_end") is not None:
        cmd += ["--t-end", repr(float(job["t_end"]))]
    for s in job.get("set") or []:
        cmd += ["--set", s]

    # On Linux karman gets SIGKILL when the worker dies (PR_SET_PDEATHSIG), so a retried job
    # never has an orphan of its earlier attempt still writing into the same folder.
    prctl = None
    if _sys.platform.startswith("linux"):
        try:
            prctl = ctypes.CDLL(None, use_errno=True).prctl
        except (OSError, AttributeError):
            prctl = None
    kill = int(_signal.SIGKILL)

    def preexec():
        prctl(1, kill, 0, 0, 0)  # PR_SET_PDEATHSIG

    t0 = _time.monotonic()
    try:
        proc = _sp.run(cmd, stdin=_sp.DEVNULL, stdout=_sp.PIPE, stderr=_sp.PIPE, text=True,
                       errors="replace", timeout=timeout,
                       preexec_fn=preexec if prctl is not None else None)
    except _sp.TimeoutExpired:
        result["elapsed"] = _time.monotonic() - t0
        summary = _read_summary(run_dir)[0]
        return fail_summary(f"timed out after {timeout:g} s (--timeout)", summary)
    except OSError as e:
        return fail_summary(f"cannot start karman ({karman}): {e}", None)
    result["elapsed"] = _time.monotonic() - t0
    result["returncode"] = proc.returncode
    summary, problem = _read_summary(run_dir)

    if proc.returncode != 0:
        cause = _karman_cause(proc.stderr, proc.returncode)
        if summary is not None and summary.get("status") == "failed":
            result.update(error=cause, summary=summary)
            return result
        return fail_summary(cause, summary)
    if summary is None:
        return fail_summary(f"karman exited 0 but {problem}", None)
    if summary.get("status") != "ok":
        cause = summary.get("error") or f"summary.json has status {summary.get('status')!r}"
        result.update(error=cause, summary=summary)
        return result
    result.update(status="ok", summary=summary)
    return result


def _read_summary(run_dir):
    """(summary dict or None, why not)."""
    path = run_dir / "summary.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None, f"wrote no {path}"
    except (OSError, ValueError) as e:
        return None, f"{path} is unreadable: {e}"
    if not isinstance(data, dict):
        return None, f"{path} is not a JSON object"
    return data, None


def _karman_cause(stderr, returncode):
    """The cause karman gave on stderr (`karman: error: CAUSE`), or a description of its exit."""
    marker = "karman: error: "
    at = stderr.rfind(marker)
    if at >= 0:
        return " ".join(stderr[at + len(marker):].split())
    last = next((l.strip() for l in reversed(stderr.splitlines()) if l.strip()), "")
    if returncode < 0:
        try:
            sig = signal.Signals(-returncode).name
        except ValueError:
            sig = f"signal {-returncode}"
        what = f"karman was killed by {sig}"
    else:
        what = f"karman exited with status {returncode}"
    return f"{what}: {last}" if last else what


# ---------------------------------------------------------------------------------------------
# rows and the CSV


def fmt(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return repr(value)
    return value


def make_row(job, status, error, summary, extras):
    row = {
        "job": job["name"], "status": status, "error": error or "", "scene": job["scene"],
        "set": ";".join(job["set"]), "t_end_requested": fmt(job["t_end"]),
    }
    summary = summary or {}
    for f in SUMMARY_FIELDS:
        v = summary.get(f)
        row[f] = fmt(v) if isinstance(v, (int, float, str)) or v is None else json.dumps(v)
    for key, col in extras:
        row[col] = fmt(job.get(key))
    return row


def write_csv(path, jobs, rows, extras):
    """Write every job's row (a `pending` row for an unfinished one), atomically."""
    columns = FIRST_COLUMNS + SUMMARY_FIELDS + [c for _, c in extras]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n")
        w.writeheader()
        for job in jobs:
            w.writerow(rows.get(job["name"]) or make_row(job, "pending", "", None, extras))
    tmp.replace(path)


def failed_by_worker(job, out_root, cause, extras, since):
    """Row for a job whose task did not return: make its summary.json say failed.

    A summary.json older than the sweep (`since`, a time.time()) is a previous sweep's, left
    because the task never got to empty the folder: it is replaced, not carried into the row.
    """
    run_dir = out_root / "runs" / job["name"]
    summary, _ = _read_summary(run_dir)
    try:
        if summary is not None and (run_dir / "summary.json").stat().st_mtime < since:
            summary = None
    except OSError:
        summary = None
    if summary is None or summary.get("status") != "failed":
        new = ({"status": "failed", "error": cause, "scene": job["scene"]} if summary is None
               else dict(summary, status="failed", error=cause))
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            tmp = run_dir / "summary.json.tmp"
            tmp.write_text(json.dumps(new, indent=2) + "\n")
            tmp.replace(run_dir / "summary.json")
            summary = new
        except OSError as e:
            print(f"sweep: cannot write {run_dir / 'summary.json'}: {e}", file=sys.stderr)
    return make_row(job, "failed", cause, summary, extras)


# ---------------------------------------------------------------------------------------------
# the sweep


def find_karman(given, local):
    """The karman command to give the workers."""
    if given is None:
        env = os.environ.get("KARMAN_BIN")
        if env:
            given = env
        elif (ROOT / "target" / "release" / "karman").exists():
            given = str(ROOT / "target" / "release" / "karman")
        else:
            given = "karman"
    if os.sep in given or "/" in given:
        p = Path(given).resolve()
        if local and not os.access(p, os.X_OK):
            fatal(f"karman binary {p} does not exist or is not executable "
                  "(build it with `cargo build --release`, or pass --karman PATH)")
        return str(p)
    found = shutil.which(given)
    if found:
        return found
    if local:
        fatal(f"no `{given}` on PATH and no {ROOT}/target/release/karman "
              "(build it with `cargo build --release`, or pass --karman PATH)")
    return given  # resolved on the remote workers' PATH


def run_sweep(jobs, out_root, csv_path, karman, args):
    """Run every job on the cluster; returns the rows (job name -> row)."""
    import dask
    from dask.distributed import Client, LocalCluster, as_completed
    from distributed.scheduler import KilledWorker

    extras = extra_columns(jobs)
    rows = {}
    names = {j["name"] for j in jobs}
    runs = out_root / "runs"
    if runs.is_dir():
        stale = sorted(p.name for p in runs.iterdir() if p.is_dir() and p.name not in names)
        if stale:
            print(f"sweep: warning: {runs} also holds runs not in this sweep: {', '.join(stale)}"
                  " (tools reading runs/*/summary.json will see them)", file=sys.stderr)
    write_csv(csv_path, jobs, rows, extras)

    config = {"distributed.scheduler.allowed-failures": args.allowed_failures}
    cluster = None
    with dask.config.set(config):
        try:
            if args.scheduler:
                client = Client(args.scheduler, timeout=args.connect_timeout)
                client.wait_for_workers(1, timeout=args.connect_timeout)
            else:
                import logging
                cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.CRITICAL)
                client = Client(cluster)
                client.wait_for_workers(args.workers, timeout=args.connect_timeout)
        except Exception as e:  # noqa: BLE001 - any failure to get a cluster is fatal
            if cluster is not None:
                cluster.close()
            fatal(f"cannot start or reach the Dask cluster: {type(e).__name__}: {e}")
        where = args.scheduler or f"a LocalCluster of {args.workers} worker(s)"
        print(f"sweep: {len(jobs)} job(s) on {where}, karman {karman}, output in {out_root}",
              flush=True)

        started = time.time()
        todo = list(jobs)
        futures = {}
        done = 0
        tag = uuid.uuid4().hex[:8]

        def slots():
            try:
                return max(1, sum(client.nthreads().values()))
            except Exception:  # noqa: BLE001
                return 1

        def submit(ac):
            # No more jobs in flight than worker threads: the scheduler then gives each worker
            # one job, and a worker's death is charged to the job that was running on it only.
            while todo and len(futures) < slots():
                job = todo.pop(0)
                fut = client.submit(run_job, job, karman, str(out_root), args.timeout,
                                    key=f"karman-run-{job['name']}-{tag}", pure=False)
                futures[fut.key] = job
                ac.add(fut)

        try:
            ac = as_completed([])
            submit(ac)
            while futures:
                for fut in ac:
                    job = futures.pop(fut.key)
                    try:
                        res = fut.result()
                    except (KeyboardInterrupt, SystemExit):
                        raise
                    except KilledWorker as e:
                        cause = (f"worker died: {e.allowed_failures + 1} worker(s) died while "
                                 f"running this job (KilledWorker; last {e.last_worker.address})")
                        rows[job["name"]] = failed_by_worker(job, out_root, cause, extras, started)
                    except BaseException as e:  # noqa: BLE001 - every job gets a row
                        cause = f"worker died: {type(e).__name__}: {e}"
                        rows[job["name"]] = failed_by_worker(job, out_root, cause, extras, started)
                    else:
                        rows[job["name"]] = make_row(job, res["status"], res["error"],
                                                     res["summary"], extras)
                    fut.release()
                    done += 1
                    row = rows[job["name"]]
                    if row["status"] == "ok":
                        note = f"ok, {float(row['wall_seconds'] or 'nan'):.1f} s"
                    else:
                        note = f"failed: {row['error']}"
                    print(f"sweep: [{done}/{len(jobs)}] {job['name']}: {note}", flush=True)
                    write_csv(csv_path, jobs, rows, extras)
                    submit(ac)
                if futures:  # as_completed ran dry before the new futures were added
                    time.sleep(0.05)
        except KeyboardInterrupt:
            write_csv(csv_path, jobs, rows, extras)
            print(f"sweep: interrupted; {len(rows)} of {len(jobs)} job(s) finished, in {csv_path}",
                  file=sys.stderr)
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    write_csv(csv_path, jobs, rows, extras)
    return rows


def study_flags(args):
    """The study's variant flags, passed to both `--plan` and `--no-run`."""
    return (["--quick"] if args.quick else []) + (["--finest"] if args.finest else [])


def study_plan(karman, study, flags):
    cmd = [karman, "study", study] + flags + ["--plan"]
    try:
        proc = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True)
    except OSError as e:
        fatal(f"cannot run {' '.join(cmd)}: {e}")
    if proc.returncode != 0:
        fatal(f"`{' '.join(cmd)}` failed (status {proc.returncode}): {proc.stderr.strip()}")
    try:
        data = json.loads(proc.stdout)
    except ValueError as e:
        fatal(f"`{' '.join(cmd)}` did not print a JSON list of jobs: {e}")
    return data, " ".join(cmd[1:])


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Run `karman run` jobs (a JSON jobs file, or a study's plan) on a Dask cluster "
                    "and collect their summaries in one CSV. See the module docstring for the "
                    "jobs-file format and the CSV's columns.",
        epilog="examples:\n"
               "  python examples/python/sweep.py jobs.json --out out/sweep\n"
               "  python examples/python/sweep.py jobs.json --out out/sweep \\\n"
               "      --scheduler tcp://host:8786\n"
               "  python examples/python/sweep.py --study error-vs-time --quick --out out/evt\n"
               "exit status: 0 all jobs ok, 1 a job failed, 2 bad input or no cluster",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("jobs", nargs="?", type=Path, help="JSON jobs file (not with --study)")
    p.add_argument("--out", type=Path, required=True, help="output folder: runs in OUT/runs/NAME")
    p.add_argument("--csv", type=Path, help="the results CSV (default OUT/sweep.csv)")
    p.add_argument("--study", metavar="NAME",
                   help="take the jobs from `karman study NAME --plan` and finish with "
                        "`karman study NAME --out OUT --no-run` (e.g. error-vs-time)")
    p.add_argument("--quick", action="store_true", help="with --study: the study's quick variant")
    p.add_argument("--finest", action="store_true",
                   help="with --study error-vs-time: add the D/d = 20 rung")
    p.add_argument("--workers", type=int, default=2,
                   help="LocalCluster worker processes, one thread each (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="connect to this Dask scheduler instead of starting a LocalCluster "
                        "(karman and OUT must be at the same paths on the workers)")
    p.add_argument("--karman", metavar="PATH",
                   help="karman binary (default: $KARMAN_BIN, else target/release/karman of this "
                        "repository, else `karman` on PATH)")
    p.add_argument("--allowed-failures", type=int, default=1, metavar="N",
                   help="re-run a job whose worker died up to N times before reporting it "
                        "failed (distributed.scheduler.allowed-failures; LocalCluster only, a "
                        "--scheduler cluster uses its own setting; default 1)")
    p.add_argument("--timeout", type=float, metavar="SECONDS",
                   help="fail a job whose karman runs longer than this (default: no limit)")
    p.add_argument("--connect-timeout", type=float, default=60.0, metavar="SECONDS",
                   help="time to wait for the cluster and its workers (default 60)")
    args = p.parse_args(argv)
    if args.study and args.jobs is not None:
        p.error("give either a jobs file or --study, not both")
    if not args.study and args.jobs is None:
        p.error("give a jobs file, or --study NAME")
    if args.quick and not args.study:
        p.error("--quick goes with --study")
    if args.finest and args.study != "error-vs-time":
        p.error("--finest goes with --study error-vs-time")
    if args.finest and args.quick:
        p.error("--finest and --quick exclude each other")
    if args.workers < 1:
        p.error("--workers must be at least 1")
    if args.allowed_failures < 0:
        p.error("--allowed-failures must be at least 0")
    if args.timeout is not None and not args.timeout > 0:
        p.error("--timeout must be positive")
    return args


def main(argv=None):
    args = parse_args(argv)
    local = args.scheduler is None
    karman = find_karman(args.karman, local)
    out_root = args.out.resolve()
    csv_path = (args.csv or out_root / "sweep.csv").resolve()

    if args.study:
        data, source = study_plan(karman, args.study, study_flags(args))
    else:
        source = str(args.jobs)
        try:
            data = json.loads(args.jobs.read_text())
        except OSError as e:
            fatal(f"cannot read the jobs file: {e}")
        except ValueError as e:
            fatal(f"{source} is not valid JSON: {e}")
    try:
        jobs = validate_jobs(data, source)
    except JobsError as e:
        fatal(f"{e}")
    for job in jobs:
        job["scene"] = resolve_scene(job["scene"])

    try:
        rows = run_sweep(jobs, out_root, csv_path, karman, args)
    except KeyboardInterrupt:
        return 130
    failed = [rows[j["name"]] for j in jobs if rows[j["name"]]["status"] != "ok"]
    print(f"sweep: {len(jobs) - len(failed)} of {len(jobs)} job(s) ok; results in {csv_path}",
          flush=True)
    for row in failed:
        print(f"sweep: failed: {row['job']}: {row['error']}", file=sys.stderr)
    status = 1 if failed else 0

    if args.study:
        cmd = [karman, "study", args.study] + study_flags(args) + \
              ["--out", str(out_root), "--no-run"]
        print(f"sweep: {' '.join(cmd)}", flush=True)
        try:
            proc = subprocess.run(cmd, stdin=subprocess.DEVNULL)
        except OSError as e:
            print(f"sweep: error: cannot run {' '.join(cmd)}: {e}", file=sys.stderr)
            return 1
        if proc.returncode != 0:
            why = " (it reports the failed jobs above)" if failed else ""
            print(f"sweep: `{' '.join(cmd)}` exited with status {proc.returncode}{why}",
                  file=sys.stderr)
            return 1
    return status


if __name__ == "__main__":
    sys.exit(main())
