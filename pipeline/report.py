"""What a render says when it ends or while it runs: one line each, for the UI and logs."""
from __future__ import annotations


def report_level(stats: dict) -> str:
    """'INFO' when every traced ray finished, 'WARNING' when some did not (they show as
    orange / magenta pixels), 'ERROR' when most of them did not."""
    bad = stats["max_steps_rays"] + stats["failed_rays"]
    if bad == 0:
        return 'INFO'
    return 'ERROR' if bad * 2 > max(stats["rays"], 1) else 'WARNING'


#: the report line that follows a summary with unfinished rays
UNFINISHED_HINT = ("Rays that did not finish show orange (they ran out of steps: raise Max "
                   "Steps) or magenta (a step failed: try a smaller Step or another "
                   "Integrator)")


def summary(stats: dict) -> str:
    """The operator's closing report line."""
    text = ("Rendered {width}x{height}, {rays} rays in {seconds:.2f} s, "
            "mean {mean_steps:.1f} steps/ray".format(**stats))
    bad = stats["max_steps_rays"] + stats["failed_rays"]
    text += "; {} rays did not finish ({} max steps, {} failed)".format(
        bad, stats["max_steps_rays"], stats["failed_rays"])

    if not stats["complete"]:
        text += " (cancelled after {slices_done}/{slices_total} slices)".format(**stats)
    return text


def describe(exc) -> str:
    """An exception as one line for the user (MemoryError has no message of its own)."""
    if isinstance(exc, MemoryError):
        return "out of memory: lower the resolution % or the samples"
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def progress_text(job) -> str:
    """Header line while rendering: slices done and the time left at the rate so far."""
    text = "Symplectic: {}/{} slices".format(job.done, job.total)
    if 0 < job.done < job.total and job.seconds > 0:
        left = job.seconds / job.done * (job.total - job.done)
        text += ", about {:.0f} s left".format(left) if left < 120 else \
            ", about {:.0f} min left".format(left / 60)
    return text
