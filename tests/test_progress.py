import io

from rich.console import Console

from nbvtai.workflows.progress import LogProgress


def progress_at(times_and_done, total=50, unit="episodes", terminal=False):
    """The lines a LogProgress prints for updates at the given (seconds, completed) pairs, on a fake clock."""
    output = io.StringIO()
    console = Console(file=output, force_terminal=terminal, width=200)
    now = [0.0]
    lines = LogProgress(console, "eval uniform [test]", total=total, unit=unit, every_s=300.0)
    lines.clock = lambda: now[0]
    lines.started = lines.last_line = 0.0
    for t, completed in times_and_done:
        now[0] = t
        lines.update(completed)
    return output.getvalue().splitlines()


def test_a_log_gets_a_line_at_most_every_interval_with_the_time_left_at_this_runs_rate():
    # 10 episodes were done before (a resumed run): 20 more in 400 s, so the 20 left take 400 s (7 min, rounded).
    # The update at 500 s comes too soon after the line at 400 s.
    lines = progress_at([(0.0, 10.0), (100.0, 20.0), (400.0, 30.0), (500.0, 35.0)])
    assert lines == ["eval uniform [test]: 30 of 50 episodes after 7 min, about 7 min left"]


def test_a_fractional_amount_keeps_a_decimal_and_finished_work_has_no_time_left():
    lines = progress_at([(0.0, 0.0), (360.0, 12.5), (720.0, 50.0)])
    assert lines == [
        "eval uniform [test]: 12.5 of 50 episodes after 6 min, about 18 min left",
        "eval uniform [test]: 50 of 50 episodes after 12 min",
    ]


def test_a_terminal_gets_no_lines():
    assert progress_at([(0.0, 0.0), (400.0, 30.0)], terminal=True) == []
