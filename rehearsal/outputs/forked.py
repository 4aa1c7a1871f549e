"""Writing some of a rehearsal's outputs in a forked helper process, on a second core.

:func:`rehearsal.outputs.writer.write_outputs` hands the telemetry and the navigation-map
figure to a child process made with ``os.fork`` (a copy of this one: the report, the
terrain and the imported modules are there without pickling) and draws the other figures
itself meanwhile. The child writes each file as the writer does (atomically, a failure
recorded per output) and sends back which files it wrote and which failed, as JSON
through a pipe. Nothing is lost when the child is: if it dies or its answer does not
parse, the parent writes the child's outputs itself afterwards.

Used only where it can help and is safe (:func:`usable`): POSIX ``fork``, at least two
cores this process may run on (``os.sched_getaffinity``), not inside a worker of a
process pool (a batch's workers already fill the cores), and not turned off with
``REHEARSAL_SERIAL_OUTPUTS=1``. Otherwise every output is written in this process, in
order, as before; the files are the same either way.
"""
from __future__ import annotations

import json
import os
import signal
from collections.abc import Callable, Sequence

from rehearsal import second_core

#: Set to 1 to write every output in the rehearsing process (no helper process).
SERIAL_ENV = "REHEARSAL_SERIAL_OUTPUTS"


def serial():
    """Within this block every output is written in this process (a batch case: the
    batch's workers, local or Ray, already fill the cores, and a Ray worker must not fork)."""
    return second_core.serial(SERIAL_ENV)


def usable() -> bool:
    """Whether a forked helper may write outputs here (see the module docstring)."""
    return second_core.may_fork(SERIAL_ENV)


class Helper:
    """A forked child writing ``jobs`` ((name, write) pairs) with ``attempt(name, write)``,
    which records into ``files`` and ``failures`` (the child's copies of them)."""

    def __init__(self, jobs: Sequence[tuple[str, Callable]], attempt: Callable, files: dict, failures: dict):
        self.names = [name for name, _ in jobs]
        read, write = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            os.close(read)
            os.close(write)
            raise
        if pid == 0:  # the child: never returns
            os.close(read)
            _child(jobs, attempt, files, failures, write)
        os.close(write)
        self.pid, self._read = pid, read

    def finish(self) -> tuple[dict, dict, bool] | None:
        """Wait for the child; its (files, failures, interrupted), or None where it sent no
        answer."""
        if self._read is None:  # finished already (an interrupt while waiting)
            return None
        read, self._read, chunks = self._read, None, []
        try:
            while data := os.read(read, 1 << 16):
                chunks.append(data)
        finally:
            os.close(read)
            self._reap()
        try:
            answer = json.loads(b"".join(chunks))
            files, failures, interrupted = answer["files"], answer["failures"], answer["interrupted"]
            if not isinstance(files, dict) or not isinstance(failures, dict):
                return None
        except (ValueError, KeyError, TypeError):
            return None
        return ({k: v for k, v in files.items() if k in self.names},
                {k: v for k, v in failures.items() if k in self.names}, bool(interrupted))

    def stop(self) -> tuple[dict, dict, bool] | None:
        """Interrupt the child (SIGINT: it removes its temporary file and answers with what
        it finished), then :meth:`finish`."""
        if self._read is None:
            return None
        try:
            os.kill(self.pid, signal.SIGINT)
        except OSError:  # already gone
            pass
        return self.finish()

    def _reap(self) -> None:
        while True:
            try:
                os.waitpid(self.pid, 0)
                return
            except ChildProcessError:
                return
            except InterruptedError:
                continue


def _child(jobs, attempt, files: dict, failures: dict, pipe: int) -> None:
    """Write the jobs, answer, exit (``os._exit``: none of the parent's exit handlers, no
    flushing of its buffered output)."""
    status = 0
    try:
        # SIGINT raises KeyboardInterrupt here even where this process was started with it
        # ignored (a background job of a shell without job control): stop() must work
        signal.signal(signal.SIGINT, signal.default_int_handler)
        names = [name for name, _ in jobs]
        try:
            for name, write in jobs:
                attempt(name, write)
        except KeyboardInterrupt:  # what was finished is still answered
            status = 130
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second interrupt must not lose the answer
        answer = json.dumps({"files": {k: v for k, v in files.items() if k in names},
                             "failures": {k: v for k, v in failures.items() if k in names},
                             "interrupted": status == 130}).encode()
        view = memoryview(answer)
        while view:
            view = view[os.write(pipe, view):]
    except BaseException:  # noqa: BLE001 -- no answer: the parent writes these outputs itself
        status = 1
    finally:
        os._exit(status)
