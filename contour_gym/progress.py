"""A small progress bar on stderr (no dependency): steps done, elapsed time, the current step."""
import sys
import time


class Progress:
    def __init__(self, total: int, label: str, enabled: bool = True, stream=sys.stderr) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.enabled = enabled
        self.stream = stream
        self.done = 0
        self.started = time.perf_counter()

    def _draw(self, text: str) -> None:
        if not self.enabled:
            return
        width = 24
        filled = int(width * min(self.done, self.total) / self.total)
        elapsed = time.perf_counter() - self.started
        line = f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} {elapsed:5.1f}s {text}"
        self.stream.write(line[:110].ljust(110))
        self.stream.flush()

    def step(self, text: str = "") -> None:
        """Announce the step about to run (the bar counts the steps before it as done)."""
        self._draw(text)
        self.done += 1

    def close(self) -> None:
        self.done = self.total
        self._draw("done")
        if self.enabled:
            self.stream.write("\n")
