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


def warning_count(count: int) -> str:
    """ "1 warning", "3 warnings"."""
    return "{} warning{}".format(count, "" if count == 1 else "s")


def warnings_line(count: int) -> str:
    """The one line an F12 render adds to the status bar when it warned (each warning is
    also reported on its own, and listed in Render Properties > Last Render)."""
    return warning_count(count) + ": see Render Properties > Last Render"


class Throttle:
    """Says when a repeated message is due: at most once per ``interval`` seconds of
    ``clock`` (the first and the final one always), so a background render's console
    gets a few stats lines a second however fast its slices finish."""

    def __init__(self, interval: float, clock):
        self.interval, self.clock = float(interval), clock
        self.last = None

    def due(self, final: bool = False) -> bool:
        now = self.clock()
        if final or self.last is None or now - self.last >= self.interval:
            self.last = now
            return True
        return False
