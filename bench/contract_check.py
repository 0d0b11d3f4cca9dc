"""The contract files of the six samples, hashed: run before and after a change that
must not change them (a restructuring), then compare.

    python bench/contract_check.py --out /tmp/before.json
    ... change the code ...
    python bench/contract_check.py --out /tmp/after.json --compare /tmp/before.json

Per sample part: ``sample`` (seed 0), then ``plan`` with the default options and
``--no-picture``; for the plate also the standalone ``mesh``, ``segment`` and
``post``. Hashed: plan.json, trajectory.csv, rapid/*.mod, segments/segments.json,
post_report.json, every mesh written, and report.json without its ``seconds`` (the
run's timings, at any depth). Exit 1 when ``--compare`` finds a difference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SAMPLES = ("plate", "airfoil", "nosecone", "stiffener", "taper", "plate_hole")


def _cli(*args) -> int:
    return subprocess.run([sys.executable, "-m", "ndi_studio", *map(str, args)], capture_output=True, text=True).returncode


def _timeless(x):
    """``x`` without its ``seconds`` keys (the run's timings), at any depth."""
    if isinstance(x, dict):
        return {k: _timeless(v) for k, v in x.items() if k != "seconds"}
    if isinstance(x, list):
        return [_timeless(v) for v in x]
    return x


def _digest(path: Path) -> str:
    data = path.read_bytes()
    if path.name == "report.json":
        data = json.dumps(_timeless(json.loads(data)), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def _hash_folder(folder: Path, prefix: str, out: dict[str, str]) -> None:
    for p in sorted(folder.rglob("*")):
        if p.is_file() and (p.suffix in (".json", ".csv", ".mod", ".ply")) and ".failed" not in str(p):
            out[f"{prefix}/{p.relative_to(folder)}"] = _digest(p)


def run(work: Path, samples=SAMPLES) -> dict[str, str]:
    hashes: dict[str, str] = {}
    for name in samples:
        scan = work / f"{name}.ply"
        _cli("sample", name, "--out", scan)
        rc = _cli("plan", scan, "--out", work / name, "--no-picture")
        hashes[f"{name}/exit"] = str(rc)
        _hash_folder(work / name, name, hashes)
        print(f"{name}: exit {rc}", file=sys.stderr)
    plate = work / "plate.ply"
    hashes["standalone/mesh_exit"] = str(_cli("mesh", plate, "--out", work / "standalone" / "mesh.ply"))
    hashes["standalone/segment_exit"] = str(_cli("segment", work / "standalone" / "mesh.ply", "--out",
                                                 work / "standalone" / "segments"))
    hashes["standalone/post_exit"] = str(_cli("post", work / "plate" / "plan.json", "--out", work / "standalone" / "post"))
    _hash_folder(work / "standalone", "standalone", hashes)
    return hashes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="JSON of the hashes to write")
    ap.add_argument("--compare", help="an earlier --out to compare with")
    ap.add_argument("--samples", default=",".join(SAMPLES))
    ap.add_argument("--work", default=str(Path(tempfile.gettempdir()) / "ndi-contract-check"),
                    help="work folder, emptied first: the same for both runs (paths are part of report.json)")
    a = ap.parse_args(argv)
    work = Path(a.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    hashes = run(work, a.samples.split(","))
    Path(a.out).write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
    if not a.compare:
        return 0
    before = json.loads(Path(a.compare).read_text())
    diff = sorted(k for k in set(before) | set(hashes) if before.get(k) != hashes.get(k))
    for k in diff:
        print(f"DIFFERENT: {k}: {before.get(k, '(absent)')[:12]} -> {hashes.get(k, '(absent)')[:12]}")
    print(f"{len(hashes)} files, {len(diff)} different")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
