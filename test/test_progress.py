"""The tools' progress bars: redrawn at most every LOG_INTERVAL when stderr is a log, not a
terminal, and never past their total."""
import io

from coni_tracker.tools import progress


def test_a_log_gets_a_line_now_and_then(monkeypatch):
    log = io.StringIO()                     # not a terminal
    monkeypatch.setattr(progress.sys, 'stderr', log)
    with progress.progress_bar(total=1000, unit='step') as bar:
        for _ in range(1000):
            bar.update(1)
    assert bar.mininterval == progress.LOG_INTERVAL
    # the first and the last draw, not one per update
    assert log.getvalue().count('\r') <= 3, log.getvalue()
