"""Every kind of bad input is logged, throttled per kind, with its count."""

from vgsd_ros.nodes.common import BadInputLog


class Recorder:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def error(self, text: str) -> None:
        self.lines.append(text)


def test_each_kind_logged_then_throttled_with_counts(monkeypatch):
    now = [100.0]
    monkeypatch.setattr("vgsd_ros.nodes.common.time.monotonic", lambda: now[0])
    rec = Recorder()
    log = BadInputLog(rec, period_s=5.0)
    log.bad_input("commands", ValueError("commands: expected 2 values, got 3"))
    log.bad_input("commands", ValueError("commands: expected 2 values, got 4"))  # same kind: throttled
    log.bad_input("commands", ValueError("commands: got NaN at 0"))  # another kind: logged
    log.bad_input("skill", ValueError("skill: expected an integer in [0, 7], got 99"))
    assert len(rec.lines) == 3 and "(1 like it so far" in rec.lines[0]
    now[0] += 5.0
    log.bad_input("commands", ValueError("commands: expected 2 values, got 5"))
    assert len(rec.lines) == 4 and "got 5 (3 like it so far" in rec.lines[-1]
