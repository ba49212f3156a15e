"""The progress reporter of long runs (the one place where the library writes to a terminal).

Fed by the callbacks of :func:`hydrofold.solvers.simulate` (``on_attempt``, ``on_iteration``,
``on_step``) through :func:`hydrofold.run.runner.run`:

- on a terminal (``stream.isatty()``): one live line, rewritten with a carriage return, with
  the parameter value being attempted, the step number, the Newton iteration and residual, the
  elapsed time and an estimate of the remaining time: the time per fraction of the schedule
  covered since the first converged step (which excludes the start-up: compilation and the
  initial solve), times the fraction still to cover;
- otherwise (a log file, a pipe): one line per converged step;
- ``quiet``: nothing.
"""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO


def format_duration(seconds: float) -> str:
    """``"42s"``, ``"3m05s"``, ``"2h07m"``; ``"?"`` when unknown."""
    if seconds != seconds or seconds < 0 or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class ProgressReporter:
    """Reports a run's progress on ``stream`` (default ``sys.stderr``).

    quiet : report nothing.
    live : force the live single line (True) or the one-line-per-step log (False); default:
        live when ``stream.isatty()``.
    clock : seconds, monotonic (injectable for tests).
    min_interval_s : the live line is redrawn at most this often (steps always redraw it).
    """

    def __init__(self, stream: TextIO | None = None, quiet: bool = False,
                 live: bool | None = None, clock: Callable[[], float] = time.monotonic,
                 min_interval_s: float = 0.1):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        if live is None:
            isatty = getattr(self.stream, "isatty", None)
            live = bool(isatty and isatty())
        self.live = live
        self.clock = clock
        self.min_interval_s = min_interval_s
        self._t0 = clock()
        self._last_draw = -float("inf")
        self._width = 0
        self._symbol, self._unit = "T", " K"
        self._start = self._stop = self._from = 0.0
        self._value = None
        self._done = None  # parameter value of the last converged step
        self._first: tuple[float, float] | None = None  # (time, fraction) of the first step
        self._resumed = False
        self._step = 0
        self._iteration = 0
        self._residual = float("nan")

    # ------------------------------------------------------------- callbacks
    def begin(self, schedule, resumed_from: float | None = None, step: int = 0) -> None:
        """Start of a run (or of its resumed part, from ``resumed_from`` after ``step``)."""
        self._step = int(step)
        self._symbol, self._unit = {"temperature": ("T", " K"), "time": ("t", "")}.get(
            schedule.parameter, ("load", ""))
        self._start, self._stop = float(schedule.start), float(schedule.stop)
        self._from = self._start if resumed_from is None else float(resumed_from)
        self._value = self._done = self._from
        self._first = None
        self._resumed = resumed_from is not None
        self._t0 = self.clock()

    def on_attempt(self, value: float, step: float) -> None:
        self._value = float(value)
        self._iteration, self._residual = 0, float("nan")
        self._draw(force=True)

    def on_iteration(self, iteration: int, residual: float) -> None:
        self._iteration, self._residual = int(iteration), float(residual)
        self._draw()

    def on_step(self, state) -> None:
        """A converged step (a :class:`~hydrofold.solvers.StepState`)."""
        rec = state.record
        self._step = int(rec.index)
        self._value = self._done = float(rec.value)
        if self._first is None:
            self._first = (self.clock(), self.fraction())
        if self.quiet or self.live:  # the live line is redrawn at the next attempt
            return
        self._write(f"step {self._step:4d}  {self._value_text(rec.value)}  "
                    f"{rec.iterations:2d} Newton iterations  |r| = {rec.residual_norm:.2e}"
                    f"{'  (output)' if rec.output else ''}  elapsed "
                    f"{format_duration(self.elapsed())}\n")

    def note(self, text: str) -> None:
        """A one-line note before the run starts (e.g. that the kernels compile now)."""
        if not self.quiet:
            self._write(text + "\n")

    def end(self, status: str, message: str = "") -> None:
        """End of the run: finish the live line."""
        if self.quiet:
            return
        if self.live and self._width:
            self._write("\n")
            self._width = 0

    # ------------------------------------------------------------- numbers
    def elapsed(self) -> float:
        return self.clock() - self._t0

    def fraction(self) -> float:
        """Fraction of this run's part of the schedule covered by converged steps, [0, 1]."""
        span = self._stop - self._from
        if span == 0 or self._done is None:
            return 0.0
        return min(1.0, max(0.0, (self._done - self._from) / span))

    def remaining(self) -> float:
        """Estimated seconds left: the time per fraction covered since the first converged
        step times the fraction left (inf until two steps converged)."""
        if self._first is None:
            return float("inf")
        t1, f1 = self._first
        f = self.fraction()
        if f <= f1:
            return float("inf")
        return (self.clock() - t1) * (1.0 - f) / (f - f1)

    def line(self) -> str:
        """The live line's text."""
        r = "" if self._residual != self._residual else f"  |r| {self._residual:.2e}"
        started = self._first is not None or self._resumed
        return (f"{self._value_text(self._value)}  step {self._step + 1 if started else 0}  "
                f"Newton {self._iteration}{r}  elapsed {format_duration(self.elapsed())}"
                f"  remaining ~{format_duration(self.remaining())}")

    # ------------------------------------------------------------- output
    def _value_text(self, value) -> str:
        if value is None:
            return f"{self._symbol} = ?"
        return f"{self._symbol} = {value:.6g}{self._unit}"

    def _draw(self, force: bool = False) -> None:
        if self.quiet or not self.live:
            return
        now = self.clock()
        if not force and now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        text = self.line()
        pad = max(0, self._width - len(text))
        self._width = len(text)
        self._write("\r" + text + " " * pad)

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()
