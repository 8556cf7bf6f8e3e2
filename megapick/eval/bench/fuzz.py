"""``megapick bench fuzz``: thousands of mutated scenario and design files through their loaders.

Every file comes from :class:`megapick.eval.file_fuzzer.FileFuzzer` (seeded mutations of the shipped files)
and is loaded as a user's file would be. Counted per format: files loaded, refused with one clear error,
and broken (an exception other than the loader's error, or a refusal that does not name its file and field,
or one too long to read); whether any file ran code; the wall time of a load (median, p95, max: how long a
user waits for the verdict). Broken files are kept in ``--out`` with the error, to be reproduced.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from megapick.console import console, print_error, print_table, progress
from megapick.eval.file_fuzzer import FORMATS, MARKER, FileFuzzer, Outcome, check_file, workspace

HELP = "fuzzed scenario and design files: loaded / refused / broken (tracebacks), code run, load times"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--files", type=int, default=10000, help="generated files per format (default 10000)")
    parser.add_argument("--formats", nargs="+", choices=FORMATS, default=list(FORMATS), help="formats to fuzz")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="keep the broken files here (default: not kept)")
    parser.add_argument("--json", type=Path, default=None, help="write the figures as JSON here")


def fuzz_format(fmt: str, files: int, seed: int, directory: Path, keep: Path | None) -> dict:
    """Generate and load ``files`` files of ``fmt`` in ``directory``; the figures of the format."""
    work = workspace(directory / fmt)
    marker = work / MARKER
    fuzzer = FileFuzzer(fmt, seed, marker)
    counts = {o.value: 0 for o in Outcome}
    times: list[float] = []
    broken: list[dict] = []
    with progress() as bar:
        task = bar.add_task(f"fuzz {fmt}", total=files)
        for i in range(files):
            text = fuzzer.generate()
            path = work / f"{fmt}-{i:06d}.yaml"
            if isinstance(text, bytes):
                path.write_bytes(text)
            else:
                path.write_text(text, encoding="utf-8")
            t0 = time.perf_counter()
            check = check_file(fmt, path)
            times.append(time.perf_counter() - t0)
            counts[check.outcome.value] += 1
            if not check.ok:
                row = {"file": path.name, "error": check.error}
                if keep is not None:
                    keep.mkdir(parents=True, exist_ok=True)
                    (keep / path.name).write_bytes(path.read_bytes())
                    row["kept"] = str(keep / path.name)
                broken.append(row)
            path.unlink()
            bar.advance(task)
    ms = np.asarray(times) * 1e3
    return {
        "format": fmt,
        "files": files,
        **counts,
        "code_ran": marker.exists(),
        "load_ms_median": float(np.median(ms)),
        "load_ms_p95": float(np.percentile(ms, 95)),
        "load_ms_max": float(ms.max()),
        "broken_files": broken[:50],
    }


def run(args: argparse.Namespace) -> int:
    if args.files < 1:
        print_error(f"--files must be at least 1, got {args.files}")
        return 2
    with tempfile.TemporaryDirectory(prefix="megapick-fuzz-") as tmp:
        results = [fuzz_format(fmt, args.files, args.seed, Path(tmp), args.out) for fmt in args.formats]
    print_table(
        f"fuzzed files (seed {args.seed})",
        ["format", "files", "loaded", "refused", "broken", "code ran", "load ms median", "p95", "max"],
        [
            [
                r["format"],
                r["files"],
                r["loaded"],
                r["refused"],
                r["broken"],
                "yes" if r["code_ran"] else "no",
                f"{r['load_ms_median']:.1f}",
                f"{r['load_ms_p95']:.1f}",
                f"{r['load_ms_max']:.1f}",
            ]
            for r in results
        ],
    )
    for r in results:
        for b in r["broken_files"][:5]:
            console.print(f"broken {r['format']} file {b['file']}: {b['error']}", highlight=False, soft_wrap=True)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"seed": args.seed, "formats": results}, indent=2))
        console.print(f"wrote {args.json}")
    return 0 if all(r["broken"] == 0 and not r["code_ran"] for r in results) else 1
