"""The live meshcat viewer: a local server (127.0.0.1 only) that is always stopped, and
real-time playback of a :class:`~mjdob.viz.scene.View` to the pages connected to it."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from typing import Callable

from .scene import LiveSink, View


class LiveServer:
    """meshcat's server subprocess, on 127.0.0.1 only, always stopped by :meth:`close`.

    meshcat-python's ``Visualizer.close()`` raises (``ViewerWindow`` has no ``close``), so
    this keeps the subprocess handle and stops it itself (terminate, then kill), and
    closes the ZMQ socket."""

    def __init__(self):
        import contextlib
        import io

        import meshcat.visualizer as mv

        from . import meshcat_server
        # our launcher: ZMQ and the web page both on 127.0.0.1 only
        self.proc, zmq_url, self.web_url = meshcat_server.start()
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL; we do
                self.window = mv.ViewerWindow(zmq_url=zmq_url, start_server=False,
                                              server_args=[])
            self.vis = mv.Visualizer(window=self.window)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        win = getattr(self, "window", None)
        if win is not None:
            win.zmq_socket.close(linger=0)
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def play_live(view: View, vis, loops: int | None = None, out=sys.stdout,
              sleep=time.sleep, clock=time.perf_counter, wait_for_browser: bool = True,
              settle: float = 1.5) -> int:
    """Play ``view`` in a running viewer at its speed, ``loops`` times (None: until
    interrupted). Returns the number of frames sent.

    Playing starts once a browser is connected, ``settle`` seconds later: a page that
    receives a stream of updates while it is still building the scene was seen (headless
    Chromium, software WebGL) to keep its default camera."""
    from .meshcat_server import clients
    view.draw(vis)
    sink = LiveSink(vis)
    view.update(sink, 0)
    if wait_for_browser:
        print("  waiting for a browser to connect ...", file=out, flush=True)
        while clients(vis.window) == 0:
            sleep(0.2)
        sleep(settle)
    rep = view.replay
    sent, n = 0, 0
    while loops is None or n < loops:
        t_start = clock()
        for i in range(rep.rows.size):
            due = t_start + i / rep.fps
            wait = due - clock()
            if wait > 0:
                sleep(wait)
            view.update(sink, i)
            sent += 1
        n += 1
        if loops is None:
            print(f"  played the run ({rep.rows.size} frames); again in 2 s "
                  f"(Ctrl-C to stop)", file=out, flush=True)
            sleep(2.0)
    return sent


def serve(view: View | Callable[[], View], out=sys.stdout, loops: int | None = None,
          on_url=None, wait_for_browser: bool = True) -> int:
    """Start a local viewer, print its URL, play until interrupted; always stop the server.

    ``view`` may be a function making the view (e.g. running the scenario first), so the
    URL is printed before that work starts."""
    server = LiveServer()
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}

    def _term(*_):  # a SIGTERM stops the viewer like Ctrl-C does
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, _term)
        # Ctrl-C must stop the viewer even when started from a shell that ignores SIGINT
        # for background jobs (Python then leaves SIGINT ignored)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        # ... or from a parent that left them blocked (the mask is inherited across exec)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT, signal.SIGTERM])
    except ValueError:  # not in the main thread
        previous = {}
    try:
        print(f"meshcat viewer: {server.web_url}  (open it in a browser; Ctrl-C stops)",
              file=out, flush=True)
        if on_url is not None:
            on_url(server.web_url)
        if callable(view):
            view = view()
        return play_live(view, server.vis, loops=loops, out=out,
                         wait_for_browser=wait_for_browser)
    finally:
        server.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
