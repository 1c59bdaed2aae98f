"""Compare two ``mmnn paper`` output directories, case by case.

Each directory is first checked whole against its ``manifest.json`` (every
file it lists there, with its size and sha256: a deleted scenario folder
or an edited ``metrics.json`` is refused), and each case's
``metrics.json`` against ``summary.json``. Then ``DIR/summary.json`` of each
is compared, for every scenario and
every decoupler case present in both, ``rms_error_m``, ``max_error_m`` and
``reduction_factor`` to a relative tolerance. A regression check between
two versions of the code: ``mmnn compare OLD NEW --rtol 1e-9``.

An absolute tolerance on the errors (``--atol``, metres, 0 by default) lets
figures that sit at the floating-point resolution of the end-point
position pass: an error of 1e-9 m measured on an end-point 1.4 m from the
base is resolved to about 3e-16 m, so reordering one sum moves it by
1e-7 relative. A reduction factor then passes with its RMS error.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import InvalidParameter, MmnnError
from ..outputs import verify_output

#: The figures compared for every case.
COMPARED = ("rms_error_m", "max_error_m", "reduction_factor")


@dataclass(frozen=True)
class Difference:
    """One compared figure.

    Attributes:
        scenario: scenario name.
        case: decoupler type.
        key: the figure (one of :data:`COMPARED`).
        old: value in the first directory.
        new: value in the second.
        relative: ``|new - old| / |old|`` (0 when both are equal).
        absolute: ``|new - old|``.
    """

    scenario: str
    case: str
    key: str
    old: float
    new: float
    relative: float
    absolute: float


def read_summary(directory: str | Path) -> dict:
    """``summary.json`` of a paper output directory.

    Raises:
        MmnnError: missing or not an mmnn summary.
    """
    path = Path(directory) / "summary.json"
    try:
        summary = json.loads(path.read_text())
        summary["scenarios"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise MmnnError(
            f"{path} is not the summary.json of `mmnn paper`: {err}"
        ) from err
    return summary


def check_paper_dir(directory: str | Path) -> dict:
    """A paper directory's summary, once the directory is found whole.

    Raises:
        MmnnError: files its manifest lists are missing or changed, or a
            case's ``metrics.json`` disagrees with ``summary.json``.
    """
    directory = Path(directory)
    summary = read_summary(directory)
    problems = verify_output(directory)
    for name, block in summary["scenarios"].items():
        for case, figures in block.get("cases", {}).items():
            path = directory / name / case / "metrics.json"
            if not path.is_file():
                continue  # a run written without its files (--no-runs)
            try:
                metrics = json.loads(path.read_text())
                same = all(metrics.get(k) == figures.get(k) for k in COMPARED[:2])
            except (OSError, ValueError, AttributeError):
                same = False
            if not same:
                problems.append(
                    f"{name}/{case}/metrics.json disagrees with summary.json"
                )
    if problems:
        more = f" and {len(problems) - 3} more" if len(problems) > 3 else ""
        raise MmnnError(
            f"{directory} is not a complete `mmnn paper` output: "
            f"{'; '.join(problems[:3])}{more}; run `mmnn paper` again"
        )
    return summary


def compare_summaries(old: dict, new: dict) -> tuple[list[Difference], list[str]]:
    """Every compared figure, and what only one side has.

    Returns:
        ``(differences, missing)``: one :class:`Difference` per figure of
        every case in both; ``missing`` names each ``scenario/case`` found
        on one side only.
    """
    differences: list[Difference] = []
    missing: list[str] = []
    old_s, new_s = old["scenarios"], new["scenarios"]
    for name in sorted(set(old_s) | set(new_s)):
        if name not in old_s or name not in new_s:
            missing.append(name)
            continue
        old_cases, new_cases = old_s[name]["cases"], new_s[name]["cases"]
        for case in sorted(set(old_cases) | set(new_cases)):
            if case not in old_cases or case not in new_cases:
                missing.append(f"{name}/{case}")
                continue
            for key in COMPARED:
                a, b = float(old_cases[case][key]), float(new_cases[case][key])
                if a == b:
                    relative = 0.0
                elif math.isfinite(a) and a != 0.0:
                    relative = abs(b - a) / abs(a)
                else:
                    relative = math.inf
                differences.append(
                    Difference(name, case, key, a, b, relative, abs(b - a))
                )
    return differences, missing


def _passes(d: Difference, rms: Difference, rtol: float, atol: float) -> bool:
    if d.relative <= rtol:
        return True
    if d.key == "reduction_factor":  # RMS(none) / RMS: as good as its RMS
        return rms.relative <= rtol or rms.absolute <= atol + rtol * abs(rms.old)
    return d.absolute <= atol + rtol * abs(d.old)


def compare_paper_dirs(
    old_dir: str | Path, new_dir: str | Path, rtol: float = 1e-9, atol: float = 0.0
) -> tuple[bool, str]:
    """Compare two paper directories; whether they agree, and a report.

    Args:
        old_dir: the reference output directory.
        new_dir: the directory to check.
        rtol: largest relative difference accepted.
        atol: absolute difference accepted on the errors besides [m].
    """
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise InvalidParameter(name, value, "must be a finite number >= 0")
    old, new = (check_paper_dir(d) for d in (old_dir, new_dir))
    differences, missing = compare_summaries(old, new)
    rms = {(d.scenario, d.case): d for d in differences if d.key == "rms_error_m"}
    worst = max(differences, key=lambda d: d.relative, default=None)
    failing = [
        d for d in differences if not _passes(d, rms[(d.scenario, d.case)], rtol, atol)
    ]
    beyond_rtol = [d for d in differences if not d.relative <= rtol]
    lines = [
        f"compared {len(differences)} numbers ({', '.join(COMPARED)}) of "
        f"{len({(d.scenario, d.case) for d in differences})} cases; rtol {rtol:g}, "
        f"atol {atol:g} m"
    ]
    if worst is not None:
        lines.append(
            f"largest relative difference {worst.relative:.3g}: {worst.scenario}/"
            f"{worst.case} {worst.key} {worst.old:.10g} -> {worst.new:.10g}"
        )
    for d in beyond_rtol:
        verdict = "DIFFERS" if d in failing else "within atol"
        lines.append(
            f"  {verdict} {d.scenario}/{d.case} {d.key}: {d.old:.10g} -> "
            f"{d.new:.10g} (relative {d.relative:.3g}, absolute {d.absolute:.3g})"
        )
    for name in missing:
        lines.append(f"  only on one side: {name}")
    ok = not failing and not missing
    lines.append("identical within tolerance" if ok else "NOT identical")
    return ok, "\n".join(lines)
