"""How procedures talk to the person at the cell: a rich console and yes/no questions.

``Ui(yes=True)`` answers every ordinary question with yes (``--yes``) but never gives the
*explicit* yes that writing back a doubtful result needs. ``answers`` (tests) scripts replies.
Human output goes to stderr when ``json`` is set, so stdout carries only the JSON line.
"""

from __future__ import annotations

import sys
from typing import Iterable, Optional

from rich.console import Console

from cellcal.formatting import new_console
from cellcal.procedures.steps import Prompt, Record, Move


class Ui:
    def __init__(self, yes: bool = False, json: bool = False,
                 answers: Optional[Iterable[str]] = None, console: Optional[Console] = None):
        self.yes = yes
        self.console = console or new_console(stderr=json, highlight=False)
        self._answers = list(answers) if answers is not None else None

    def print(self, *args, **kw) -> None:
        self.console.print(*args, **kw)

    def _input(self, text: str) -> Optional[str]:
        if self._answers is not None:
            reply = self._answers.pop(0) if self._answers else None
            self.console.print(f"{text} [dim]{reply!r}[/dim]")
            return reply
        if not sys.stdin or not sys.stdin.isatty():
            try:
                self.console.print(text, end="")
                line = sys.stdin.readline() if sys.stdin else ""
                self.console.print()  # the reply is not echoed: end the question's line
            except (OSError, ValueError):
                return None
            return line.rstrip("\n") if line else None
        try:
            return self.console.input(text)
        except EOFError:
            return None

    def confirm(self, question: str, default: bool = False) -> bool:
        """A yes/no question; ``--yes`` answers yes. No input (EOF) is the default."""
        if self.yes:
            self.console.print(f"{question} [dim]yes (--yes)[/dim]")
            return True
        hint = r"\[Y/n]" if default else r"\[y/N]"        # escaped: not rich markup
        reply = self._input(f"{question} {hint} ")
        if reply is None or not reply.strip():
            return default
        return reply.strip().lower() in ("y", "yes")

    def explicit_yes(self, question: str) -> bool:
        """Only the word ``yes`` typed by a person counts; ``--yes`` does not."""
        if self._answers is None and self.yes:
            self.console.print(f"{question} [dim]not answered: --yes never confirms this[/dim]")
            return False
        reply = self._input(f"{question} Type 'yes' to confirm: ")
        return reply is not None and reply.strip().lower() == "yes"

    def wait_enter(self, text: str) -> bool:
        reply = self._input(f"{text} (press Enter) ")
        return reply is not None

    def answer(self, prompt: Prompt) -> bool:
        """The engine's ``Prompt`` step."""
        if prompt.enter:
            return self.wait_enter(prompt.text)
        return self.confirm(prompt.text, prompt.default)

    def progress(self, total: int, done: int = 0, label: str = "pose") -> "PoseProgress":
        """An engine observer showing "pose k of N" and the time left on this console."""
        return PoseProgress(self.console, total, done, label)


class PoseProgress:
    """The engine observer of a run's progress: counts ``Record`` steps, shows the plan id of
    each ``Move``; a replacement pose (``replaces``) is not counted again, so the count never
    passes the plan's size."""

    def __init__(self, console: Console, total: int, done: int = 0, label: str = "pose"):
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn  # noqa

        self.total, self.count, self.label = total, done, label
        self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                  TextColumn("{task.fields[where]}"), TimeRemainingColumn(),
                                  console=console, transient=False, disable=total == 0)
        self._task = self._progress.add_task(f"{label} {done} of {total}", total=max(total, 1),
                                             completed=done, where="")
        self._progress.start()

    def step_done(self, step, result) -> None:
        if isinstance(step, (Move, Record)) and step.replaces is not None:
            if isinstance(step, Move):      # stands in for a pose counted already
                self._progress.update(self._task, where=f"(plan #{step.pose_id}, replacing "
                                                        f"#{step.replaces})")
        elif isinstance(step, Move) and step.pose_id != -1:
            self._progress.update(self._task, where=f"(plan #{step.pose_id})",
                                  description=f"{self.label} {self.count + 1} of {self.total}")
        elif isinstance(step, Record):
            self.count += 1
            self._progress.update(self._task, completed=self.count,
                                  description=f"{self.label} {self.count} of {self.total}")

    def close(self) -> None:
        self._progress.stop()
