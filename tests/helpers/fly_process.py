"""``quadtune fly`` as a subprocess on any MAVLink URL, its stderr read as it comes."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


class FlyProcess:
    """``quadtune fly CONFIG --connect URL --ulog ... --json ARGS``; ``err`` collects stderr."""

    def __init__(self, config: str | Path, url: str, ulog: Path, *args: str) -> None:
        self.ulog = ulog
        cmd = [sys.executable, "-m", "quadtune.cli", "fly", str(config), "--connect", url]
        cmd += ["--ulog", str(ulog), "--json", *args]
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.err: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.err.append(line.rstrip("\n"))

    def stderr(self) -> str:
        return "\n".join(self.err)

    def wait_for(self, text: str, timeout_s: float) -> None:
        """Until a stderr line contains ``text``; fails if fly exits or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while not any(text in line for line in self.err):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"fly never said {text!r}:\n{self.stderr()}")
            time.sleep(0.02)

    def result(self, timeout_s: float) -> tuple[int, dict[str, Any]]:
        try:
            out, _ = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.communicate()
            raise AssertionError(
                f"fly did not finish in {timeout_s:g} s:\n{self.stderr()}"
            ) from None
        self._t.join(2.0)
        assert out.strip(), self.stderr()
        return self.proc.returncode, json.loads(out)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
