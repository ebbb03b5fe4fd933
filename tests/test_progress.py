"""progress= for notebooks and scripts: tqdm.auto bars when asked or interactive, silent otherwise."""

from __future__ import annotations

from rotrack.progress import interactive, progress_callback


def test_silent_when_not_interactive_unless_asked(capsys):
    assert not interactive()  # pytest: no prompt, no Jupyter kernel
    cb, close = progress_callback(None, "x")
    assert cb is None
    close()
    cb, close = progress_callback(False, "x")
    assert cb is None
    calls = []
    cb, close = progress_callback(lambda d, t: calls.append((d, t)), "x")
    cb(3, 10)
    assert calls == [(3, 10)]


def test_asked_for_a_bar_gets_one(capsys):
    cb, close = progress_callback(True, "frames of clip.mp4")
    for k in range(0, 101, 25):
        cb(k, 100)
    close()
    err = capsys.readouterr().err
    assert "frames of clip.mp4" in err and "/100" in err  # tqdm redraws at most every 0.1 s
